# The soft snake robot to the fixed target (0, 0.5) m, paper Sec. III-C-2.
defaults:
  - /schema/snake@_here_
  - _self_

name: fixed_target
env:
  _target_: ber_torchrl.envs.snake.SoftSnakeEnv  # built with the task's keys (target, dt, robot...)
