# @package _global_
# The paper's budget and learner settings for the soft snake (the paper leaves them open; see docs/results/snake).
# Applied after algo, so command-line overrides (algo.lr=...) still win. PPO keeps algo.ppo.
epochs: 10000  # the paper's budget (Sec. III-C)
algo:
  hidden_sizes: [256, 256]
  gamma: 0.99
  batch_size: 256
  updates_per_epoch: 50
  tau: 0.005
  lr: 1.0e-3
  ddpg: {actor_lr: 1.0e-4, noise_sigma: 0.2}  # the actor's learning rate, per learner
  td3: {actor_lr: 1.0e-4, noise_sigma: 0.2}
  sac: {actor_lr: 1.0e-4}
  warmup_epochs: 5
