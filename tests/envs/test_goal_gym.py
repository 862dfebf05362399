"""Gymnasium goal envs through TorchRL's GymWrapper (the robotics extra): specs, the env's own
reward and goal test, reset to a given state, f = −a on FetchReach, and a BER run."""

import pytest

from ber_torchrl.command_line import check_command_line
from ber_torchrl.config import ConfigError

pytest.importorskip(
    "gymnasium_robotics", reason="needs the robotics extra: pip install -e '.[robotics]'"
)

import numpy as np  # noqa: E402
import torch  # noqa: E402
from torchrl.envs.utils import check_env_specs  # noqa: E402

from ber_torchrl.envs.goal_gym import GoalGymEnv  # noqa: E402
from tests.cli import train_cli  # noqa: E402

FETCH = {"env_id": "FetchReach-v4", "register": "gymnasium_robotics", "set_state": "fetch"}
MAZE = {
    "env_id": "PointMaze_UMaze-v3",
    "register": "gymnasium_robotics",
    "set_state": "point_maze",
    "gym_kwargs": {"continuing_task": False},
}


def _make(kwargs, n=3, seed=0):
    env = GoalGymEnv(batch_size=[n], **kwargs)
    env.set_seed(seed)
    return env


def _random_steps(env, td, steps):
    for _ in range(steps):
        td["action"] = env.action_spec.rand()
        td = env.step(td)["next"]
    return td


@pytest.mark.parametrize("kwargs", [FETCH, MAZE], ids=["fetch", "maze"])
def test_specs(kwargs):
    check_env_specs(_make(kwargs))


@pytest.mark.parametrize("kwargs", [FETCH, MAZE], ids=["fetch", "maze"])
def test_reward_and_goal_test_are_gymnasiums(kwargs):
    env = _make(kwargs)
    td = env.reset()
    td["action"] = env.action_spec.rand()
    out = env.step(td)["next"]
    achieved, goal = out["achieved_goal"], out["desired_goal"]
    near = goal + 0.01  # within both envs' thresholds (0.05 and 0.45)
    for a in (achieved, near):
        own = env._gym.compute_reward(a.double().numpy(), goal.double().numpy(), {})
        ours = env.compute_reward(
            out["state"], td["action"], torch.cat([out["state"][..., : -a.shape[-1]], a], -1), goal
        )
        np.testing.assert_allclose(ours.squeeze(-1).numpy(), own, rtol=1e-6)
    assert env.goal_reached(near, goal).all()
    np.testing.assert_allclose(
        out["reward"].squeeze(-1).numpy(),
        env._gym.compute_reward(achieved.double().numpy(), goal.double().numpy(), {}),
        rtol=1e-6,
    )


@pytest.mark.parametrize("kwargs", [FETCH, MAZE], ids=["fetch", "maze"])
def test_an_episode_ends_where_it_reaches_its_goal(kwargs):
    """As every env's here: success is the first step at the goal (gymnasium only truncates)."""
    env = _make(kwargs)
    td = env.reset()
    at_goal = env.reset(td.select("state").set("desired_goal", td["achieved_goal"].clone()))
    at_goal["action"] = torch.zeros_like(env.action_spec.rand())
    out = env.step(at_goal)["next"]
    assert out["terminated"].all() and out["done"].all()
    td["action"] = env.action_spec.rand()
    out = env.step(td)["next"]
    reached = env.goal_reached(out["achieved_goal"], out["desired_goal"])
    assert torch.equal(out["terminated"], reached.reshape(out["terminated"].shape))


def test_fetch_reset_to_a_given_state_moves_the_gripper_there():
    env = _make(FETCH)
    start = env.reset()
    backward = env.backward_start(start)
    placed = env.reset(backward)
    moved = (start["achieved_goal"] - start["desired_goal"]).norm(dim=-1)
    error = (placed["achieved_goal"] - start["desired_goal"]).norm(dim=-1)
    # exact where the arm reaches; a goal at the table's height stops the fingers ≈ 2 cm
    # above it, still within the env's own success radius (5 cm)
    assert (moved > 0.02).all() and (error < 0.03).all() and (error < 1e-3).any(), error
    assert env.goal_reached(placed["achieved_goal"], start["desired_goal"]).all()
    torch.testing.assert_close(placed["desired_goal"], start["achieved_goal"])


def test_maze_reset_to_a_given_state_restores_it():
    env = _make(MAZE)
    later = _random_steps(env, env.reset(), 5)
    placed = env.reset(later.select("state", "desired_goal"))
    torch.testing.assert_close(placed["state"], later["state"])
    torch.testing.assert_close(placed["desired_goal"], later["desired_goal"])


def test_fetch_negated_action_nearly_undoes_a_step():
    env = _make(FETCH, n=4)
    td = _random_steps(env, env.reset(), 3)
    td["action"] = env.action_spec.rand()
    forward = env.step(td)
    back = forward["next"].clone()
    back["action"] = env.back_step_action(forward)
    returned = env.step(back)["next"]["achieved_goal"]
    step = (forward["next", "achieved_goal"] - td["achieved_goal"]).norm(dim=-1)
    error = (returned - td["achieved_goal"]).norm(dim=-1)
    assert (error < 0.25 * step).all(), (error, step)


def test_train_cli_ber_on_fetch_reach(tmp_path):
    run = ["algo=ber", "task=fetch_reach", "task.num_envs=2", "epochs=3", "eval_episodes=1"]
    result = train_cli(tmp_path / "run", *run, "threads=1")
    assert result.returncode == 0, result.stderr[-2000:]
    assert (tmp_path / "run" / "metrics.csv").exists()


@pytest.mark.parametrize(
    "override, message",
    [
        ("task.env.env_id=FetchRech-v4", "task.env.env_id: 'FetchRech-v4' is not a registered"),
        ("task.env.env_id=CartPole-v1", "task.env.env_id: CartPole-v1 is not a goal env"),
    ],
)
def test_bad_gymnasium_id_is_one_line(tmp_path, override, message):
    result = train_cli(tmp_path / "run", "algo=ber", "task=fetch_reach", "epochs=1", override)
    assert result.returncode != 0
    lines = [line for line in result.stderr.splitlines() if line.startswith("error:")]
    assert len(lines) == 1 and message in lines[0], result.stderr[-1000:]
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(
    "override, key",
    [
        ("task.env.env_id=FetchRech-v4", "task.env.env_id"),
        ("task.env.back_step=nowhere.f", "task.env.back_step"),
        ("task.env.register=no_such_module", "task.env.register"),
    ],
)
def test_bad_goal_env_argument_is_refused_by_the_command_line_check(tmp_path, override, key):
    """The check that runs before Hydra makes any directory (``command_line``)."""
    with pytest.raises(ConfigError, match=f"^{key}: "):
        check_command_line(
            ["algo=ber", "task=fetch_reach", override, f"hydra.run.dir={tmp_path}/run"]
        )
    assert not (tmp_path / "run").exists()
