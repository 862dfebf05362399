# The soft snake robot to random targets on the half ring d ∈ [0.3, 1] m, α ∈ [0, π], with the
# expanding-sectors curriculum over the training epochs, paper Sec. III-C-3.
defaults:
  - /schema/snake@_here_
  - _self_

name: random_target
env:
  _target_: ber_torchrl.envs.snake.SoftSnakeEnv  # built with the task's keys (target, dt, robot...)
