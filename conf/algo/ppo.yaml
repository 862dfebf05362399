# PPO (Schulman et al. 2017): the paper's on-policy baseline, ClipPPOLoss with GAE.
# Each epoch's trials form the batch; algo.ppo.passes passes of minibatch steps are taken on it.
defaults:
  - /schema/algo@_here_
  - _self_

name: ppo
base: ppo
replay:
  _target_: ber_torchrl.build_replays.on_policy
warmup_epochs: 0
