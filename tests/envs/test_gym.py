"""Gymnasium registrations: env checkers, rewards equal to the TorchRL env's, seeding, SB3."""

import gymnasium
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env as gymnasium_check_env
from hypothesis import given, settings
from hypothesis import strategies as st

import ber_torchrl.envs.gym  # noqa: F401  (registers the envs)
from ber_torchrl.envs import BitFlipEnv
from ber_torchrl.envs.snake import STATE_DIM, SoftSnakeEnv


def _make(n_bits=6, **kwargs):
    return gymnasium.make("BitFlip-v0", n_bits=n_bits, **kwargs)


def _rollout(env, seed, actions):
    """Observations and step results of ``actions`` from ``reset(seed=seed)``, resetting at ends."""
    obs, _ = env.reset(seed=seed)
    records = [obs]
    for action in actions:
        obs, reward, terminated, truncated, _ = env.step(action)
        records.append((obs, reward, terminated, truncated))
        if terminated or truncated:
            obs, _ = env.reset()
            records.append(obs)
    return records


def test_registered_with_the_requested_size():
    env = _make(n_bits=11)
    assert env.action_space == gymnasium.spaces.Discrete(11)
    assert set(env.observation_space.spaces) == {"observation", "achieved_goal", "desired_goal"}
    assert env.observation_space["desired_goal"].shape == (11,)


def test_gymnasium_env_checker_passes():
    gymnasium_check_env(_make().unwrapped, skip_render_check=True)


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**16),
    actions=st.lists(st.integers(0, 5), min_size=1, max_size=30),
)
def test_steps_equal_the_torchrl_envs(seed, actions):
    gym_env = _make(n_bits=6)
    obs, _ = gym_env.reset(seed=seed)
    env = BitFlipEnv(6, seed=seed)
    td = env.reset()
    for action in actions:
        np.testing.assert_array_equal(obs["observation"], td["state"].numpy())
        np.testing.assert_array_equal(obs["desired_goal"], td["desired_goal"].numpy())
        obs, reward, terminated, truncated, info = gym_env.step(action)
        td["action"] = torch.tensor(action)
        out = env.step(td)["next"]
        assert reward == out["reward"].item()
        assert terminated == out["terminated"].item() == info["is_success"]
        assert truncated == out["truncated"].item()
        assert reward == gym_env.unwrapped.compute_reward(
            obs["achieved_goal"], obs["desired_goal"], info
        )
        if terminated or truncated:
            obs, _ = gym_env.reset()
            td = env.reset()
        else:
            td = out


@pytest.mark.parametrize("batch_shape", [(7,), (3, 4)])
def test_compute_reward_is_vectorised(batch_shape):
    env = _make(n_bits=5).unwrapped
    rng = np.random.default_rng(0)
    achieved = rng.integers(0, 2, (*batch_shape, 5), dtype=np.int8)
    desired = achieved.copy()
    desired.reshape(-1, 5)[::2, 0] ^= 1  # every other goal differs in one bit
    rewards = env.compute_reward(achieved, desired, None)
    assert rewards.shape == batch_shape and rewards.dtype == np.float32
    rows = zip(achieved.reshape(-1, 5), desired.reshape(-1, 5), strict=True)
    expected = np.array([env.compute_reward(a, d, {}) for a, d in rows])
    np.testing.assert_array_equal(rewards.reshape(-1), expected)
    assert set(expected) == {-1.0, 0.0}


def test_same_seed_same_episodes_and_other_seed_others():
    actions = [0, 1, 2, 3, 4, 5] * 5
    first = _rollout(_make(), 7, actions)
    again = _rollout(_make(), 7, actions)
    other = _rollout(_make(), 8, actions)
    assert repr(first) == repr(again)
    assert repr(first) != repr(other)


def test_reset_options_give_the_start_and_goal():
    env = _make(n_bits=4)
    obs, _ = env.reset(options={"state": [0, 0, 0, 0], "desired_goal": [0, 1, 0, 0]})
    np.testing.assert_array_equal(obs["observation"], [0, 0, 0, 0])
    _, reward, terminated, _, _ = env.step(1)
    assert reward == 0.0 and terminated


