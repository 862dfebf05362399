#!/usr/bin/env bash
# The bit-flip study (paper Sec. II-C, Fig. 2, and beyond it), resumable: a finished run is
# skipped, a stopped one continues from its checkpoint (resume=auto).
#
#   bash sweeps/bitflip.sh [RUNS_DIR] [JOBS]
#
# Part 1 (Fig. 2): DQN vs DQN+BER, n = 4, 6, 8, seeds 0-2, 2,000 epochs.
# Part 2: DQN, DQN+HER, DQN+BER, DQN+BER+HER, n = 12, 16, seeds 0-1, 2,000 epochs (sized to
# fit one session on 2 cores beside other work).
# Then: python -m ber_torchrl.report bitflip RUNS_DIR --out docs/results/bitflip
set -euo pipefail
cd "$(dirname "$0")/.."
RUNS=${1:-runs/bitflip}
JOBS=${2:-2}

{
  for n in 4 6 8; do for algo in dqn ber; do for seed in 0 1 2; do
    echo "$n $algo $seed 2000"
  done; done; done
  for n in 12 16; do for algo in dqn her ber ber_her; do for seed in 0 1; do
    echo "$n $algo $seed 2000"
  done; done; done
} | xargs -P "$JOBS" -L 1 bash -c '
  dir="$0/n$1/$2/seed$3"
  python train.py algo="$2" task=bitflip task.n_bits="$1" seed="$3" epochs="$4" \
    resume=auto hydra.run.dir="$dir" > /dev/null 2>&1 && echo "done n=$1 $2 seed=$3"
' "$RUNS"
