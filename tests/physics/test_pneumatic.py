"""Pneumatic layer: wiring table, Eq. 9 pressures, Eq. 11 biases, Eq. 6 curvature."""

import math

import torch

from ber_torchrl.envs.physics import pneumatic as pn

PARAMS = pn.PneumaticParams()


def test_default_wiring_steps_through_the_paths():
    wiring = pn.default_wiring()
    assert len(wiring) == 12
    assert wiring[:4] == ((1, 3), (2, 4), (3, 1), (4, 2))
    assert wiring[4:8] == wiring[:4] == wiring[8:]


def test_unbiased_wave_steps_90_degrees_per_section():
    t = torch.linspace(0, 1, 7).view(-1, 1)
    zeros = torch.zeros(1, 4)
    for c in (1.0, -1.0):
        p = pn.path_pressures(t, torch.tensor([[c]]), zeros, zeros, PARAMS)[0]
        dp = pn.section_curvature(p, PARAMS) / PARAMS.k_b
        k = torch.arange(12)
        expected = 2 * PARAMS.p_m * torch.sin(c * 2 * math.pi * t + k * math.pi / 2)
        torch.testing.assert_close(dp, expected, atol=1e-3, rtol=0)


def test_action_biases_follow_eq_11():
    b = pn.path_biases(torch.tensor([[100.0, -50.0], [-20.0, 30.0]]))
    torch.testing.assert_close(b, torch.tensor([[100.0, 0.0, 0.0, 50.0], [0.0, 30.0, 20.0, 0.0]]))


def test_pressures_are_continuous_across_periods():
    g = torch.Generator().manual_seed(0)
    b_pre, b, b_next = (torch.rand(3, 4, generator=g) * 276 for _ in range(3))
    c, c_next = torch.tensor([[1.0], [-1.0], [1.0]]), torch.tensor([[-1.0], [-1.0], [1.0]])
    end = pn.path_pressures(torch.ones(3, 1), c, b, b_pre, PARAMS)[0]
    start = pn.path_pressures(torch.zeros(3, 1), c_next, b_next, b, PARAMS)[0]
    torch.testing.assert_close(end, start, atol=1e-3, rtol=0)


def test_rates_are_time_derivatives_of_the_field():
    field = pn.PeriodCurvature(
        torch.tensor([[120.0, -40.0]]), torch.tensor([[0.0, 80.0]]), torch.tensor([-1.0]), PARAMS
    )
    s, h = PARAMS.body.arc_length(torch.float64), 1e-4
    t = torch.tensor([0.3], dtype=torch.float64).view(1, 1, 1)
    field64 = pn.PeriodCurvature(*(x.double() for x in (field.b_a, field.b_a_pre, field.c)), PARAMS)
    kappa, rate, accel = field64.rates(s, t)
    before, after = field64(s, t - h), field64(s, t + h)
    torch.testing.assert_close(rate, (after - before) / (2 * h), rtol=1e-6, atol=1e-4)
    torch.testing.assert_close(accel, (after - 2 * kappa + before) / h**2, rtol=1e-4, atol=1e-1)


def test_static_shape_is_the_zero_bias_wave_at_t0():
    kappa = pn.static_curvature(2, PARAMS, torch.float32)
    # p = (0, p_m, 0, −p_m) at t_r = 0: sections 1, 5, 9 bend one way, 3, 7, 11 the other.
    per_section = kappa[0].view(12, -1)[:, 0]
    peak = 2 * PARAMS.k_b * PARAMS.p_m
    expected = torch.tensor([0.0, peak, 0.0, -peak] * 3)
    torch.testing.assert_close(per_section, expected, atol=1e-3, rtol=0)
