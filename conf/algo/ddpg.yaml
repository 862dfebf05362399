# DDPG (Lillicrap et al. 2016) with uniform replay.
defaults:
  - /schema/algo@_here_
  - _self_

name: ddpg
base: ddpg
replay:
  _target_: ber_torchrl.build_replays.uniform
