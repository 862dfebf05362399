# SAC (Haarnoja et al. 2018) with uniform replay.
defaults:
  - algo_schema
  - _self_

name: sac
base: sac
replay: uniform
