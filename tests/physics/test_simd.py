"""The SIMD lanes of the fused kernel round like the scalar code they replace."""

import numba
import numpy as np

from ber_torchrl.envs.physics.simd import fma, lane, load, pack, splat, sqrt, store, sum_lanes

# a·b = 1 − 2⁻⁶⁰ rounds to 1 in float64: a·b − 1 is 0 with the product rounded, −2⁻⁶⁰ fused.
A, B = 1.0 + 2.0**-30, 1.0 - 2.0**-30


@numba.njit
def _fused(a, b, c):
    return fma(a, b, c), lane(fma(splat(a), b, pack(c, c, c, c)), 2)


@numba.njit
def _lanewise(x, out):
    v = load(x, (0,))
    store(out, (0,), (v * v - v) / sqrt(v + 1.0))
    return sum_lanes(v)


def test_fma_rounds_once_on_floats_and_lanes():
    assert A * B - 1.0 == 0.0
    assert _fused(A, B, -1.0) == (-(2.0**-60), -(2.0**-60))


def test_fma_of_float32s_rounds_once_in_float32():
    a, b, c = (np.float32(x) for x in (1.0 + 2.0**-13, 1.0 - 2.0**-13, -1.0))
    assert a * b + c == 0.0
    assert _fused(a, b, c)[0] == -(2.0**-26)


def test_lanes_compute_what_each_lane_would_alone():
    x, out = np.array([0.3, 1e-3, 7.0, 2.5]), np.empty(4)
    _lanewise(x, out)
    np.testing.assert_array_equal(out, (x * x - x) / np.sqrt(x + 1.0))


def test_lanes_sum_pairwise_as_llvm_reduces_them():
    # (x0 + x2) + (x1 + x3) = 2; left to right it would be 1.
    assert _lanewise(np.array([1e16, 1.0, -1e16, 1.0]), np.empty(4)) == 2.0
