"""Gymnasium registrations: env checkers, rewards equal to the TorchRL env's, seeding, SB3,
render modes and the reset rule."""

import sys
import warnings

import gymnasium
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env as gymnasium_check_env
from hypothesis import given, settings
from hypothesis import strategies as st

import ber_torchrl.envs.gym  # noqa: F401  (registers the envs)
from ber_torchrl.envs import BitFlipEnv, render
from ber_torchrl.envs.gym import BitFlipGymEnv, SoftSnakeGymEnv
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


@pytest.mark.slow  # 85 s on 2 loaded cores: out of the fast lane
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


# -- render modes ------------------------------------------------------------------------

BITFLIP_COLOURS = BitFlipGymEnv.colours


def _cell(image, row, bit):
    """The colour at the centre of the bit flip frame's cell (row 0: state, 1: goal)."""
    pitch = BitFlipGymEnv.cell_px + BitFlipGymEnv.gap_px
    centre = BitFlipGymEnv.gap_px + BitFlipGymEnv.cell_px // 2
    return tuple(image[centre + row * pitch, centre + bit * pitch])


def _is(image, colour):
    return (image == np.array(colour, np.uint8)).all(-1)


@pytest.mark.parametrize("env_id", ["BitFlip-v0", "SoftSnake-v0"])
@pytest.mark.parametrize("render_mode", [None, "rgb_array"])
def test_make_accepts_render_mode(env_id, render_mode):
    env = gymnasium.make(env_id, render_mode=render_mode)
    assert env.render_mode == render_mode == env.unwrapped.render_mode


def test_bitflip_rgb_array_render_shows_state_and_goal():
    env = _make(n_bits=4, render_mode="rgb_array")
    env.reset(options={"state": [0, 0, 1, 0], "desired_goal": [0, 1, 1, 0]})
    image = env.render()
    assert image.dtype == np.uint8 and image.shape == (2 * 36 + 4, 4 * 36 + 4, 3)
    state, goal, clear = (BITFLIP_COLOURS[k] for k in ("state", "goal", "clear"))
    assert [_cell(image, 0, i) for i in range(4)] == [clear, clear, state, clear]
    assert [_cell(image, 1, i) for i in range(4)] == [clear, goal, goal, clear]
    env.step(0)  # flips bit 0 of the state, and nothing else
    flipped = env.render()
    assert _cell(flipped, 0, 0) == state
    changed = np.argwhere((flipped != image).any(-1))
    pitch = BitFlipGymEnv.cell_px + BitFlipGymEnv.gap_px
    assert changed.max(0).tolist() < [pitch, pitch]  # only the first cell of the first row


def test_snake_rgb_array_render_shows_body_target_and_start():
    env = _snake(render_mode="rgb_array").unwrapped
    env.reset(seed=0)
    image = env.render()
    assert image.dtype == np.uint8 and image.shape == (400, 400, 3)
    colours = SoftSnakeGymEnv.colours
    # fixed_target (0, 0.5) m from the start (0, 0), body 0.5 m: 0.625 m from centre to edge
    scale = 399 / (2 * 0.625)

    def pixel(xy):
        return np.rint([199.5 - xy[..., 1] * scale, 199.5 + xy[..., 0] * scale]).astype(int).T

    target = np.argwhere(_is(image, colours["target"])).mean(0)
    np.testing.assert_allclose(target, pixel(np.array([0.0, 0.5])), atol=1)
    assert _is(image, colours["start"])[199:201, 199:201].all()
    for _ in range(2):
        nodes = pixel(env.torchrl_env.body_polyline(env._td).numpy())
        on_body = _is(image, colours["body"]) | _is(image, colours["start"])
        assert on_body[nodes[:, 0], nodes[:, 1]].all()
        assert _is(image, colours["body"]).sum() < 20 * len(nodes)  # a line, not a blot
        env.step(SNAKE_ACTIONS[0])
        moved = env.render()
        assert not np.array_equal(moved, image)
        image = moved


@pytest.mark.parametrize("seed", range(5))
def test_snake_render_frame_holds_random_targets(seed):
    env = _snake(task="random_target", evaluation=True, render_mode="rgb_array")
    env.reset(seed=seed)
    target = _is(env.render(), SoftSnakeGymEnv.colours["target"])
    assert target.sum() >= 40  # the whole ≥ 4 px disc, not cut at an edge
    assert not (target[0].any() or target[-1].any() or target[:, 0].any() or target[:, -1].any())


@pytest.mark.parametrize("env_id", ["BitFlip-v0", "SoftSnake-v0"])
def test_rgb_array_render_passes_gymnasium_render_checker(env_id):
    from gymnasium.utils.passive_env_checker import env_render_passive_checker

    env = gymnasium.make(env_id, render_mode="rgb_array").unwrapped
    env.reset(seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # gymnasium's checker only warns
        env_render_passive_checker(env)


@pytest.mark.parametrize("render_mode", ["ansi", "foo", "rgb_array_list_x"])
def test_unknown_render_mode_is_refused(render_mode):
    message = rf"render_mode='{render_mode}'.*\[None, 'human', 'rgb_array'\]"
    with pytest.raises(gymnasium.error.UnsupportedMode, match=message):
        BitFlipGymEnv(render_mode=render_mode)
    with pytest.warns(UserWarning), pytest.raises(gymnasium.error.UnsupportedMode, match=message):
        gymnasium.make("SoftSnake-v0", render_mode=render_mode)


def _headless(monkeypatch):
    monkeypatch.setattr(sys, "platform", "linux")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)


