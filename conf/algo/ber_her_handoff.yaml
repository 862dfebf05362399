# BER+HER that hands off to HER: algo=ber_her until the moving success over the last 50
# episodes first reaches 0.5, then R_b is drawn no more and the backward trials end (as
# algo=ber_handoff does for BER on DDPG), so that from there it is plain HER.
defaults:
  - /algo/ber_her@_here_
  - _self_

name: ber_her_handoff
ber:
  distil_at: 0.5
  distil_trials: true
