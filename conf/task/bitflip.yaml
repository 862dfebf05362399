# The n-bit flipping game, paper Sec. II-C.
defaults:
  - bitflip_schema
  - _self_

n_bits: 8
