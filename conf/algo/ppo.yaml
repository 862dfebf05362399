# PPO (Schulman et al. 2017): the paper's on-policy baseline, ClipPPOLoss with GAE.
# Each epoch's trials form the batch; updates_per_epoch minibatch steps are taken on it.
defaults:
  - algo_schema
  - _self_

name: ppo
base: ppo
replay: on_policy
lr: 3.0e-4
batch_size: 64
updates_per_epoch: 10
warmup_epochs: 0
