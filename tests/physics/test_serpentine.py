"""Serpentine model: kinematic invariants, the float64 oracle, symmetries and bad input."""

import math

import numpy as np
import pytest
import torch

from ber_torchrl.envs.physics import (
    BodyParams,
    FrictionParams,
    PeriodCurvature,
    PneumaticParams,
    body_points,
    body_polyline,
    simulate,
    tangent_angle,
)
from tests.physics.sampled import sampled_curvature  # noqa: E402

PARAMS = PneumaticParams()
H = PARAMS.body.segment_length


def _random_shape(batch=5, seed=0):
    g = torch.Generator().manual_seed(seed)
    n = PARAMS.body.n_segments
    kappa = 40 * (torch.rand(batch, n, generator=g, dtype=torch.float64) * 2 - 1)
    com = torch.rand(batch, 2, generator=g, dtype=torch.float64)
    theta_bar = torch.rand(batch, generator=g, dtype=torch.float64) * 6 - 3
    return com, theta_bar, kappa


def _travelling_wave(s, t):
    return 30 * torch.sin(2 * math.pi * (3 * s / PARAMS.length + t))


def _pneumatic(b_a, b_a_pre, c, dtype=torch.float64):
    t = torch.tensor
    return PeriodCurvature(t(b_a, dtype=dtype), t(b_a_pre, dtype=dtype), t(c, dtype=dtype), PARAMS)


def _run(field, duration=1.0, dt=0.01, batch=1, **kw):
    return simulate(
        field,
        duration,
        dt,
        body=PARAMS.body,
        friction=kw.pop("friction", PARAMS.friction),
        batch_size=batch,
        dtype=kw.pop("dtype", torch.float64),
        **kw,
    )


def test_segment_chain_is_inextensible():
    nodes = body_polyline(*_random_shape(), H)
    lengths = torch.linalg.vector_norm(nodes[..., 1:, :] - nodes[..., :-1, :], dim=-1)
    torch.testing.assert_close(lengths, torch.full_like(lengths, H))


def test_mean_of_body_points_is_com():
    com, theta_bar, kappa = _random_shape()
    torch.testing.assert_close(body_points(com, theta_bar, kappa, H).mean(-2), com)


def test_mean_tangent_angle_is_theta_bar():
    _, theta_bar, kappa = _random_shape()
    torch.testing.assert_close(tangent_angle(theta_bar, kappa, H).mean(-1), theta_bar)


def test_polyline_midpoints_are_body_points():
    nodes = body_polyline(*_random_shape(), H)
    torch.testing.assert_close(
        0.5 * (nodes[..., 1:, :] + nodes[..., :-1, :]), body_points(*_random_shape(), H)
    )


def test_matches_float64_oracle(oracle):
    cases = [((0.0, 0.0), (0.0, 0.0), 1.0), ((276.0, -100.0), (50.0, 30.0), -1.0)]
    y0 = np.array([[0, 0, 0, 0, 0, 0], [0.1, -0.2, 0.5, 0.01, 0.0, 0.05]], dtype=float)
    reference = np.stack(
        [
            oracle.oracle_period(a, b, c, PARAMS, y0=y)[-1]
            for (a, b, c), y in zip(cases, y0, strict=True)
        ]
    )
    field = _pneumatic(*([case[i] for case in cases] for i in range(3)))
    start = torch.tensor(y0)
    # The per-actuator robot turns fast: RK4 reaches 1e-7 m of DOP853 at dt = 1/400 s.
    out = _run(field, dt=0.0025, batch=2, pose=start[:, :3], velocity=start[:, 3:])
    state = torch.cat([out.pose[-1], out.velocity[-1]], -1).numpy()
    np.testing.assert_allclose(state[:, :2], reference[:, :2], atol=1e-7)
    np.testing.assert_allclose(state[:, 2:], reference[:, 2:], atol=1e-5)


def test_reversed_wave_retraces_the_path_when_friction_dominates_inertia():
    # μ_f = μ_b and zero biases: the c = −1 shapes are the c = +1 shapes played backwards, and
    # Coulomb friction is rate-independent, so without inertia the path is retraced (in the
    # frame of the forward run's end). At μ_f = 0.2 the per-actuator body's inertia breaks this
    # by ~90 % of the path; at 100x the friction (Fr/μ → 0) only ~1 % is left.
    friction = FrictionParams(mu_f=20.0, mu_b=20.0, mu_t=30.0, v_reg=PARAMS.friction.v_reg)
    runs = [
        _run(
            _pneumatic([[0.0, 0.0]], [[0.0, 0.0]], [c]), dt=0.0025, save_every=40, friction=friction
        )
        for c in (1.0, -1.0)
    ]
    forward, backward = (run.pose[:, 0] for run in runs)
    end = forward[-1]
    offset = forward.flip(0)[:, :2] - end[:2]
    cos, sin = torch.cos(-end[2]), torch.sin(-end[2])
    retrace = torch.stack(
        [cos * offset[:, 0] - sin * offset[:, 1], sin * offset[:, 0] + cos * offset[:, 1]], -1
    )
    path = (forward[1:, :2] - forward[:-1, :2]).norm(dim=-1).sum()
    assert path > 1e-2
    torch.testing.assert_close(backward[:, :2], retrace, atol=0.03 * path, rtol=0)
    torch.testing.assert_close(backward[:, 2], forward.flip(0)[:, 2] - end[2], atol=0.01, rtol=0)


