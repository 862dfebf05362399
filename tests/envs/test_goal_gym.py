"""Gymnasium goal envs through TorchRL's GymWrapper (the robotics extra): specs, the env's own
reward and goal test, reset to a given state, f = −a on FetchReach, and a BER run; the re-step
of the reversibility diagnostic (K of Eq. 2)."""

import pytest

from ber_torchrl.command_line import check_command_line
from ber_torchrl.config import ConfigError

pytest.importorskip(
    "gymnasium_robotics", reason="needs the robotics extra: pip install -e '.[robotics]'"
)

import numpy as np  # noqa: E402
import torch  # noqa: E402
from torchrl.envs.utils import check_env_specs  # noqa: E402

from ber_torchrl.build import build_parts  # noqa: E402
from ber_torchrl.envs.goal_gym import GoalGymEnv  # noqa: E402
from ber_torchrl.replay.transitions import valid_transitions  # noqa: E402
from ber_torchrl.reversibility import NEAR, random_trials, twin_k  # noqa: E402
from ber_torchrl.training import train  # noqa: E402
from ber_torchrl.transforms import BackStep  # noqa: E402
from tests.cli import train_cli  # noqa: E402
from tests.devices import DEVICES, UndevicedFactories, off_device  # noqa: E402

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
    torch.manual_seed(0)  # the actions (action_spec.rand draws from torch's generator)
    env = _make(FETCH, n=16)
    td = _random_steps(env, env.reset(), 3)
    td["action"] = env.action_spec.rand()
    forward = env.step(td)
    back = forward["next"].clone()
    back["action"] = env.back_step_action(forward)
    returned = env.step(back)["next"]["achieved_goal"]
    step = (forward["next", "achieved_goal"] - td["achieved_goal"]).norm(dim=-1)
    ratio = (returned - td["achieved_goal"]).norm(dim=-1) / step  # K of Eq. 2 per row
    # the arm lags the mocap, so a few twins land further off (K's 95th percentile: 0.31)
    assert ratio.median() < 0.25 and (ratio < 1).all(), ratio


def test_train_cli_ber_on_fetch_reach(tmp_path):
    run = ["algo=ber", "task=fetch_reach", "task.num_envs=2", "epochs=3", "eval_episodes=1"]
    result = train_cli(tmp_path / "run", *run, "threads=1")
    assert result.returncode == 0, result.stderr[-2000:]
    assert (tmp_path / "run" / "metrics.csv").exists()


@pytest.mark.parametrize("device", DEVICES)
def test_a_fetch_reach_run_lives_on_its_device_and_names_every_device(
    config_factory, tmp_path, device
):
    short = ("epochs=2", "eval_episodes=1", "rerun.enabled=false", "algo.warmup_epochs=1")
    sizes = ("algo.updates_per_epoch=2", "algo.batch_size=8", "algo.hidden_sizes=[16]")
    run = ("algo=ber", "task=fetch_reach", "task.num_envs=2", f"device={device}")
    config = config_factory(*run, *short, *sizes, "algo.buffer_size=2000")
    learner, _, _ = build_parts(config)
    assert off_device(learner, torch.device(device)) == []
    audit = UndevicedFactories()
    with audit:
        train(config, tmp_path, bar=False)
    assert not audit.sites, "tensors made with no device: " + ", ".join(sorted(audit.sites))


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


def test_maze_re_step_is_the_real_step_in_the_whole_observation():
    env = _make(MAZE)
    forward = valid_transitions(random_trials(_make({**MAZE, "max_steps": 20}, n=2), seed=0))
    reached = env.restep(forward)  # 40 transitions through a batch of 3
    torch.testing.assert_close(reached, forward["next", "state"], atol=1e-5, rtol=0)
    assert list(env.restep_spaces(reached)) == ["observation"]


def test_fetch_re_step_sets_the_gripper_not_the_arms_velocity():
    """Measured in goal space only: from an arm at rest, a step lands within 5 mm."""
    env = _make(FETCH)
    forward = valid_transitions(random_trials(_make({**FETCH, "max_steps": 6}, n=2), seed=0))
    reached = env.achieved_goal(env.restep(forward))
    error = (reached - forward["next", "achieved_goal"]).norm(dim=-1)
    assert (error < 5e-3).all(), error
    assert env.restep_spaces(reached) == {}


@pytest.mark.parametrize(
    "kwargs, low, high", [(FETCH, 0.0, NEAR), (MAZE, 1.0, 4.0)], ids=["fetch", "maze"]
)
def test_negated_action_is_nearly_reversible_on_fetch_and_not_on_the_maze(kwargs, low, high):
    """K of Eq. 2 in goal space: f = −a undoes a mocap step; a force-driven ball coasts on."""
    env = _make({**kwargs, "max_steps": 15}, n=4)
    trajectory = random_trials(env, seed=0)
    k = twin_k(env, BackStep(env).back_step(trajectory))["goal"]
    assert low < k.nanmedian() < high, k


def test_a_re_step_needs_a_state_setter():
    env = _make({**{k: v for k, v in MAZE.items() if k != "set_state"}, "max_steps": 2})
    forward = valid_transitions(random_trials(env, seed=0))
    with pytest.raises(ValueError, match="^task.env.set_state: "):
        env.restep(forward)


# -- time reversal (issue 36) -------------------------------------------------------------


def _time_reversed_twins(kwargs, n=4, seed=0, time_reversal=True):
    env = _make(kwargs, n=n, seed=seed)
    trajectory = random_trials(env, seed)
    return env, BackStep(env, time_reversal=time_reversal).back_step(trajectory)


def test_point_maze_time_reversed_twins_re_stepped_by_the_env_agree_to_k_median_0_4():
    maze = {**MAZE, "env_id": "PointMaze_Open-v3", "back_step": "ball", "max_steps": 100}
    env, twins = _time_reversed_twins(maze)
    k = twin_k(env, twins)["goal"]
    assert k.numel() > 100 and k.nanmedian() <= 0.4


def _velocity_along_motion(time_reversal):
    """The share of FetchReach's twins whose gripper velocity (grip_velp, entries 5-7 of the
    observation) at the state a twin acts in points along the twin's own motion, as a real
    step's velocity points along the step (the velocity of s_{t+1}, −v_{t+1} when reversed)."""
    _, twins = _time_reversed_twins(FETCH, time_reversal=time_reversal)
    motion = twins["next", "achieved_goal"] - twins["achieved_goal"]
    velocity = twins["state"][..., 5:8]
    moved = motion.norm(dim=-1) > 1e-4
    return ((velocity * motion).sum(-1) > 0)[moved].double().mean().item()


def test_fetch_reach_time_reversed_twins_velocities_point_along_their_motion():
    assert _velocity_along_motion(time_reversal=True) >= 0.95


def test_fetch_reach_twins_without_time_reversal_move_against_their_velocity():
    assert _velocity_along_motion(time_reversal=False) <= 0.05


def test_an_unknown_gym_env_is_its_own_time_reversal_unless_given_one():
    from ber_torchrl.envs.goal_gym_maps import identity, reversal_for, reverse_ball

    assert reversal_for("CartPole-v1", None) is identity
    assert (
        reversal_for("CartPole-v1", "ber_torchrl.envs.goal_gym_maps.reverse_ball") is reverse_ball
    )
    with pytest.raises(ValueError, match="task.env.reverse"):
        reversal_for("CartPole-v1", "no_such.reversal")
