#!/usr/bin/env bash
# The snake study (paper Sec. III-C, Figs. 6-9, Table I) at a reduced budget, resumable:
# a finished run is skipped, a stopped one continues from its checkpoint (resume=auto).
#
#   EPOCHS=40 ENVS=16 SEEDS="0 1 2" TASKS="random_target fixed_target" ALGOS="ber ddpg her ppo" \
#     SNAPSHOTS="[0,5,10,20]" CHECKPOINT_EVERY=5 OVERRIDES="task.robot.wiring=per_section" \
#     bash sweeps/snake.sh [RUNS_DIR] [JOBS]
#
# OVERRIDES: more train.py overrides for every run (space-separated), e.g. the earlier robot.
#
# Each epoch collects ENVS episodes side by side (the paper: 1) and then takes the tuned number
# of updates (conf/tuning/); the paper's 10,000 epochs do not fit this machine.
# Then: python -m ber_torchrl.evaluate RUNS_DIR --out docs/results/snake
#       python -m ber_torchrl.report snake RUNS_DIR --out docs/results/snake
set -euo pipefail
cd "$(dirname "$0")/.."
RUNS=${1:-runs/snake}
JOBS=${2:-2}
export EPOCHS=${EPOCHS:-40}
export ENVS=${ENVS:-16}
SEEDS=${SEEDS:-0 1 2}
TASKS=${TASKS:-random_target fixed_target}
ALGOS=${ALGOS:-ber ddpg her ppo}
export SNAPSHOTS=${SNAPSHOTS:-[0,5,10,20]}  # network snapshots for Fig. 7 (and the last epoch)
export CHECKPOINT_EVERY=${CHECKPOINT_EVERY:-5}  # epochs between checkpoints (they hold the replays)
export OVERRIDES=${OVERRIDES:-}

for task in $TASKS; do for algo in $ALGOS; do for seed in $SEEDS; do
  echo "$task $algo $seed"
done; done; done | xargs -P "$JOBS" -L 1 bash -c '
  python train.py task="$1" algo="$2" seed="$3" epochs="$EPOCHS" task.num_envs="$ENVS" \
    snapshot_epochs="$SNAPSHOTS" checkpoint_every="$CHECKPOINT_EVERY" \
    resume=auto hydra.run.dir="$0/$1/$2/seed$3" $OVERRIDES > /dev/null 2>&1 && echo "done $1 $2 seed=$3"
' "$RUNS"
