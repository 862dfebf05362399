# @package _global_
# FetchReach's learner settings: the RL Zoo's documented HER settings for FetchReach (its
# hyperparams/tqc.yml entry, the one with a published agent: [64, 64], batch 256, γ = 0.95,
# learning rate 1e-3, learning_starts 1,000, 20,000 steps), on DDPG, shared with SB3's
# reference run (benchmarks/sb3_goal_her.py), so that both learners differ only in their code.
epochs: 100  # 400 episodes of at most 50 steps: the Zoo's 20,000 env steps at most
algo:
  hidden_sizes: [64, 64]
  gamma: 0.95
  batch_size: 256
  updates_per_epoch: 200  # one per env step of a full epoch (4 episodes × 50 steps)
  tau: 0.005  # SB3's DDPG default (the Zoo sets none)
  lr: 1.0e-3
  # SB3's DDPG has one learning rate for both networks: the actor's is algo.lr too
  ddpg: {actor_lr: 1.0e-3, noise_sigma: 0.2}
  td3: {actor_lr: 1.0e-3, noise_sigma: 0.2}
  sac: {actor_lr: 1.0e-3}
  warmup_epochs: 5  # the Zoo's learning_starts: 1,000 env steps
