algo:
  name: ddpg
  base: ddpg
  replay: uniform
  gamma: 0.99
  lr: 0.001
  hidden_sizes:
  - 256
  - 256
  batch_size: 256
  updates_per_epoch: 50
  buffer_size: 1000000
  tau: 0.005
  warmup_epochs: 5
  eps_start: 1.0
  eps_end: 0.05
  eps_decay_epochs: 300
  actor_lr: 0.0001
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
task:
  name: random_target
  action_space: continuous
  num_envs: 8
  env:
    _target_: ber_torchrl.envs.snake.SoftSnakeEnv
  schema: snake
  target:
  - 0.0
  - 0.5
  max_steps: 150
  dt: 0.04
  physics: fused
  w_1: -0.15
  w_2: -1.0
  success_reward: 50.0
  success_radius: 0.03
  back_step: paper
  robot:
    wiring: per_actuator
    wirings:
      per_actuator:
      - - 1
        - 3
      - - 1
        - 3
      - - 2
        - 4
      - - 2
        - 4
      - - 3
        - 1
      - - 3
        - 1
      - - 4
        - 2
      - - 4
        - 2
      - - 1
        - 3
      - - 1
        - 3
      - - 2
        - 4
      - - 2
        - 4
      per_section:
      - - 1
        - 3
      - - 2
        - 4
      - - 3
        - 1
      - - 4
        - 2
      - - 1
        - 3
      - - 2
        - 4
      - - 3
        - 1
      - - 4
        - 2
      - - 1
        - 3
      - - 2
        - 4
      - - 3
        - 1
      - - 4
        - 2
    p_m: 276.0
    b_m: 276.0
    k_b: 0.058
    period: 1.0
    length: 0.5
    density: 1.08
    mu_f: 0.2
    mu_b: 0.2
    mu_t: 0.3
    v_reg: 0.005
    segments_per_section: 4
seed: 1
epochs: 1250
schedule_epochs: null
eval_episodes: 100
device: cpu
threads: 1
checkpoint_every: 25
checkpoint_minutes: 5.0
progress_seconds: 60.0
snapshot_epochs:
- 0
- 12
- 62
- 125
resume: auto
overwrite: false
branch: null
branch_epoch: null
branch_seed: null
rerun:
  enabled: true
  episode_every: 50
