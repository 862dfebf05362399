# HER (Andrychowicz et al. 2017) on the task's off-policy learner, via TorchRL's HERReplayBuffer.
defaults:
  - /schema/algo@_here_
  - _self_

name: her
replay:
  _target_: ber_torchrl.build_replays.her
her:
  ratio: 0.8
  strategy: future
