# DQN (Mnih et al. 2015) with uniform replay: the paper's bit-flip baseline.
defaults:
  - /schema/algo@_here_
  - _self_

name: dqn
base: dqn
replay:
  _target_: ber_torchrl.build_replays.uniform
