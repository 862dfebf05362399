"""Pneumatic layer: wiring table, Eq. 9 pressures, Eq. 11 biases, Eq. 6 curvature."""

import math

import pytest
import torch

from ber_torchrl.envs.physics import pneumatic as pn
from ber_torchrl.envs.physics.params import WIRINGS

PARAMS = pn.PneumaticParams()


def _robot(wiring: str) -> pn.PneumaticParams:
    return pn.PneumaticParams(wiring=WIRINGS[wiring])


def test_default_robot_is_wired_per_actuator():
    assert PARAMS.wiring == _robot("per_actuator").wiring != _robot("per_section").wiring


def test_per_actuator_wiring_steps_through_the_paths_once_per_actuator():
    wiring = _robot("per_actuator").wiring
    assert len(wiring) == 12
    assert wiring[0::2] == wiring[1::2]  # both sections of an actuator share its paths
    assert wiring[0::2] == ((1, 3), (2, 4), (3, 1), (4, 2), (1, 3), (2, 4))


def test_per_section_wiring_steps_through_the_paths_once_per_section():
    wiring = _robot("per_section").wiring
    assert len(wiring) == 12
    assert wiring[:4] == ((1, 3), (2, 4), (3, 1), (4, 2))
    assert wiring[4:8] == wiring[:4] == wiring[8:]


@pytest.mark.parametrize("wiring, sections_per_step", [("per_section", 1), ("per_actuator", 2)])
def test_unbiased_wave_steps_90_degrees_per_wiring_unit(wiring, sections_per_step):
    params = _robot(wiring)
    t = torch.linspace(0, 1, 7).view(-1, 1)
    zeros = torch.zeros(1, 4)
    for c in (1.0, -1.0):
        p = pn.path_pressures(t, torch.tensor([[c]]), zeros, zeros, params)[0]
        dp = pn.section_curvature(p, params) / params.k_b
        unit = torch.arange(12) // sections_per_step
        expected = 2 * params.p_m * torch.sin(c * 2 * math.pi * t + unit * math.pi / 2)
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


@pytest.mark.parametrize("wiring, sections_per_step", [("per_section", 1), ("per_actuator", 2)])
def test_static_shape_is_the_zero_bias_wave_at_t0(wiring, sections_per_step):
    params = _robot(wiring)
    kappa = pn.static_curvature(2, params, torch.float32)
    # p = (0, p_m, 0, −p_m) at t_r = 0: wiring units 1, 5, 9 bend one way, 3, 7, 11 the other.
    per_section = kappa[0].view(12, -1)[:, 0]
    peak = 2 * params.k_b * params.p_m
    per_unit = torch.tensor([0.0, peak, 0.0, -peak] * 3)
    expected = per_unit.repeat_interleave(sections_per_step)[:12]
    torch.testing.assert_close(per_section, expected, atol=1e-3, rtol=0)
