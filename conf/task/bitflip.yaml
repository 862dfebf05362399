# The n-bit flipping game, paper Sec. II-C.
defaults:
  - /schema/bitflip@_here_
  - _self_

n_bits: 8
env:
  _target_: ber_torchrl.envs.bitflip.BitFlipEnv  # built with task.n_bits and task.max_steps
