# BER (paper Algorithm 1) on the task's off-policy learner (algo.base: auto = DQN on discrete
# tasks, DDPG on continuous ones). schedule.name=paper: the paper's P_{t,b} for the task.
defaults:
  - /schema/algo@_here_
  - _self_

name: ber
replay: ber
ber:
  schedule:
    name: paper
  backward_trials: true
  p_trial: null  # P_b; null = P_{t,b}
