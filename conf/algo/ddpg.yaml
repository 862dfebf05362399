# DDPG (Lillicrap et al. 2016) with uniform replay.
defaults:
  - algo_schema
  - _self_

name: ddpg
base: ddpg
replay: uniform
