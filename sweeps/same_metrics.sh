#!/usr/bin/env bash
# Nine short runs whose metrics a refactoring must leave as they were (issue 34 asks for eight): the bit
# flip's BER and DQN; BER, DDPG and PPO on both snake tasks; HER on FetchReach.
#
#   bash sweeps/same_metrics.sh OUT [TREE]    # the runs, with the code of the checkout TREE
#   bash sweeps/same_metrics.sh compare BEFORE AFTER
# TREE (default: this checkout) lets one command run an older commit's worktree. `compare`
# names the first differing cell of each pair (the wall clock aside) and exits 1 on any.
# Needs: pip install -e ".[robotics]".
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
RUNS=(
  "bitflip_ber algo=ber task=bitflip epochs=6"
  "bitflip_dqn algo=dqn task=bitflip epochs=6"
  "fixed_ber algo=ber task=fixed_target epochs=4 task.num_envs=4"
  "fixed_ddpg algo=ddpg task=fixed_target epochs=4 task.num_envs=4"
  "fixed_ppo algo=ppo task=fixed_target epochs=3 task.num_envs=4"
  "random_ber algo=ber task=random_target epochs=4 task.num_envs=4"
  "random_ddpg algo=ddpg task=random_target epochs=4 task.num_envs=4"
  "random_ppo algo=ppo task=random_target epochs=3 task.num_envs=4"
  "fetch_her algo=her task=fetch_reach epochs=2"
)
if [ "${1:-}" = compare ]; then
  cd "$here"
  python - "$2" "$3" "${RUNS[@]%% *}" <<'PY'
import sys
from pathlib import Path

from ber_torchrl.branch import first_difference

before, after, names = Path(sys.argv[1]), Path(sys.argv[2]), sys.argv[3:]
differ = 0
for name in names:
    rows = sum(1 for _ in (before / name / "metrics.csv").open()) - 1
    where = first_difference(before / name, after / name, rows)
    print(f"{name}: {'same' if where is None else where}")
    differ += where is not None
sys.exit(1 if differ else 0)
PY
  exit
fi
out="$(mkdir -p "$1" && cd "$1" && pwd)"
cd "${2:-$here}"
for run in "${RUNS[@]}"; do
  name=${run%% *}
  echo "run $name in $out/$name"
  # shellcheck disable=SC2086
  PYTHONPATH=$PWD python train.py ${run#* } seed=3 eval_episodes=5 rerun.enabled=false \
    hydra.run.dir="$out/$name" > "$out/$name.log" 2>&1 || { echo "failed $name: see $out/$name.log"; exit 1; }
done
echo "done: ${#RUNS[@]} runs in $out"
