"""TorchRL's partial steps (``envs.partial_steps``): a row not named in ``"_step"`` comes back as
it came with reward 0, and a named row as a step of the whole batch gives it, both in the snake
(one batched kernel) and in the goal-gymnasium env (one simulator per row), by one helper."""

import pytest
import torch
from tensordict import TensorDict

from ber_torchrl.envs.partial_steps import keep_unstepped
from ber_torchrl.envs.snake import SoftSnakeEnv

ROWS = torch.tensor([True, False, True])
MAZE = {"env_id": "PointMaze_UMaze-v3", "register": "gymnasium_robotics"}


def _as_given(step: TensorDict, given: TensorDict) -> bool:
    """The rows of ``step`` not in ROWS are ``given``'s, entry by entry, with reward 0."""
    kept, before = step[~ROWS], given[~ROWS]
    same = all(torch.equal(kept[key], before[key]) for key in kept.keys() if key != "reward")
    return same and bool((kept["reward"] == 0).all())


def test_keep_unstepped_takes_the_rows_not_stepped_from_the_input():
    done = torch.tensor([[False], [True], [False]])
    given = TensorDict(state=torch.arange(6.0).reshape(3, 2), done=done, batch_size=[3])
    out = TensorDict(state=-torch.ones(3, 2), done=~done, reward=torch.ones(3, 1), batch_size=[3])
    kept = keep_unstepped(given, out, ROWS)
    assert kept["state"].tolist() == [[-1, -1], [2, 3], [-1, -1]]
    assert kept["done"].flatten().tolist() == [True, True, True]
    assert kept["reward"].flatten().tolist() == [1, 0, 1]
    assert keep_unstepped(given, out, None) is out


def test_the_snake_steps_the_named_rows_as_the_whole_batch_and_keeps_the_others():
    env = SoftSnakeEnv(batch_size=3, task="random_target", seed=0)
    td = env.reset()
    td["action"] = torch.tensor([[0.5, -0.3, 1.0], [0.2, 0.9, -1.0], [-0.7, 0.1, 0.3]])
    whole = env.step(td.clone())["next"]
    partial = env.step(td.clone().set("_step", ROWS))["next"]
    assert (partial[ROWS] == whole[ROWS]).all()
    assert _as_given(partial, td)


def test_the_goal_gym_env_steps_the_named_rows_as_the_whole_batch_and_keeps_the_others():
    pytest.importorskip("gymnasium_robotics", reason="needs the robotics extra")
    from ber_torchrl.envs.goal_gym import GoalGymEnv

    envs = [GoalGymEnv(batch_size=[3], **MAZE) for _ in range(2)]
    for env in envs:
        env.set_seed(0)
    given = [
        env.reset().set("action", torch.tensor([[0.5, -0.3], [0.2, 0.9], [-0.7, 0.1]]))
        for env in envs
    ]
    whole = envs[0].step(given[0].clone())["next"]
    partial = envs[1].step(given[1].clone().set("_step", ROWS))["next"]
    assert (partial[ROWS] == whole[ROWS]).all()
    assert _as_given(partial, given[1])
