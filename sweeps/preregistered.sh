#!/usr/bin/env bash
# The pre-registered study of issue 36: its arms, seeds and budgets are fixed in
# docs/results/preregistered/PLAN.md, committed before its first run. Seed by seed, every arm
# of a part runs before the next seed, JOBS at a time, so that each finished seed is a
# complete set of pairs. Each finished run is archived and committed in
# docs/results/preregistered/runs/<task>/<arm>/seed<N> as it ends, so rerunning this command
# continues the study on any machine (a stopped run resumes from its checkpoint).
# Needs: pip install -e ".[robotics,bench]".
#
#   bash sweeps/preregistered.sh [RUNS_DIR] [JOBS]                 # every part, in the plan's order
#   PARTS=snake SEEDS="100 101" ARMS="ddpg ber" bash sweeps/preregistered.sh
# Then: python -m ber_torchrl.report preregistered docs/results/preregistered/runs --out docs/results/preregistered
# OVERRIDES: more train.py overrides for every run (a smoke test's tiny budget; not the study's).
set -euo pipefail
cd "$(dirname "$0")/.."
source sweeps/commit.sh
export RUNS=${1:-runs/preregistered}
JOBS=${2:-2}
export ARCHIVE=${ARCHIVE:-docs/results/preregistered/runs}
export COMMIT=${COMMIT:-1}

# Each arm's train.py overrides (PLAN.md, "Arms, seeds and budgets"); sb3_her is SB3's.
declare -A ARM=(
  [her]="algo=her"
  [ber_her]="algo=ber_her"
  [ber_her_rf]="algo=ber_her algo.ber.time_reversal=true algo.ber.twin_goal=future"
  [ber_her_trials]="algo=ber_her algo.ber.backward_draws=false"
  [ber_her_r]="algo=ber_her algo.ber.time_reversal=true task.env.back_step=ball"
  [ddpg]="algo=ddpg"
  [ber]="algo=ber"
  [ber_r]="algo=ber algo.ber.time_reversal=true"
  [ber_handoff]="algo=ber_handoff"
)
# Each part: its task, arms, seeds and the overrides of every run (budget and tests).
declare -A TASK=(
  [fetch_reach]=fetch_reach [snake]=random_target [point_maze]=point_maze_open
  [fetch_reach_ddpg]=fetch_reach
)
declare -A ARMS_OF=(
  [fetch_reach]="her ber_her ber_her_rf ber_her_trials sb3_her"
  [snake]="ddpg ber ber_handoff"
  [point_maze]="her ber_her ber_her_r"
  [fetch_reach_ddpg]="ddpg ber ber_r"
)
declare -A SEEDS_OF=(
  [fetch_reach]="$(seq -s ' ' 100 115)" [snake]="$(seq -s ' ' 100 123)"
  [point_maze]="$(seq -s ' ' 100 115)" [fetch_reach_ddpg]="$(seq -s ' ' 100 107)"
)
declare -A BUDGET=(
  [fetch_reach]="eval_every=10 eval_episodes=100 checkpoint_every=10"
  [fetch_reach_ddpg]="eval_every=10 eval_episodes=100 checkpoint_every=10"
  [point_maze]="eval_every=5 eval_episodes=100 checkpoint_every=5"
  [snake]="epochs=200 task.num_envs=10 eval_every=25 eval_episodes=50 checkpoint_every=25"
)

# run_arm TASK ARM SEED OVERRIDES...: one run, archived and committed once it has finished.
run_arm() {
  local task=$1 arm=$2 seed=$3; shift 3
  local run="$RUNS/$task/$arm/seed$seed" kept="$ARCHIVE/$task/$arm/seed$seed"
  if [ -f "$kept/summary.json" ]; then echo "archived already: $task $arm seed=$seed"; return; fi
  mkdir -p "$(dirname "$run")"
  echo "start $task $arm seed=$seed in $run"
  if [ "$arm" = sb3_her ]; then
    local epochs
    epochs=$(python -c "from omegaconf import OmegaConf; print(OmegaConf.load('conf/tuning/$task.yaml').epochs)")
    python benchmarks/sb3_goal_her.py --task "$task" --seed "$seed" --epochs "$epochs" \
      --out "$run" > "$run.log" 2>&1 || { echo "failed $task $arm seed=$seed: see $run.log"; return 1; }
    mkdir -p "$(dirname "$kept")" && cp -r "$run" "$kept"
  else
    python train.py task="$task" seed="$seed" resume=auto hydra.run.dir="$run" \
      snapshot_epochs="[0]" rerun.enabled=false "$@" > "$run.log" 2>&1 \
      || { echo "failed $task $arm seed=$seed: see $run.log"; return 1; }
    python -m ber_torchrl.archive "$run" --into "$(dirname "$kept")" > /dev/null \
      || { echo "failed to archive $task $arm seed=$seed (the run is in $run)"; return 1; }
  fi
  if [ "$COMMIT" = 1 ]; then
    commit_kept "$kept" "Pre-registered study: $task/$arm/seed$seed archived" || return 1
  fi
  echo "done $task $arm seed=$seed"
}
export -f run_arm commit_kept

for part in ${PARTS:-}; do
  [ -n "${TASK[$part]:-}" ] || { echo "error: PARTS: no part '$part'; one of ${!TASK[*]}" >&2; exit 2; }
done
for arm in ${ARMS:-}; do
  [ -n "${ARM[$arm]:-}" ] || [ "$arm" = sb3_her ] || { echo "error: ARMS: no arm '$arm'; one of ${!ARM[*]} sb3_her" >&2; exit 2; }
done
status=0
for part in ${PARTS:-fetch_reach snake point_maze fetch_reach_ddpg}; do
  task=${TASK[$part]}
  for seed in ${SEEDS:-${SEEDS_OF[$part]}}; do
    for arm in ${ARMS:-${ARMS_OF[$part]}}; do
      echo "$task $arm $seed ${ARM[$arm]:-} ${BUDGET[$part]} ${OVERRIDES:-}"
    done | sed 's/[[:space:]]*$//' | xargs -P "$JOBS" -L 1 bash -c 'run_arm "$@"' _ || status=1
    # (xargs -L joins a line that ends in a blank to the next: hence the sed)
  done
done
if [ "$status" = 0 ]; then end=finished; else end="finished, with failed runs (above)"; fi
echo "pre-registered study: $end; runs in $RUNS, archived in $ARCHIVE"
exit "$status"
