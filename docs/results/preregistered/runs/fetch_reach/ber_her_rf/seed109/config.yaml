algo:
  name: ber_her
  base: auto
  replay: ber_her
  gamma: 0.95
  lr: 0.001
  hidden_sizes:
  - 64
  - 64
  batch_size: 256
  updates_per_epoch: 200
  buffer_size: 1000000
  tau: 0.005
  warmup_epochs: 5
  eps_start: 1.0
  eps_end: 0.05
  eps_decay_epochs: 300
  actor_lr: 0.001
  noise_sigma: 0.2
  policy_delay: 2
  compile: false
  ppo:
    lr: 0.0003
    minibatch_size: 64
    passes: 10
    clip_epsilon: 0.2
    gae_lambda: 0.95
    entropy_coef: 0.001
  her:
    ratio: 0.8
    strategy: future
  ber:
    schedule:
      name: exponential
      p0: null
      p_end: 0.0
      rate: 0.002
      horizon: null
      count: episodes
    backward_trials: true
    p_trial: null
    backward_draws: true
    distil_at: null
    distil_trials: false
    cut_at_goal: true
    twin_filter: null
    backward_rows: drawn
    back_step: null
    time_reversal: true
    twin_goal: future
    future_share: 0.5
task:
  name: fetch_reach
  action_space: continuous
  num_envs: 4
  env:
    _target_: ber_torchrl.envs.goal_gym.GoalGymEnv
    env_id: FetchReach-v4
    register: gymnasium_robotics
    back_step: negate
    set_state: fetch
    max_steps: 50
    paired: true
  schema: task
seed: 109
epochs: 100
schedule_epochs: null
eval_episodes: 100
eval_every: 10
device: cpu
threads: 1
reproducible: false
checkpoint_every: 10
checkpoint_minutes: 5.0
progress_seconds: 60.0
snapshot_epochs:
- 0
resume: auto
overwrite: false
config_dir: null
branch: null
branch_epoch: null
branch_seed: null
rerun:
  enabled: false
  episode_every: 50
logger: []
wandb:
  project: ber_torchrl
  mode: auto
