"""The physics holds up: invariants under random curvature fields, random actions stay finite."""

import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from torchrl.envs.utils import RandomPolicy

from ber_torchrl.envs.physics import PneumaticParams, body_points, body_polyline, tangent_angle
from ber_torchrl.envs.snake import SoftSnakeEnv

BODY = PneumaticParams().body
H = BODY.segment_length
MAX_COM_SPEED = 0.2  # m/s: an order of magnitude above the fastest gait (≈ 0.015 m/s)


def _shape(seed: int, amplitude: float, modes: int):
    """A random smooth curvature field along the body (a few Fourier modes) and a pose."""
    g = torch.Generator().manual_seed(seed)
    s = (torch.arange(BODY.n_segments, dtype=torch.float64) + 0.5) / BODY.n_segments
    k = torch.arange(1, modes + 1, dtype=torch.float64)
    phase = 2 * torch.pi * torch.rand(modes, generator=g, dtype=torch.float64)
    weight = torch.randn(modes, generator=g, dtype=torch.float64) / k
    kappa = amplitude * (weight * torch.sin(2 * torch.pi * k * s[:, None] + phase)).sum(-1)
    com = torch.randn(1, 2, generator=g, dtype=torch.float64)
    theta_bar = (torch.rand(1, generator=g, dtype=torch.float64) * 2 - 1) * torch.pi
    return com, theta_bar, kappa[None]


FIELDS = dict(
    seed=st.integers(0, 2**31 - 1), amplitude=st.floats(0.0, 60.0), modes=st.integers(1, 6)
)


@settings(max_examples=30, deadline=None)
@given(**FIELDS)
def test_body_is_inextensible_under_random_curvature(seed, amplitude, modes):
    nodes = body_polyline(*_shape(seed, amplitude, modes), H)
    lengths = torch.linalg.vector_norm(nodes[..., 1:, :] - nodes[..., :-1, :], dim=-1)
    torch.testing.assert_close(lengths, torch.full_like(lengths, H))


@settings(max_examples=30, deadline=None)
@given(**FIELDS)
def test_body_points_average_to_the_com_under_random_curvature(seed, amplitude, modes):
    com, theta_bar, kappa = _shape(seed, amplitude, modes)
    torch.testing.assert_close(body_points(com, theta_bar, kappa, H).mean(-2), com)


@settings(max_examples=30, deadline=None)
@given(**FIELDS)
def test_tangent_angles_average_to_theta_bar_under_random_curvature(seed, amplitude, modes):
    _, theta_bar, kappa = _shape(seed, amplitude, modes)
    torch.testing.assert_close(tangent_angle(theta_bar, kappa, H).mean(-1), theta_bar)


def test_random_action_periods_stay_finite_with_bounded_speeds():
    torch.manual_seed(0)
    env = SoftSnakeEnv(batch_size=32, max_steps=20, seed=0)
    rollout = env.rollout(20, RandomPolicy(env.action_spec), break_when_any_done=False)
    state = rollout["next", "state"]  # 32 robots × 20 periods = 640 periods
    assert torch.isfinite(state).all() and torch.isfinite(rollout["next", "reward"]).all()
    com_speed = torch.linalg.vector_norm(state[..., 3:5], dim=-1)
    assert com_speed.max() < MAX_COM_SPEED
