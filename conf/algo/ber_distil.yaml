# BER whose distillation is done at once: algo=ber (the paper's BER), except that R_b is
# drawn no more (P_{t,b} = 0) from the epoch after the moving success over the last 50
# episodes first reaches 0.5; backward trials go on with P_b's schedule. Why: the collapse
# study (docs/results/snake/collapse.md) found R_b's draws behind BER's collapses.
defaults:
  - /algo/ber@_here_
  - _self_

name: ber_distil
ber:
  distil_at: 0.5
