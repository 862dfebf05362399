#!/usr/bin/env bash
# Issue 14's study at the paper's budget: 10,000 episodes per run (1,250 epochs of 8 side by
# side), PPO, HER, DDPG and BER × seeds 0-2 × both tasks; Fig. 7's snapshots after about
# 0, 100, 500 and 1,000 episodes (and the last). Each finished run is archived and committed
# in docs/results/snake/paper_budget/runs, so rerunning this command continues the study on
# any machine (a run that was going when its machine went restarts from its checkpoint if the
# run directory is still there, else from scratch).
#
#   bash sweeps/paper_budget.sh [RUNS_DIR] [JOBS]        # two at a time here
#   LAUNCHER=slurm OVERRIDES="hydra.launcher.partition=cpu" bash sweeps/paper_budget.sh
#
# Any of sweeps/snake.sh's variables can be set, e.g. ALGOS="ber_her" for an extra column.
set -euo pipefail
cd "$(dirname "$0")/.."
EPOCHS=${EPOCHS:-1250} ENVS=${ENVS:-8} CHECKPOINT_EVERY=${CHECKPOINT_EVERY:-25} \
  SNAPSHOTS=${SNAPSHOTS:-[0,12,62,125]} ARCHIVE=${ARCHIVE:-docs/results/snake/paper_budget/runs} \
  COMMIT=${COMMIT:-1} exec bash sweeps/snake.sh "${1:-runs/paper_budget}" "${2:-2}"
