"""SoftSnakeEnv: specs, reward, episode ends, given resets, seeding, tasks and bad input."""

import math

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import check_env_specs

from ber_torchrl.envs.physics import PneumaticParams
from ber_torchrl.envs.physics.params import WIRINGS
from ber_torchrl.envs.reversible import check_reversible
from ber_torchrl.envs.snake import (
    SoftSnakeEnv,
    deflection,
    relative_target,
    wave_direction,
    wrap_angle,
)


def _step(env, td, action):
    td["action"] = torch.as_tensor(action, dtype=torch.float32).expand(*env.batch_size, 3).clone()
    return env.step(td)


@pytest.mark.parametrize("batch_size", [(), (3,)])
def test_specs_pass_check_env_specs(batch_size):
    check_env_specs(SoftSnakeEnv(batch_size=batch_size, task="random_target", seed=0))


def test_honours_the_reversible_contract():
    assert check_reversible(SoftSnakeEnv()).history_length == 2


def test_reward_equals_compute_reward():
    env = SoftSnakeEnv(batch_size=4, task="random_target", seed=1)
    td = env.reset()
    for action in ([0.5, -0.3, 1.0], [-1.0, 0.2, -0.4]):
        out = _step(env, td, action)
        expected = env.compute_reward(
            out["state"], out["action"], out["next", "state"], out["desired_goal"]
        )
        torch.testing.assert_close(out["next", "reward"], expected)
        td = out["next"]


def test_reward_follows_eq_13_and_14():
    env = SoftSnakeEnv()
    goal = torch.tensor([0.0, 0.5])
    state = torch.zeros(8)
    next_state = torch.tensor([0.1, 0.0, 0.3, 0, 0, 0, 0, 0])
    distance = math.hypot(0.1, 0.5)
    delta_theta = math.atan2(0.5, -0.1) - 0.3
    expected = (
        -0.15 * distance / 0.5 - 2 * min(abs(delta_theta), math.pi - abs(delta_theta)) / math.pi
    )
    reward = env.compute_reward(state, torch.zeros(3), next_state, goal)
    assert reward.item() == pytest.approx(expected, rel=1e-5)


def test_deflection_counts_tail_first_like_head_first():
    angles = torch.tensor([0.2, -0.2, math.pi - 0.2, -math.pi + 0.2])
    torch.testing.assert_close(deflection(angles), torch.full((4,), 0.2))


def test_delta_theta_is_wrapped_to_half_open_interval():
    wrapped = wrap_angle(torch.tensor([math.pi, -math.pi, 3 * math.pi, 0.5 - 2 * math.pi]))
    torch.testing.assert_close(wrapped, torch.tensor([math.pi, math.pi, math.pi, 0.5]))


def test_terminated_with_success_reward_inside_epsilon():
    env = SoftSnakeEnv()
    td = env.reset(TensorDict({"desired_goal": torch.tensor([0.0, 0.01])}))
    out = _step(env, td, [0.0, 0.0, 1.0])["next"]
    assert out["terminated"].item() and out["done"].item() and not out["truncated"].item()
    assert out["reward"].item() > 40


def test_truncated_after_max_steps():
    env = SoftSnakeEnv(max_steps=2)
    td = env.reset()
    td = _step(env, td, [0.0, 0.0, 1.0])["next"]
    assert not td["done"].item()
    td = _step(env, td, [0.0, 0.0, 1.0])["next"]
    assert td["truncated"].item() and td["done"].item() and not td["terminated"].item()


def test_default_reset_is_at_rest_at_origin_with_zero_history():
    td = SoftSnakeEnv(batch_size=2).reset()
    assert (td["state"] == 0).all() and (td["action_history"] == 0).all()
    torch.testing.assert_close(td["desired_goal"], torch.tensor([[0.0, 0.5]] * 2))


