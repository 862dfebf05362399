#!/usr/bin/env bash
# The snake study (paper Sec. III-C, Figs. 6-9, Table I), resumable: a finished run is skipped,
# a stopped one continues from its checkpoint (resume=auto).
#
#   EPOCHS=40 ENVS=16 SEEDS="0 1 2" TASKS="random_target fixed_target" ALGOS="ber ddpg her ppo" \
#     SNAPSHOTS="[0,5,10,20]" CHECKPOINT_EVERY=5 OVERRIDES="task.robot.wiring=per_section" \
#     ARCHIVE=docs/results/snake/mine/runs COMMIT=1 bash sweeps/snake.sh [RUNS_DIR] [JOBS]
#
# OVERRIDES: more train.py overrides for every run (space-separated), e.g. the earlier robot.
# ARCHIVE:   keep each finished run's config, metrics, summary and final policy there
#            (python -m ber_torchrl.archive); a run found there is not run again, so the
#            study also continues on a machine without the run directories.
# COMMIT=1:  commit each archived run (git), so that a study outlives its machine.
# STUDY:     the study's name in the messages and commits (default "snake").
# LAUNCHER:  a Hydra launcher (slurm: conf/hydra/launcher/slurm.yaml; submitit_local) that
#            runs them as one multirun instead of JOBS local processes; hydra.launcher.*
#            keys go in OVERRIDES. The runs are archived when the multirun returns.
#
# Each epoch collects ENVS episodes side by side (the paper: 1) and then takes the tuned number
# of updates (conf/tuning/); schedules count episodes (algo.ber.schedule.count).
# Then: python -m ber_torchrl.evaluate RUNS_DIR --out docs/results/snake
#       python -m ber_torchrl.report snake RUNS_DIR --out docs/results/snake
set -euo pipefail
cd "$(dirname "$0")/.."
source sweeps/commit.sh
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
export ARCHIVE=${ARCHIVE:-}
export COMMIT=${COMMIT:-0}
export STUDY=${STUDY:-snake}
LAUNCHER=${LAUNCHER:-}
echo "$STUDY study: $TASKS × $ALGOS × seeds $SEEDS, $EPOCHS epochs × $ENVS episodes, into $RUNS${ARCHIVE:+, archived in $ARCHIVE}"

# keep RUN_DIR ARCHIVE_DIR: archive a finished run and, with COMMIT=1, commit it.
keep() {
  python -m ber_torchrl.archive "$1" --into "$(dirname "$2")" > /dev/null || return 1
  if [ "$COMMIT" = 1 ]; then commit_kept "$2" "${STUDY^} study: ${2#"$ARCHIVE"/} archived"; fi
}
export -f keep commit_kept

if [ -n "$LAUNCHER" ]; then
  join() { echo "$*" | tr ' ' ','; }
  python train.py -m hydra/launcher="$LAUNCHER" task="$(join $TASKS)" algo="$(join $ALGOS)" \
    seed="$(join $SEEDS)" epochs="$EPOCHS" task.num_envs="$ENVS" snapshot_epochs="$SNAPSHOTS" \
    checkpoint_every="$CHECKPOINT_EVERY" resume=auto hydra.sweep.dir="$RUNS" \
    'hydra.sweep.subdir=${task.name}/${algo.name}/seed${seed}' $OVERRIDES
  if [ -n "$ARCHIVE" ]; then
    for run in "$RUNS"/*/*/seed*; do [ -f "$run/summary.json" ] && keep "$run" "$ARCHIVE/${run#"$RUNS"/}"; done
  fi
  exit
fi

status=0
for task in $TASKS; do for algo in $ALGOS; do for seed in $SEEDS; do
  echo "$task $algo $seed"
done; done; done | xargs -P "$JOBS" -L 1 bash -c '
  run="$0/$1/$2/seed$3"
  if [ -n "$ARCHIVE" ] && [ -f "$ARCHIVE/$1/$2/seed$3/summary.json" ]; then
    echo "archived already: $1 $2 seed=$3"; exit 0
  fi
  mkdir -p "$(dirname "$run")"; echo "start $1 $2 seed=$3 in $run"
  python train.py task="$1" algo="$2" seed="$3" epochs="$EPOCHS" task.num_envs="$ENVS" \
    snapshot_epochs="$SNAPSHOTS" checkpoint_every="$CHECKPOINT_EVERY" \
    resume=auto hydra.run.dir="$run" $OVERRIDES > "$run.log" 2>&1 \
    || { echo "failed $1 $2 seed=$3: see $run.log"; exit 1; }
  if [ -n "$ARCHIVE" ]; then
    keep "$run" "$ARCHIVE/$1/$2/seed$3" || { echo "failed to archive $1 $2 seed=$3 (the run is in $run)"; exit 1; }
  fi
  echo "done $1 $2 seed=$3"
' "$RUNS" || status=1  # a failed run does not stop the others
if [ "$status" = 0 ]; then end=finished; else end="finished, with failed runs (above)"; fi
echo "$STUDY study: $end; runs in $RUNS${ARCHIVE:+, archived in $ARCHIVE}"
exit "$status"
