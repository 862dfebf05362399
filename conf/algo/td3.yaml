# TD3 (Fujimoto et al. 2018) with uniform replay.
defaults:
  - algo_schema
  - _self_

name: td3
base: td3
replay: uniform
