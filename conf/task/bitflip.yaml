# The n-bit flipping game, paper Sec. II-C.
defaults:
  - /schema/bitflip@_here_
  - _self_

n_bits: 8