def test_reset_to_given_start_goal_and_history():
    env = SoftSnakeEnv(batch_size=2)
    pose = torch.tensor([[0.2, -0.1, 1.0], [0.0, 0.3, -2.0]])
    goal = torch.tensor([[1.0, 1.0], [-0.5, 0.0]])
    history = torch.tensor([[0.1, 0.2, 0.3, 0.4], [-0.1, 0.0, 0.0, 0.5]])
    given = TensorDict({"state": pose, "desired_goal": goal, "action_history": history}, [2])
    td = env.reset(given)
    torch.testing.assert_close(td["state"][:, :3], pose)
    torch.testing.assert_close(td["state"][:, 6:], pose[:, :2])
    torch.testing.assert_close(td["desired_goal"], goal)
    torch.testing.assert_close(td["action_history"], history)
    torch.testing.assert_close(td["achieved_goal"], pose[:, :2])


def test_same_seed_reproduces_and_other_seed_differs():
    def goals_and_path(seed):
        env = SoftSnakeEnv(batch_size=3, task="random_target", evaluation=True, seed=seed)
        td = env.reset()
        return td["desired_goal"], _step(env, td, [0.3, 0.1, 1.0])["next", "state"]

    goal_a, path_a = goals_and_path(7)
    goal_b, path_b = goals_and_path(7)
    goal_c, _ = goals_and_path(8)
    assert torch.equal(goal_a, goal_b) and torch.equal(path_a, path_b)
    assert not torch.equal(goal_a, goal_c)


def test_history_keeps_last_two_biases_most_recent_first():
    env = SoftSnakeEnv()
    td = _step(env, env.reset(), [0.5, -0.25, 1.0])["next"]
    td = _step(env, td, [-1.0, 0.75, -1.0])["next"]
    torch.testing.assert_close(td["action_history"], torch.tensor([-1.0, 0.75, 0.5, -0.25]))


def test_observation_is_goal_conditioner_output():
    env = SoftSnakeEnv(batch_size=2, task="random_target", evaluation=True)
    td = _step(env, env.reset(), [0.5, 0.5, -1.0])["next"]
    rebuilt = env.goal_conditioner()(td.exclude("observation"))
    torch.testing.assert_close(rebuilt["observation"], td["observation"])


def test_out_of_range_actions_are_clipped():
    env = SoftSnakeEnv()
    clipped = _step(env, env.reset(), [3.0, -7.0, 0.5])["next", "state"]
    limit = _step(env, env.reset(), [1.0, -1.0, 0.5])["next", "state"]
    torch.testing.assert_close(clipped, limit)


@pytest.mark.parametrize("action", [[float("nan"), 0.0, 1.0], [0.0, float("inf"), 1.0], [0.0, 1.0]])
def test_bad_action_raises_naming_the_key(action):
    env = SoftSnakeEnv()
    td = env.reset()
    td["action"] = torch.tensor(action)
    with pytest.raises(ValueError, match="'action'"):
        env.step(td)


def _transition(action, history=None):
    action = torch.as_tensor(action)
    history = torch.zeros(action.shape[0], 4) if history is None else torch.as_tensor(history)
    return TensorDict(action=action, action_history=history, batch_size=action.shape[:1])


def test_back_step_action_keeps_the_biases_and_reverses_the_wave():
    env = SoftSnakeEnv()
    action = torch.tensor([[0.3, -0.2, 0.7], [0.1, 0.1, -0.4], [0.0, 0.5, 0.0]])
    back = env.back_step_action(_transition(action))
    torch.testing.assert_close(back[:, :2], action[:, :2])
    assert (wave_direction(back) == -wave_direction(action)).all()


def test_back_step_action_mirrors_the_continuous_wave_entry():
    env = SoftSnakeEnv()
    action = torch.tensor([[0.3, -0.2, 0.7], [0.1, 0.1, -0.4]])
    torch.testing.assert_close(env.back_step_action(_transition(action))[:, 2], -action[:, 2])


