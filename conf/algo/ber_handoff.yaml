# BER that hands off to its base: algo=ber_distil (R_b drawn no more from the epoch after the
# moving success over the last 50 episodes first reaches 0.5), and the backward trials end
# there too (P_b = 0), so that from then on it is plain DDPG. Why: in the one collapse of
# ber_distil's 8 seeds, a branch without backward trials held where the control collapsed
# (docs/results/snake/collapse.md).
defaults:
  - /algo/ber_distil@_here_
  - _self_

name: ber_handoff
ber:
  distil_trials: true
