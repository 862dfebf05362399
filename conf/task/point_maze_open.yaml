# PointMaze_Open-v3 (gymnasium-robotics; pip install -e ".[robotics]"): point_maze's ball in
# the open arena, without walls. SB3's DDPG + HER did not succeed once on the U-maze in 30,000
# env steps (issue 21), more than this machine gives 25 runs, so the study runs the open map.
defaults:
  - point_maze
  - _self_

name: point_maze_open
env:
  env_id: PointMaze_Open-v3
