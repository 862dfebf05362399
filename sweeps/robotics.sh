#!/usr/bin/env bash
# Issue 21's benchmark study (docs/results/robotics/): this project's DDPG, HER, BER and
# BER+HER, and Stable-Baselines3's DDPG + HerReplayBuffer as the outside reference
# (benchmarks/sb3_goal_her.py), on gymnasium-robotics goal tasks, seed by seed. Every learner
# of a task runs the task's tuned budget and settings (conf/tuning/<task>.yaml), SB3 too.
# Needs: pip install -e ".[robotics,bench]". Each finished run is archived and committed in
# docs/results/robotics/runs, so rerunning this command continues the study on any machine.
#
#   bash sweeps/robotics.sh [RUNS_DIR] [JOBS]      # JOBS of our runs at a time (default 1)
#   TASKS=fetch_reach SEEDS="0 1" ALGOS="her ber" SB3=0 bash sweeps/robotics.sh
# Then: python -m ber_torchrl.report robotics docs/results/robotics/runs --out docs/results/robotics
set -euo pipefail
cd "$(dirname "$0")/.."
source sweeps/commit.sh
RUNS=${1:-runs/robotics}
JOBS=${2:-1}
ARCHIVE=${ARCHIVE:-docs/results/robotics/runs}
COMMIT=${COMMIT:-1}
SB3=${SB3:-1}  # 0: our learners only
status=0
for task in ${TASKS:-fetch_reach point_maze_open}; do
  epochs=$(python -c "from omegaconf import OmegaConf; print(OmegaConf.load('conf/tuning/$task.yaml').epochs)")
  for seed in ${SEEDS:-0 1 2 3 4}; do
    EPOCHS=$epochs ENVS=4 CHECKPOINT_EVERY=10 SNAPSHOTS="[0]" TASKS=$task SEEDS=$seed \
      ALGOS="${ALGOS:-ddpg her ber ber_her}" ARCHIVE=$ARCHIVE COMMIT=$COMMIT STUDY=robotics \
      bash sweeps/snake.sh "$RUNS" "$JOBS" || status=1
    [ "$SB3" = 1 ] || continue
    run="$RUNS/$task/sb3_her/seed$seed" kept="$ARCHIVE/$task/sb3_her/seed$seed"
    if [ -f "$kept/summary.json" ]; then echo "archived already: $task sb3_her seed=$seed"; continue; fi
    mkdir -p "$(dirname "$run")"
    if [ ! -f "$run/summary.json" ]; then
      echo "start $task sb3_her seed=$seed in $run"
      python benchmarks/sb3_goal_her.py --task "$task" --seed "$seed" --epochs "$epochs" \
        --out "$run" > "$run.log" 2>&1 || { echo "failed $task sb3_her seed=$seed: see $run.log"; status=1; continue; }
    fi
    mkdir -p "$(dirname "$kept")" && cp -r "$run" "$kept"
    if [ "$COMMIT" = 1 ]; then
      commit_kept "$kept" "Robotics study: $task/sb3_her/seed$seed archived" || { status=1; continue; }
    fi
    echo "done $task sb3_her seed=$seed"
  done
done
if [ "$status" = 0 ]; then end=finished; else end="finished, with failed runs (above)"; fi
echo "robotics study: $end; runs in $RUNS, archived in $ARCHIVE"
exit "$status"
