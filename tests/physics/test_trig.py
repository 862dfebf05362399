"""The kernel's own sin and cos: within an ulp of the exact values, on every quadrant."""

import math

import mpmath
import numba
import numpy as np
import pytest

from ber_torchrl.envs.physics.trig import sincos


@numba.njit
def _sincos_of(x, sin, cos):
    for i in range(x.size):
        sin[i], cos[i] = sincos(x[i])


def _evaluate(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    sin, cos = np.empty_like(x), np.empty_like(x)
    _sincos_of(x, sin, cos)
    return sin, cos


def _ulps(got: np.ndarray, x: np.ndarray, exact) -> float:
    """The largest |got − exact(x)| in ulps of the exact value (200-bit mpmath)."""
    with mpmath.workprec(200):
        errors = []
        for g, xi in zip(got.tolist(), x.tolist(), strict=True):
            value = exact(mpmath.mpf(xi))
            errors.append(float(abs(mpmath.mpf(g) - value)) / math.ulp(float(value)))
    return max(errors)


#: Headings and stage phases as the kernel meets them, many turns, tiny angles, and the
#: multiples of π/2 where the reduction cancels most.
ANGLES = np.concatenate(
    [
        np.random.default_rng(0).uniform(-7.0, 7.0, 3000),
        np.random.default_rng(1).uniform(-1e5, 1e5, 1000),
        np.random.default_rng(2).uniform(-1e-4, 1e-4, 300),
        np.arange(-300, 301) * (math.pi / 2),
    ]
)


@pytest.mark.parametrize(("which", "exact"), [(0, mpmath.sin), (1, mpmath.cos)])
def test_sin_and_cos_are_within_an_ulp(which, exact):
    assert _ulps(_evaluate(ANGLES)[which], ANGLES, exact) < 1.0


def test_sin_is_odd_and_cos_even():
    sin, cos = _evaluate(ANGLES)
    sin_neg, cos_neg = _evaluate(-ANGLES)
    np.testing.assert_array_equal(sin_neg, -sin)
    np.testing.assert_array_equal(cos_neg, cos)


def test_a_non_finite_angle_gives_nan():
    sin, cos = _evaluate(np.array([math.inf, -math.inf, math.nan]))
    assert np.isnan(sin).all() and np.isnan(cos).all()
