"""The fused period kernel against the reference torch path, and its stability check."""

import math

import pytest
import torch

from ber_torchrl.envs.physics.fused import check_step_size, fused_period, reference_period
from ber_torchrl.envs.physics.params import WIRINGS
from ber_torchrl.envs.physics.pneumatic import PneumaticParams

DT = 0.04


def _random_periods(params, dtype, periods=5, batch=6, seed=0, dt=DT):
    """End states of both paths after ``periods`` periods of the same random actions."""
    g = torch.Generator().manual_seed(seed)
    fused = reference = torch.zeros(batch, 6, dtype=dtype)
    b_a_pre = torch.zeros(batch, 2, dtype=dtype)
    for _ in range(periods):
        action = (torch.rand(batch, 3, generator=g) * 2 - 1).to(dtype)
        b_a = action[:, :2] * params.b_m
        c = torch.where(action[:, 2] >= 0, 1.0, -1.0).to(dtype)
        fused = fused_period(b_a, b_a_pre, c, fused, dt, params)
        reference = reference_period(b_a, b_a_pre, c, reference, dt, params)
        b_a_pre = b_a
    return fused, reference


def _relative_com_difference(fused, reference):
    return (fused[:, :2] - reference[:, :2]).norm(dim=-1) / reference[:, :2].norm(dim=-1)


@pytest.mark.parametrize("wiring", WIRINGS)
@pytest.mark.parametrize(
    ("dtype", "tolerance", "atol"), [(torch.float32, 1e-4, 1e-5), (torch.float64, 1e-11, 1e-13)]
)
def test_matches_reference_over_five_random_periods(wiring, dtype, tolerance, atol):
    params = PneumaticParams(wiring=WIRINGS[wiring])
    fused, reference = _random_periods(params, dtype)
    assert fused.dtype == dtype
    assert reference[:, :2].norm(dim=-1).min() > 1e-3  # the robots have moved
    assert _relative_com_difference(fused, reference).max() < tolerance
    torch.testing.assert_close(fused, reference, rtol=tolerance, atol=atol)


def test_matches_reference_with_direction_dependent_friction():
    # μ_f ≠ μ_b switches on the regularised Heaviside of Eq. 7 (stiffer: dt = 0.04 s is not
    # stable for these coefficients).
    params = PneumaticParams(mu_f=0.1, mu_b=0.4)
    fused, reference = _random_periods(params, torch.float64, periods=2, dt=0.02)
    assert _relative_com_difference(fused, reference).max() < 1e-11


def test_wiring_enters_the_kernel():
    # Same actions, other wiring: a different gait, so a kernel ignoring the table would fail.
    per_section, _ = _random_periods(PneumaticParams(wiring=WIRINGS["per_section"]), torch.float64)
    per_actuator, _ = _random_periods(
        PneumaticParams(wiring=WIRINGS["per_actuator"]), torch.float64
    )
    assert (per_section - per_actuator).abs().max() > 1e-3


def test_non_finite_state_raises():
    state = torch.zeros(2, 6)
    state[1, 3] = math.nan
    zeros = torch.zeros(2, 2)
    with pytest.raises(FloatingPointError, match="no longer finite"):
        fused_period(zeros, zeros, torch.ones(2), state, DT, PneumaticParams())


def test_step_size_must_divide_the_period():
    zeros = torch.zeros(1, 2)
    with pytest.raises(ValueError, match="positive integer"):
        fused_period(zeros, zeros, torch.ones(1), torch.zeros(1, 6), 0.3, PneumaticParams())


@pytest.mark.parametrize("wiring", WIRINGS)
def test_converged_step_passes_the_stability_check(wiring):
    check_step_size(DT, PneumaticParams(wiring=WIRINGS[wiring]))


def test_too_large_step_fails_the_stability_check():
    with pytest.raises(FloatingPointError, match="too large for stability"):
        check_step_size(0.1, PneumaticParams())