def test_exact_back_step_action_takes_the_previous_biases_from_the_history():
    env = SoftSnakeEnv(back_step="exact")
    action = torch.tensor([[0.3, -0.2, 0.7], [0.1, 0.1, -0.4]])
    history = torch.tensor([[0.9, -0.8, 0.5, 0.5], [-0.6, 0.4, 0.0, 0.0]])  # b_{t−1} first
    back = env.back_step_action(_transition(action, history))
    torch.testing.assert_close(back, torch.tensor([[0.9, -0.8, -0.7], [-0.6, 0.4, 0.4]]))


def test_exact_back_step_reverses_the_pressure_ramp_better_than_the_paper_map():
    # From rest with b_{t−1} = (0.8, −0.8), step a; then the twin's period ramps b_t → ã.
    env = SoftSnakeEnv(batch_size=64, seed=0)
    g = torch.Generator().manual_seed(0)
    td = env.reset()
    td = _step(env, td, [0.8, -0.8, 1.0])["next"]
    td["state"][:, 3:] = 0.0  # at rest, so only the ramp breaks the reversal
    td["action"] = torch.rand(64, 3, generator=g) * 2 - 1
    forward = env.step(td)
    missed = {}
    for back_step in ("paper", "exact"):
        back = forward["next"].clone()
        env.back_step = back_step
        back["action"] = env.back_step_action(forward)
        s_b = env.step(back)["next", "state"]
        missed[back_step] = (s_b[:, :3] - td["state"][:, :3]).norm(dim=-1).median()
    assert missed["exact"] < missed["paper"]


def test_curriculum_counts_the_runs_episodes_one_per_row():
    env = SoftSnakeEnv(batch_size=4, task="random_target", total_epochs=100, seed=0)
    env.set_epoch(3)  # the run's episodes 9, 10, 11, 12 of 400
    psi = math.pi * torch.tensor([9.0, 10.0, 11.0, 12.0]) ** 2 / (4 * 400**2)
    torch.testing.assert_close(env.curriculum_angle, psi)


def test_curriculum_sectors_expand_with_the_epoch():
    env = SoftSnakeEnv(batch_size=2000, task="random_target", total_epochs=100, seed=0)
    env.set_epoch(50)
    psi = env.curriculum_angle[:, None]
    assert psi.min() == pytest.approx(math.pi * 0.49**2 / 4, rel=1e-4)
    goal = env.reset()["desired_goal"]
    radius, alpha = goal.norm(dim=-1), torch.atan2(goal[:, 1], goal[:, 0])[:, None]
    assert radius.min() >= 0.3 - 1e-6 and radius.max() <= 1.0 + 1e-6
    in_sector = (alpha <= psi) | ((alpha - math.pi / 2).abs() <= psi) | (alpha >= math.pi - psi)
    assert in_sector.all()
    assert (alpha > math.pi / 2).any() and (alpha < math.pi / 2).any()


def test_evaluation_draws_from_the_whole_half_ring():
    env = SoftSnakeEnv(batch_size=2000, task="random_target", evaluation=True, seed=0)
    goal = env.reset()["desired_goal"]
    alpha = torch.atan2(goal[:, 1], goal[:, 0])
    assert alpha.min() >= 0 and alpha.max() <= math.pi
    counts = torch.histc(alpha, bins=4, min=0, max=math.pi)
    assert (counts > 350).all()


def test_body_polyline_is_centred_on_the_com():
    env = SoftSnakeEnv(batch_size=2)
    td = _step(env, env.reset(), [0.4, -0.6, 1.0])["next"]
    nodes = env.body_polyline(td)
    assert nodes.shape == (2, env.params.body.n_segments + 1, 2)
    mid = 0.5 * (nodes[:, 1:] + nodes[:, :-1])
    torch.testing.assert_close(mid.mean(1), td["state"][:, :2], atol=1e-6, rtol=0)


