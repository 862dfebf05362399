"""sin and cos with the same bits on every CPU, for the fused kernel.

The C library's ``sin``/``cos`` pick an implementation per CPU when a process starts (glibc's
FMA, AVX2 and SSE2 variants), and they differ in the last bit now and then, so a kernel that
calls them gives other end states on another machine, and an archived run stops replaying
there. These are fdlibm's algorithms in the form of FreeBSD's msun (``e_rem_pio2.c``,
``k_sin.c``, ``k_cos.c``: their constants, their order of operations), compiled by numba
under strict IEEE semantics with no fused multiply-add: every operation is one correctly
rounded ``+``, ``−``, ``×``, so the result is a function of the input bits alone. Their error is
below one ulp, as the C library's.

The argument is reduced by the medium-size Cody-Waite reduction of ``e_rem_pio2.c`` (π/2 in
three parts of 33 bits and its tails), exact to 118-151 bits for |x| < 2¹⁹·π/2 ≈ 8.2·10⁵.
Beyond it (a robot's heading after 1.3·10⁵ turns) the result is still the same on every
machine, but no longer within an ulp: the kernel has no use for it.
"""

from __future__ import annotations

import math

import numba

# e_rem_pio2.c: 2/π; π/2 = PIO2_1 + PIO2_1T = PIO2_1 + PIO2_2 + PIO2_2T = … (33-bit parts).
_INV_PIO2 = 6.36619772367581382433e-01
_PIO2_1, _PIO2_1T = 1.57079632673412561417e00, 6.07710050650619224932e-11
_PIO2_2, _PIO2_2T = 6.07710050630396597660e-11, 2.02226624879595063154e-21
_PIO2_3, _PIO2_3T = 2.02226624871116645580e-21, 8.47842766036889956997e-32
_ROUND = 6755399441055744.0  # 1.5·2⁵²: x + _ROUND − _ROUND is x rounded to an integer

# k_sin.c: sin x ≈ x + S1 x³ + … + S6 x¹³ on [−π/4, π/4].
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
# k_cos.c: cos x ≈ 1 − x²/2 + C1 x⁴ + … + C6 x¹⁴ on [−π/4, π/4].
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11


@numba.njit(inline="always")
def _exponent(x):
    """The binary exponent of x (frexp's), standing in for e_rem_pio2.c's high-word shifts."""
    return math.frexp(x)[1]


@numba.njit(inline="always")
def _reduce(x):
    """x = n·π/2 + (y0 + y1), |y0 + y1| ≤ π/4: (n mod 4 as a float, y0, y1)."""
    fn = (x * _INV_PIO2 + _ROUND) - _ROUND
    r = x - fn * _PIO2_1
    w = fn * _PIO2_1T  # good to 85 bits
    y0 = r - w
    if y0 == 0.0 or _exponent(x) - _exponent(y0) > 16:  # cancellation: 2nd part, 118 bits
        t = r
        w = fn * _PIO2_2
        r = t - w
        w = fn * _PIO2_2T - ((t - r) - w)
        y0 = r - w
        if y0 == 0.0 or _exponent(x) - _exponent(y0) > 49:  # 3rd part, 151 bits
            t = r
            w = fn * _PIO2_3
            r = t - w
            w = fn * _PIO2_3T - ((t - r) - w)
            y0 = r - w
    y1 = (r - y0) - w
    return fn - 4.0 * math.floor(fn * 0.25), y0, y1


@numba.njit(inline="always")
def _kernel_sin(x, y):
    """sin(x + y) on [−π/4, π/4], y the tail of x (k_sin.c, iy = 1)."""
    z = x * x
    w = z * z
    r = _S2 + z * (_S3 + z * _S4) + z * w * (_S5 + z * _S6)
    v = z * x
    return x - ((z * (0.5 * y - v * r) - y) - v * _S1)


@numba.njit(inline="always")
def _kernel_cos(x, y):
    """cos(x + y) on [−π/4, π/4], y the tail of x (k_cos.c)."""
    z = x * x
    w = z * z
    r = z * (_C1 + z * (_C2 + z * _C3)) + w * w * (_C4 + z * (_C5 + z * _C6))
    hz = 0.5 * z
    w = 1.0 - hz
    return w + (((1.0 - w) - hz) + (z * r - x * y))


@numba.njit(inline="always")
def sincos(x):
    """(sin x, cos x) of a float64, the same bits on every machine."""
    n, y0, y1 = _reduce(x)
    s, c = _kernel_sin(y0, y1), _kernel_cos(y0, y1)
    if n == 0.0:
        return s, c
    if n == 1.0:
        return c, -s
    if n == 2.0:
        return -s, -c
    return -c, s  # n = 3, or NaN when x is not finite (s and c are NaN then)
