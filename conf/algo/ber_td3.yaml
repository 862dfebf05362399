# BER (paper Algorithm 1) on TD3 instead of DDPG: algo=ber's replays, schedule and trials,
# with TD3's twin critics, target smoothing and delayed policy update (algo.td3.policy_delay).
defaults:
  - /algo/ber@_here_
  - _self_

name: ber_td3
base: td3