@pytest.mark.parametrize("env_id", ["BitFlip-v0", "SoftSnake-v0"])
def test_gymnasiums_checker_passes_headless_in_every_render_mode(monkeypatch, env_id):
    _headless(monkeypatch)
    kwargs = {"max_steps": 3} if env_id == "SoftSnake-v0" else {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the snake's unbounded positions, the headless window
        gymnasium_check_env(gymnasium.make(env_id, **kwargs).unwrapped)  # makes "human" too


@pytest.mark.parametrize("env_id", ["BitFlip-v0", "SoftSnake-v0"])
def test_human_render_without_a_display_warns_when_made_and_shows_nothing(monkeypatch, env_id):
    _headless(monkeypatch)
    shown = []
    monkeypatch.setattr(render.Window, "show", lambda self, image: shown.append(image))
    with pytest.warns(UserWarning, match="render_mode='human' shows no window.*no display"):
        env = gymnasium.make(env_id, render_mode="human")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # once, when made: not at each frame
        env.reset(seed=0)
        env.step(env.action_space.sample())
        assert env.render() is None and shown == []


def test_human_render_with_a_file_only_backend_warns_and_shows_nothing(monkeypatch):
    monkeypatch.setenv("DISPLAY", ":0")
    monkeypatch.setattr(render, "_matplotlib_backend", lambda: "agg")
    with pytest.warns(UserWarning, match="backend 'agg' draws to files only"):
        env = BitFlipGymEnv(render_mode="human")
    env.reset(seed=0)
    assert env.render() is None and env._window is None


def test_human_render_shows_each_frame_in_a_window(monkeypatch):
    monkeypatch.setenv("DISPLAY", ":0")
    monkeypatch.setattr(render, "_matplotlib_backend", lambda: "tkagg")
    shown = []
    monkeypatch.setattr(render.Window, "show", lambda self, image: shown.append(image))
    env = _make(n_bits=4, render_mode="human")
    frames = _make(n_bits=4, render_mode="rgb_array")
    for e in (env, frames):
        e.reset(seed=1)
    expected = [frames.render()]
    env.step(2)
    frames.step(2)
    expected.append(frames.render())
    assert env.render() is None and len(shown) == 3  # reset, step, render
    for image, frame in zip(shown, [*expected, expected[-1]], strict=True):
        np.testing.assert_array_equal(image, frame)
    env.close()
    env.close()


def test_render_without_a_render_mode_warns_and_returns_none():
    env = _make().unwrapped
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="without a render_mode"):
        assert env.render() is None


def test_render_before_reset_is_refused():
    with pytest.raises(gymnasium.error.ResetNeeded, match="reset"):
        _make(render_mode="rgb_array").unwrapped.render()


# -- the reset rule ----------------------------------------------------------------------


def _ended_episode(env_id, ending):
    """A made env whose episode just ended by ``ending`` ("terminated" or "truncated")."""
    if env_id == "SoftSnake-v0":
        env = _snake(max_steps=1)
        env.reset(seed=0)
        outcome = env.step(SNAKE_ACTIONS[0])
    else:
        env = _make(n_bits=2, max_steps=1)
        goal = [1, 0] if ending == "terminated" else [1, 1]
        env.reset(options={"state": [0, 0], "desired_goal": goal})
        outcome = env.step(0)
    assert outcome[2:4] == (ending == "terminated", ending == "truncated")
    return env


ENDINGS = [("BitFlip-v0", "terminated"), ("BitFlip-v0", "truncated"), ("SoftSnake-v0", "truncated")]


@pytest.mark.parametrize(("env_id", "ending"), ENDINGS)
@pytest.mark.parametrize("unwrapped", [False, True])
def test_step_after_termination_without_reset_is_refused(env_id, ending, unwrapped):
    env = _ended_episode(env_id, ending)
    env = env.unwrapped if unwrapped else env
    message = rf"^{env_id}: step\(\) after the episode ended \({ending}\); call reset\(\) first$"
    with pytest.raises(gymnasium.error.ResetNeeded, match=message):
        env.step(env.action_space.sample())
    with pytest.raises(gymnasium.error.ResetNeeded):  # still refused: nothing was stepped
        env.step(env.action_space.sample())


@pytest.mark.parametrize("env_id", ["BitFlip-v0", "SoftSnake-v0"])
def test_step_before_reset_is_refused_with_reset_needed(env_id):
    env = gymnasium.make(env_id)
    for target in (env, env.unwrapped):  # gymnasium's OrderEnforcing, and the env itself
        with pytest.raises(gymnasium.error.ResetNeeded, match="before"):
            target.step(env.action_space.sample())


@pytest.mark.parametrize(("env_id", "ending"), ENDINGS)
def test_reset_after_the_end_allows_stepping_again(env_id, ending):
    env = _ended_episode(env_id, ending)  # SB3's DummyVecEnv resets as soon as an episode ends
    env.reset()
    _, _, terminated, truncated, _ = env.step(env.action_space.sample())
    assert isinstance(terminated, bool) and isinstance(truncated, bool)


def test_gymnasium_vector_env_autoreset_steps_past_episode_ends():
    envs = gymnasium.vector.SyncVectorEnv([lambda: _make(n_bits=3) for _ in range(2)])
    envs.reset(seed=0)
    ends = 0
    for _ in range(20):  # episodes of at most 3 steps: several ends, each followed by a reset
        _, _, terminated, truncated, _ = envs.step(envs.action_space.sample())
        ends += int((terminated | truncated).sum())
    assert ends >= 4
