# FetchReach-v4 (gymnasium-robotics; pip install -e ".[robotics]"): the gripper moves by
# position deltas (mocap), so f = −a nearly undoes a step: BER's positive case.
defaults:
  - /schema/task@_here_
  - _self_

name: fetch_reach
action_space: continuous
num_envs: 4
env:
  _target_: ber_torchrl.envs.goal_gym.GoalGymEnv
  env_id: FetchReach-v4
  register: gymnasium_robotics  # the module whose import registers env_id
  back_step: negate  # f: ã = −a, or a dotted path to f(transition) -> ã
  set_state: fetch  # a backward trial starts with the gripper at the goal (the mocap moved there)
  max_steps: 50  # the id's own time limit
  # backward trials reset from a generator of their own: every learner's forward starts and
  # goals are the same for a seed (saved configs without the key: the gym's own, as before)
  paired: true
