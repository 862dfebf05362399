#!/usr/bin/env bash
# Which part of BER carries its gain (issue 12): ablations on random_target, 3 seeds each,
# resumable (resume=auto: a finished run is skipped, a stopped one continues).
#
#   EPOCHS=600 ENVS=8 SEEDS="0 1 2" VARIANTS="ber ddpg ..." bash sweeps/ablations.sh [RUNS_DIR] [JOBS]
#
# Variants (each run's algo.name, so that reports group by it):
#   ber            BER with the defaults (episode-counted schedule, cut reversed episodes, paper f)
#   ber_no_trials  without backward trials (algo.ber.backward_trials=false)
#   ber_no_rb      without R_b in the minibatches: P_{t,b} = 0, backward trials kept at P_b
#   ber_uncut      reversed episodes not cut at their goal
#   ber_exact      the exact back-step map ã = (b_{t−1}, −c) instead of the paper's f
#   ber_epochs     the schedule counted in epochs of ENVS episodes (the code before issue 12)
#   ddpg           the reference
#   ber_td3        BER on TD3 (delayed policy update), ber_sac: BER on SAC
# Each run writes RUNS_DIR/random_target/<variant>/seed<seed>/ and a log beside it.
# Then: python -m ber_torchrl.evaluate RUNS_DIR --out docs/results/snake/ablations
#       python -m ber_torchrl.report snake RUNS_DIR --out docs/results/snake/ablations
set -euo pipefail
cd "$(dirname "$0")/.."
RUNS=${1:-runs/ablations}
JOBS=${2:-2}
export EPOCHS=${EPOCHS:-600}
export ENVS=${ENVS:-8}
export CHECKPOINT_EVERY=${CHECKPOINT_EVERY:-25}  # epochs between checkpoints (they hold the replays)
export PHYSICS=${PHYSICS:-fused}  # task.physics: the numba kernel (or reference)
export PYTHON=${PYTHON:-python}
export EXTRA=${EXTRA:-}  # more overrides for every run, e.g. a smoke test's "task.max_steps=10"
SEEDS=${SEEDS:-0 1 2}
VARIANTS=${VARIANTS:-ber ber_no_trials ber_no_rb ber_uncut ber_exact ber_epochs ddpg ber_td3 ber_sac}

overrides() {
  case "$1" in
    ber) echo "algo=ber" ;;
    ber_no_trials) echo "algo=ber algo.ber.backward_trials=false" ;;
    ber_no_rb) echo "algo=ber algo.ber.backward_draws=false" ;;
    ber_uncut) echo "algo=ber algo.ber.cut_at_goal=false" ;;
    ber_exact) echo "algo=ber algo.ber.back_step=exact" ;;
    ber_epochs) echo "algo=ber algo.ber.schedule.count=epochs" ;;
    ddpg) echo "algo=ddpg" ;;
    ber_td3) echo "algo=ber algo.base=td3" ;;
    ber_sac) echo "algo=ber algo.base=sac" ;;
    *) echo "unknown variant $1" >&2; return 1 ;;
  esac
}

jobs=()
for variant in $VARIANTS; do
  settings=$(overrides "$variant")
  mkdir -p "$RUNS/random_target/$variant"
  for seed in $SEEDS; do jobs+=("$variant $seed $settings"); done
done
printf '%s\n' "${jobs[@]}" | xargs -P "$JOBS" -L 1 bash -c '
  variant=$1 seed=$2; shift 2
  dir="$0/random_target/$variant/seed$seed"
  if "$PYTHON" train.py task=random_target "$@" algo.name="$variant" seed="$seed" \
      epochs="$EPOCHS" task.num_envs="$ENVS" task.physics="$PHYSICS" \
      snapshot_epochs=[] checkpoint_every="$CHECKPOINT_EVERY" resume=auto \
      hydra.run.dir="$dir" $EXTRA > "$dir.log" 2>&1; then
    echo "done $variant seed=$seed"
  else
    echo "FAILED $variant seed=$seed (see $dir.log)"; exit 1
  fi
' "$RUNS"
