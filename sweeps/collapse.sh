#!/usr/bin/env bash
# Issue 22's collapse study: counterfactual branches (train.py branch=<run> branch_epoch=N) of
# the paper-budget runs that collapse on random targets (BER seeds 1 and 2, HER seed 0), each
# branch changing one thing at epoch N and running AFTER epochs on. Each finished branch's
# config.yaml, metrics.csv and summary.json are kept in ARCHIVE and, with COMMIT=1, committed,
# so rerunning the command continues the study on any machine.
#
#   bash sweeps/collapse.sh [RUNS_DIR] [JOBS]
#   POINTS="ber/seed2:10" VARIANTS="control no_draws" AFTER=30 bash sweeps/collapse.sh
#
# The screen behind algo=ber_distil (docs/results/snake/collapse.md): R_b's draws off from the
# epoch after each eight-seed BER run's moving success first reached 0.5 (a full window):
#   PARENTS=docs/results/snake/paper_budget/eight_seeds/runs/random_target \
#   POINTS="ber/seed0:11 ber/seed1:34 ber/seed2:12 ber/seed3:14" VARIANTS=no_draws AFTER=120 \
#   ARCHIVE=docs/results/snake/collapse/distil_screen bash sweeps/collapse.sh runs/distil_screen
#
# Then: python -m ber_torchrl.report collapse docs/results/snake/collapse/runs \
#         --out docs/results/snake/collapse
set -euo pipefail
cd "$(dirname "$0")/.."
source sweeps/commit.sh
RUNS=${1:-runs/collapse}
JOBS=${2:-1}
AFTER=${AFTER:-30}
ARCHIVE=${ARCHIVE:-docs/results/snake/collapse/runs}
COMMIT=${COMMIT:-1}
PARENTS=${PARENTS:-docs/results/snake/paper_budget/runs/random_target}
# parent:branch epoch, a little before each collapse (BER seed 2 falls below 0.2 by epoch 20,
# seed 1 by 54, HER seed 0 by 46); the first three first, so that each parent has one soon
POINTS=${POINTS:-ber/seed2:10 ber/seed1:40 her/seed0:36 ber/seed2:14 ber/seed1:46 her/seed0:42}
declare -A OVERRIDES=(
  [control]=""                                   # nothing: the parent, replayed whole
  [placebo]="branch_seed=1"                      # other minibatches and noise from N
  [placebo2]="branch_seed=2"                     # and two more, to tell chance from cause
  [placebo3]="branch_seed=3"
  [no_draws]="algo.ber.backward_draws=false"     # no minibatch rows from R_b
  [no_trials]="algo.ber.backward_trials=false"   # no backward trials
  [exact_f]="task.back_step=exact"               # the exact back-step map for new twins
  [half_p]="algo.ber.schedule.p0=0.25"           # P_{t,b} halved
  [heading]="task.w_2=-0.5"                      # half the reward's heading weight
  [twin_filter]="algo.ber.twin_filter=1.0"       # new twins kept only where Eq. 2 holds, K <= 1
  [her_half]="algo.her.ratio=0.4"                # HER: half the relabelled share
)
BER_VARIANTS="control placebo placebo2 placebo3 no_draws no_trials exact_f half_p heading twin_filter"
HER_VARIANTS="control placebo placebo2 placebo3 heading her_half"
DDPG_VARIANTS="control placebo placebo2 placebo3 heading"
echo "collapse study: branches at ${POINTS// /, }, $AFTER epochs each, into $RUNS, kept in $ARCHIVE"

keep() {  # keep RUN_DIR KEPT_DIR: the branch's small files, committed with COMMIT=1
  mkdir -p "$2"
  cp "$1"/config.yaml "$1"/metrics.csv "$1"/summary.json "$2"/
  if [ "$COMMIT" = 1 ]; then commit_kept "$2" "Collapse study: ${2#"$ARCHIVE"/} kept"; fi
}

run_branch() {  # run_branch PARENT EPOCH VARIANT
  local parent=$1 epoch=$2 variant=$3
  local name="$parent/epoch$epoch/$variant"
  if [ -f "$ARCHIVE/$name/summary.json" ]; then echo "kept already: $name"; return; fi
  echo "start $name"
  # shellcheck disable=SC2086  # the overrides are words
  if python train.py "branch=$PARENTS/$parent" "branch_epoch=$epoch" "epochs=$((epoch + AFTER))" \
      ${OVERRIDES[$variant]} eval_episodes=0 threads=1 rerun.enabled=false resume=auto \
      progress_seconds=600 "hydra.run.dir=$RUNS/$name" > "$RUNS/$name.log" 2>&1; then
    if keep "$RUNS/$name" "$ARCHIVE/$name"; then echo "done $name"; else echo "FAILED to keep $name" >&2; fi
  else
    echo "FAILED $name (exit $?): $(tail -n 1 "$RUNS/$name.log")" >&2
  fi
}

jobs_list=()
for point in $POINTS; do
  parent=${point%%:*}
  epoch=${point##*:}
  variants=$BER_VARIANTS
  [[ $parent == her/* ]] && variants=$HER_VARIANTS
  [[ $parent == ddpg/* ]] && variants=$DDPG_VARIANTS
  for variant in ${VARIANTS:-$variants}; do
    [[ " $variants " == *" $variant "* ]] || continue
    mkdir -p "$RUNS/$parent/epoch$epoch"
    jobs_list+=("$parent $epoch $variant")
  done
done
for job in "${jobs_list[@]}"; do
  # shellcheck disable=SC2086
  run_branch $job &
  while [ "$(jobs -rp | wc -l)" -ge "$JOBS" ]; do wait -n || true; done
done
wait
echo "collapse study: finished; branches kept in $ARCHIVE"
