# SAC (Haarnoja et al. 2018) with uniform replay.
defaults:
  - /schema/algo@_here_
  - _self_

name: sac
base: sac
replay:
  _target_: ber_torchrl.build_replays.uniform
