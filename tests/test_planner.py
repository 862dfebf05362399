"""The planner (the task's ceiling) acts through the simulator and reaches what it aims at."""

import pytest
import torch
from tensordict import TensorDict

from ber_torchrl.envs.snake import SoftSnakeEnv
from ber_torchrl.evaluation.snake_planner import GreedyPlanner, action_grid
from ber_torchrl.trials import run_trial, trial_stats


def test_action_grid_holds_every_bias_pair_with_both_waves():
    grid = action_grid((-1.0, 0.0, 1.0))
    assert grid.shape == (18, 3)
    assert len({tuple(row) for row in grid.tolist()}) == 18
    assert set(grid[:, 2].tolist()) == {-1.0, 1.0}


def test_planner_reaches_a_near_target_at_the_side():
    # 12 cm to the robot's left: a turn of 90° and a few periods of travel.
    env = SoftSnakeEnv(batch_size=2, max_steps=30)
    goals = torch.tensor([[0.0, 0.12], [0.0, -0.12]])
    start = TensorDict({env.goal_key: goals}, batch_size=[2])
    with torch.no_grad():
        stats = trial_stats(run_trial(env, GreedyPlanner(env, levels=(-1.0, 0.0, 1.0)), start), env)
    assert stats["success"].tolist() == [1.0, 1.0]


def test_planner_picks_the_action_whose_simulated_period_ends_nearest():
    env = SoftSnakeEnv(batch_size=1)
    td = env.reset(TensorDict({env.goal_key: torch.tensor([[0.3, 0.0]])}, batch_size=[1]))
    planner = GreedyPlanner(env, levels=(-1.0, 1.0), heading_weight=0.0)
    chosen = planner(td.clone())["action"]
    distances = []
    for action in planner.candidates:
        step = td.clone().set("action", action.reshape(1, 3))
        com = env.step(step)["next", "achieved_goal"]
        distances.append(torch.linalg.vector_norm(com - td[env.goal_key]).item())
    assert torch.equal(chosen[0], planner.candidates[min(range(8), key=distances.__getitem__)])


def test_planner_refuses_a_horizon_below_one():
    with pytest.raises(ValueError, match="horizon"):
        GreedyPlanner(SoftSnakeEnv(), horizon=0)
