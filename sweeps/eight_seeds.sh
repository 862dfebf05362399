#!/usr/bin/env bash
# Issue 22's paired study: DDPG, the paper's BER and the candidates for a BER that holds on random
# targets at the paper's 10,000 episodes (1,250 epochs of 8), seeds 0-7, seed by seed so that
# each finished seed is a complete pair. Each finished run is archived and committed in
# docs/results/snake/paper_budget/eight_seeds/runs, so rerunning this command continues the
# study on any machine.
#
#   bash sweeps/eight_seeds.sh [RUNS_DIR] [JOBS]        # JOBS runs at a time (default 1)
#   SEEDS="0 1" ALGOS="ddpg ber" bash sweeps/eight_seeds.sh
#   ALGOS=ber_distil bash sweeps/eight_seeds.sh           # BER distilled at 0.5 (failed: seed 5)
#   ALGOS=ber_handoff bash sweeps/eight_seeds.sh          # ... and its trials end there too
set -euo pipefail
cd "$(dirname "$0")/.."
RUNS=${1:-runs/eight_seeds}
JOBS=${2:-1}
# Backward trials step every row, the drawn ones kept (algo.ber.backward_rows=all): the
# trials of the study's first seeds, which ran before the key existed, so that all 8 pair.
export OVERRIDES="algo.ber.backward_rows=all ${OVERRIDES:-}"
for seed in ${SEEDS:-0 1 2 3 4 5 6 7}; do
  EPOCHS=1250 ENVS=8 CHECKPOINT_EVERY=25 SNAPSHOTS="[0,12,62,125]" TASKS=random_target \
    ALGOS="${ALGOS:-ddpg ber}" SEEDS="$seed" \
    ARCHIVE=${ARCHIVE:-docs/results/snake/paper_budget/eight_seeds/runs} COMMIT=${COMMIT:-1} \
    bash sweeps/snake.sh "$RUNS" "$JOBS"
done