def test_fused_physics_is_the_default_and_matches_the_reference():
    fused, reference = SoftSnakeEnv(batch_size=2), SoftSnakeEnv(batch_size=2, physics="reference")
    assert fused.physics == "fused"
    action = [0.7, -0.2, -1.0]
    expected = _step(reference, reference.reset(), action)["next", "state"]
    moved = _step(fused, fused.reset(), action)["next", "state"]
    assert expected[:, :2].norm(dim=-1).min() > 1e-3
    torch.testing.assert_close(moved, expected, rtol=1e-4, atol=1e-6)


def test_unstable_step_size_is_refused_when_the_env_is_built():
    with pytest.raises(FloatingPointError, match="too large for stability"):
        SoftSnakeEnv(dt=0.1)


@pytest.mark.slow  # 31 s on 2 loaded cores: out of the fast lane
def test_float64_on_request():
    env = SoftSnakeEnv(batch_size=2, dtype=torch.float64)
    check_env_specs(env)
    assert _step(env, env.reset(), [0.2, 0.1, 1.0])["next", "state"].dtype == torch.float64


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"dt": 0.0}, "dt"),
        ({"success_radius": -1.0}, "success_radius"),
        ({"max_steps": 0}, "max_steps"),
        ({"task": "maze"}, "task"),
        ({"physics": "compiled"}, "physics"),
        ({"target": (float("nan"), 0.0)}, "'target' must be finite"),
        ({"target": (0.0, 0.5, 1.0)}, "'target' must have shape"),
    ],
)
def test_bad_env_parameter_raises_naming_it(kwargs, name):
    with pytest.raises(ValueError, match=name):
        SoftSnakeEnv(**kwargs)


def test_episode_start_sets_the_origin_of_delta_l0():
    env = SoftSnakeEnv()
    state = torch.tensor([0.1, 0.2, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0])
    end = torch.tensor([0.4, 0.6, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    moved = env.with_episode_start(state, end)
    torch.testing.assert_close(moved[:6], state[:6])
    goal = torch.tensor([0.0, 0.6])
    reward = env.compute_reward(state, torch.zeros(3), moved, goal)
    distance = math.hypot(0.1, 0.4)
    heading = 2 * deflection(relative_target(moved, goal)[2:]) / math.pi
    assert reward.item() == pytest.approx(-0.15 * distance / 0.4 - heading.item(), rel=1e-5)


@pytest.mark.parametrize("goal", [[float("nan"), 0.5], [0.0, 0.5, 1.0]])
def test_bad_given_goal_raises_naming_the_key(goal):
    env = SoftSnakeEnv()
    with pytest.raises(ValueError, match="'desired_goal' must"):
        env.reset(TensorDict({"desired_goal": torch.tensor(goal)}))


def test_per_section_wiring_reproduces_the_earlier_robots_gait():
    """docs/results/snake/per_section_wiring/steering.md, measured before the wiring became
    config: 4.28 mm/s straight at zero bias; 14.79 mm/s and +0.57 deg/s at (276, −276) kPa."""
    params = PneumaticParams(wiring=WIRINGS["per_section"])
    env = SoftSnakeEnv(batch_size=2, max_steps=30, params=params)
    td = env.reset()
    states = [td["state"]]
    for _ in range(30):
        td["action"] = torch.tensor([[0.0, 0.0, 1.0], [1.0, -1.0, 1.0]])
        td = env.step(td)["next"]
        states.append(td["state"])
    speed = torch.linalg.vector_norm(states[-1][:, :2] - states[5][:, :2], dim=-1) / 25
    turn = torch.rad2deg(states[-1][:, 2] - states[5][:, 2]) / 25
    torch.testing.assert_close(1e3 * speed, torch.tensor([4.28, 14.79]), atol=0.01, rtol=0)
    torch.testing.assert_close(turn[1], torch.tensor(0.57), atol=0.01, rtol=0)
