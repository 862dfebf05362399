# PointMaze_UMaze-v3 (gymnasium-robotics; pip install -e ".[robotics]"): a force-driven ball
# with its velocity in the state, so a twin (s', −a, s) is physically inconsistent: f = −a is
# the naive map, kept as BER's negative control.
defaults:
  - /schema/task@_here_
  - _self_

name: point_maze
action_space: continuous
num_envs: 4
env:
  _target_: ber_torchrl.envs.goal_gym.GoalGymEnv
  env_id: PointMaze_UMaze-v3
  register: gymnasium_robotics
  # f: ã = −a (reverses the force, not the motion); ball: from the ball's equations of motion,
  # for time-reversed twins (algo.ber.time_reversal=true)
  back_step: negate
  set_state: point_maze  # a backward trial starts with the ball at the goal, at rest as at a reset
  max_steps: 300
  # backward trials reset from a generator of their own: every learner's forward starts and
  # goals are the same for a seed (saved configs without the key: the gym's own, as before)
  paired: true
  gym_kwargs:
    continuing_task: false  # an episode ends at the goal
