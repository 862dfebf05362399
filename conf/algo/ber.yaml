# BER (paper Algorithm 1) on the task's off-policy learner (algo.base: auto = DQN on discrete
# tasks, DDPG on continuous ones). P_{t,b}: the snake's exponential decay (Sec. III-C);
# conf/tuning/bitflip.yaml sets the bit flip's step (Sec. II-C).
defaults:
  - /schema/algo@_here_
  - _self_

name: ber
replay:
  _target_: ber_torchrl.build_replays.ber
ber:
  schedule:
    name: exponential  # 0.5·exp(−0.002 i) until episode 2,500, then 0
    count: episodes  # the paper's epoch is one episode, whatever task.num_envs
  backward_trials: true
  p_trial: null  # P_b; null = P_{t,b}
  backward_draws: true  # false: P_{t,b} = 0, backward trials kept
  cut_at_goal: true  # reversed episodes end at their goal
  backward_rows: drawn  # all: the whole batch steps, the rest masked (runs saved before it)