def test_mirrored_curvature_mirrors_the_path():
    forward = _run(_travelling_wave, save_every=10)
    mirrored = _run(lambda s, t: -_travelling_wave(s, t), save_every=10)
    torch.testing.assert_close(mirrored.pose[..., 0], forward.pose[..., 0])
    torch.testing.assert_close(mirrored.pose[..., 1:], -forward.pose[..., 1:])


def test_mirrored_biases_mirror_the_path():
    # With steady biases (b_pre = b), κ(−b, t + T/2) = −κ(b, t): a mirror image.
    b = [[200.0, -80.0]]
    left = _run(_pneumatic(b, b, [1.0]), duration=2.0, save_every=20)
    minus_b = [[-200.0, 80.0]]
    right = _run(_pneumatic(minus_b, minus_b, [1.0]), duration=2.0, t0=0.5, save_every=20)
    assert left.pose[-1, 0, 2].abs() > 1e-2
    torch.testing.assert_close(right.pose[..., 0], left.pose[..., 0])
    torch.testing.assert_close(right.pose[..., 1:], -left.pose[..., 1:])


def test_analytic_rates_match_autodiff():
    field = _pneumatic([[100.0, -50.0]], [[0.0, 20.0]], [-1.0])
    plain = _run(lambda s, t: field(s, t), dt=0.02)
    analytic = _run(field, dt=0.02)
    torch.testing.assert_close(plain.pose, analytic.pose)


def test_sampled_curvature_matches_callable():
    times = torch.linspace(0, 1, 201, dtype=torch.float64)
    s = PARAMS.body.arc_length(torch.float64)
    samples = _travelling_wave(s, times.view(-1, 1, 1))
    direct = _run(_travelling_wave)
    sampled = _run(sampled_curvature(times, samples))
    torch.testing.assert_close(sampled.pose, direct.pose, atol=1e-5, rtol=0)


def test_batched_run_equals_single_runs():
    b_a, b_pre, c = [[100.0, 0.0], [-50.0, 200.0]], [[0.0, 0.0], [10.0, 0.0]], [1.0, -1.0]
    batched = _run(_pneumatic(b_a, b_pre, c), batch=2, dt=0.04)
    for i in range(2):
        single = _run(_pneumatic(b_a[i : i + 1], b_pre[i : i + 1], c[i : i + 1]), dt=0.04)
        torch.testing.assert_close(batched.pose[:, i], single.pose[:, 0])


def test_float32_by_default_and_float64_on_request():
    field32 = _pneumatic([[0.0, 0.0]], [[0.0, 0.0]], [1.0], dtype=torch.float32)
    out32 = simulate(field32, 1.0, 0.04, body=PARAMS.body, friction=PARAMS.friction)
    out64 = _run(_pneumatic([[0.0, 0.0]], [[0.0, 0.0]], [1.0]), dt=0.04)
    assert out32.pose.dtype == torch.float32 and out64.pose.dtype == torch.float64
    torch.testing.assert_close(out32.pose.double(), out64.pose, atol=1e-5, rtol=0)


def test_returns_body_shapes_at_saved_times():
    out = _run(_travelling_wave, dt=0.02, batch=3, save_every=5)
    assert out.times.shape == (11,) and out.shape.shape == (11, 3, PARAMS.body.n_segments, 2)
    torch.testing.assert_close(out.shape.mean(-2), out.pose[..., :2])


@pytest.mark.parametrize(
    ("factory", "name"),
    [
        (lambda: BodyParams(length=0.0), "length"),
        (lambda: BodyParams(density=-1.0), "density"),
        (lambda: FrictionParams(mu_t=0.0), "mu_t"),
        (lambda: FrictionParams(v_reg=-1e-3), "v_reg"),
        (lambda: PneumaticParams(k_b=0.0), "k_b"),
        (lambda: PneumaticParams(mu_f=-0.2), "mu_f"),
    ],
)
def test_non_positive_parameter_raises_naming_it(factory, name):
    with pytest.raises(ValueError, match=name):
        factory()


def test_too_large_step_is_detected():
    with pytest.raises(FloatingPointError, match="too large for stability"):
        _run(_pneumatic([[0.0, 0.0]], [[0.0, 0.0]], [1.0]), dt=0.5)
