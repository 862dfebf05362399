# @package _global_
# PointMaze_Open's learner settings: FetchReach's (conf/tuning/fetch_reach.yaml: the RL Zoo's
# documented HER settings), with γ = 0.99 for episodes of up to 300 steps. The Zoo documents
# none for PointMaze. Shared with SB3's reference run (benchmarks/sb3_goal_her.py).
defaults:
  - fetch_reach
  - _self_

epochs: 25  # 100 episodes of at most 300 steps: 30,000 env steps at most
algo:
  gamma: 0.99
  updates_per_epoch: 1200  # one per env step of a full epoch (4 episodes × 300 steps)
  warmup_epochs: 1  # 1,200 env steps before the first update (FetchReach: 1,000)
