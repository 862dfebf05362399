# TD3 (Fujimoto et al. 2018) with uniform replay.
defaults:
  - /schema/algo@_here_
  - _self_

name: td3
base: td3
replay:
  _target_: ber_torchrl.build_replays.uniform
