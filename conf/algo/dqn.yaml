# DQN (Mnih et al. 2015) with uniform replay: the paper's bit-flip baseline.
defaults:
  - algo_schema
  - _self_

name: dqn
base: dqn
replay: uniform