def test_step_before_reset_is_an_error():
    with pytest.raises(RuntimeError, match="reset"):
        _make().unwrapped.step(0)


# -- Stable-Baselines3 (not a dev dependency: the ``bench`` extra) -----------------------


def test_a_fractional_action_is_refused_not_rounded():
    env = _make(4)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="'action' must be integer bit indices"):
        env.step(2.5)


def test_sb3_env_checker_passes():
    env_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    env_checker.check_env(_make().unwrapped)  # raises on failure


def test_sb3_dqn_with_her_runs_on_the_registered_env():
    sb3 = pytest.importorskip("stable_baselines3")
    model = sb3.DQN(
        "MultiInputPolicy",
        _make(n_bits=4),
        replay_buffer_class=sb3.HerReplayBuffer,
        learning_starts=8,
        batch_size=16,
        policy_kwargs={"net_arch": [16]},
        seed=0,
    )
    model.learn(40)
    assert model.num_timesteps == 40 and model.replay_buffer.size() > 0


# -- SoftSnake-v0 ------------------------------------------------------------------------


def _snake(**kwargs):
    kwargs.setdefault("max_steps", 3)
    return gymnasium.make("SoftSnake-v0", **kwargs)


SNAKE_ACTIONS = np.array([[0.5, -0.3, 1.0], [-0.8, 0.2, -1.0], [1.0, 1.0, 0.0]], np.float32)


def test_snake_gymnasium_env_checker_passes():
    with pytest.warns(UserWarning, match="infinity"):  # unbounded positions, as in the TorchRL spec
        gymnasium_check_env(_snake().unwrapped, skip_render_check=True)


def test_snake_steps_equal_the_torchrl_envs():
    gym_env = _snake(task="random_target", evaluation=True)
    obs, _ = gym_env.reset(seed=3)
    env = SoftSnakeEnv(task="random_target", evaluation=True, max_steps=3, seed=3)
    td = env.reset()
    for action in SNAKE_ACTIONS:
        np.testing.assert_array_equal(obs["desired_goal"], td["desired_goal"].numpy())
        obs, reward, terminated, truncated, info = gym_env.step(action)
        td["action"] = torch.as_tensor(action)
        td = env.step(td)["next"]
        assert reward == td["reward"].item()
        assert (terminated, truncated) == (td["terminated"].item(), td["truncated"].item())
        np.testing.assert_array_equal(obs["achieved_goal"], td["achieved_goal"].numpy())
        np.testing.assert_array_equal(obs["observation"][:STATE_DIM], td["state"].numpy())
    assert truncated


def test_snake_compute_reward_is_vectorised_over_relabelled_goals():
    env = _snake().unwrapped
    env.reset(seed=0)
    infos, achieved = [], []
    for action in SNAKE_ACTIONS:
        obs, _, _, _, info = env.step(action)
        infos.append(info)
        achieved.append(obs["achieved_goal"])
    goals = np.array([[0.0, 0.5], [0.01, 0.0], [-0.3, 0.2]], np.float32)  # relabelled
    rewards = env.compute_reward(np.array(achieved), goals, np.array(infos))
    assert rewards.shape == (3,)
    state = torch.as_tensor(np.stack([i["state"] for i in infos]))
    expected = env.torchrl_env.compute_reward(None, None, state, torch.as_tensor(goals))
    np.testing.assert_array_equal(rewards, expected.squeeze(-1).numpy())
    for row in range(3):
        assert rewards[row] == env.compute_reward(achieved[row], goals[row], infos[row])


def test_snake_compute_reward_without_the_state_is_an_error():
    env = _snake().unwrapped
    with pytest.raises(ValueError, match=r"info\['state'\]"):
        env.compute_reward(np.zeros(2), np.zeros(2), {})


def test_snake_same_seed_same_targets():
    def targets(seed):
        env = _snake(task="random_target", evaluation=True)
        first = env.reset(seed=seed)[0]["desired_goal"]
        return np.stack([first] + [env.reset()[0]["desired_goal"] for _ in range(3)])

    np.testing.assert_array_equal(targets(5), targets(5))
    assert not np.array_equal(targets(5), targets(6))


def test_snake_sb3_env_checker_passes():
    env_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    env_checker.check_env(_snake().unwrapped)
