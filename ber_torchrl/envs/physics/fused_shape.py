"""The body-frame shape terms of :mod:`fused`, one SIMD lane per RK4 stage time.

The terms depend on a robot's actions and on the time only, so the 2n + 1 stage times of a
period are independent: they run four at a time (:mod:`simd`) down the body, whose loops are
sequential. Archived runs are replayed bit for bit, so each operation is the one that the
fastmath build of issue 13 compiled to, written out: its fused multiply-adds, its reciprocals
(1/T, 1/N, 1/I), and the order of its vectorised sums (:func:`_sum_along`, :func:`_levers`);
sin and cos are :mod:`trig`'s. ``tests/physics/test_fused_replay.py`` pins the result to the
bit.

``model`` is :func:`fused._constants`' tuple: A [N, 4], the distinct rows of K_b W [U, 4], the
row of each segment [N], the scalar parameters.
"""

from __future__ import annotations

import numba
import numpy as np

from ber_torchrl.envs.physics.simd import fma, lane, load, pack, splat, store
from ber_torchrl.envs.physics.trig import sincos


@numba.njit(inline="always")
def _at(j, q):
    """Where row ``q`` of segment ``j`` starts in the flat shape scratch [N × 8 × 4]."""
    return 32 * j + 4 * q


@numba.njit(inline="always")
def term_index(stage: int, n: int, q: int, j: int) -> int:
    """Where term ``q`` of segment ``j`` at stage time ``stage`` is in the flat terms
    [T × ⌈N/4⌉ × 6 × 4]: segments in blocks of 4, so that 4 segments of a term load as one
    vector (:func:`fused._acceleration`) and a block's offsets are constants."""
    return (stage * ((n + 3) // 4) + j // 4) * 24 + 4 * q + j % 4


@numba.njit(inline="always")
def _sincos(v):
    """sin and cos of each lane, one lane at a time (:func:`trig.sincos`: the same bits on
    every CPU, where the C library's differ by CPU)."""
    (sa, ca), (sb, cb) = sincos(lane(v, 0)), sincos(lane(v, 1))
    (sc, cc), (sd, cd) = sincos(lane(v, 2)), sincos(lane(v, 3))
    return pack(sa, sb, sc, sd), pack(ca, cb, cc, cd)


@numba.njit(inline="always")
def _pressures(t, c, bias, consts, pres):
    """Eq. 9 at the stage times ``t`` (lanes): ``pres`` [12 × 4] = p_i, ∂p_i/∂t, ∂²p_i/∂t² of
    paths 1-4, for ``bias`` [8] = (b_1, …, b_4) then the previous period's."""
    p_m, omega = consts[0], consts[1]
    rate = 1.0 / consts[2]
    ramp = (
        (bias[0] - bias[4]) * rate,
        (bias[1] - bias[5]) * rate,
        (bias[2] - bias[6]) * rate,
        (bias[3] - bias[7]) * rate,
    )
    sin, cos = _sincos(t * (c * omega))
    p_sin, p_cos = sin * p_m, cos * p_m
    amplitude, omega2 = p_m * (omega * c), omega * omega
    a_sin, a_cos = sin * amplitude, cos * amplitude
    store(pres, (0,), fma(ramp[0], t, p_sin + bias[4]))
    store(pres, (4,), fma(ramp[1], t, p_cos + bias[5]))
    store(pres, (8,), fma(ramp[2], t, bias[6] - p_sin))
    store(pres, (12,), fma(ramp[3], t, bias[7] - p_cos))
    store(pres, (16,), a_cos + ramp[0])
    store(pres, (20,), ramp[1] - a_sin)
    store(pres, (24,), ramp[2] - a_cos)
    store(pres, (28,), a_sin + ramp[3])
    store(pres, (32,), -p_sin * omega2)
    store(pres, (36,), -p_cos * omega2)
    store(pres, (40,), p_sin * omega2)
    store(pres, (44,), p_cos * omega2)


@numba.njit(inline="always")
def _along(angle, j, pres, first):
    """Σ_i A_ji x_i over rows ``first`` to ``first + 3`` of ``pres`` (φ, φ̇ or φ̈ of Eq. 6 at
    segment j), as three FMAs on A_j0 x_0."""
    out = load(pres, (4 * first,)) * angle[j, 0]
    out = fma(angle[j, 1], load(pres, (4 * first + 4,)), out)
    out = fma(angle[j, 2], load(pres, (4 * first + 8,)), out)
    return fma(angle[j, 3], load(pres, (4 * first + 12,)), out)


@numba.njit(inline="always")
def _integrate(shape, row, j, f, running, h):
    """Row ``row`` of Eq. 4's running sum h(Σ_{i<j} f_i + f_j/2) at segment ``j``."""
    store(shape, (_at(j, row),), fma(f, 0.5, running) * h)
    return f + running


@numba.njit(inline="always")
def _shape(angle, curvature, segment_row, h, pres, half, shape):
    """Eqs. 4-6 at four stage times: ``shape`` [N × 8 × 4] = cos φ, sin φ, then r = I_0[t̂],
    ṙ = I_0[φ̇ n̂], r̈ = I_0[φ̈ n̂ − φ̇² t̂] (x and y; t̂ = (cos φ, sin φ), n̂ = ẑ × t̂) before
    their means are taken out. φ_j − φ_{j−1} = h(κ_{j−1} + κ_j)/2, so e^{iφ} follows from
    e^{iφ_0} by the half-segment rotations e^{ihκ/2} of each section, kept in ``half``
    [U × 2 × 4]; sections on the same pair of paths share theirs."""
    step = h * 0.5
    p0, p1 = load(pres, (0,)) * step, load(pres, (4,)) * step
    p2, p3 = load(pres, (8,)) * step, load(pres, (12,)) * step
    for r in range(curvature.shape[0]):
        kappa = fma(curvature[r, 1], p1, p0 * curvature[r, 0])
        kappa = fma(curvature[r, 3], p3, fma(curvature[r, 2], p2, kappa))
        sin, cos = _sincos(kappa)
        store(half, (8 * r,), cos)
        store(half, (8 * r + 4,), sin)
    si, co = _sincos(_along(angle, 0, pres, 0))
    zero = splat(0.0)
    s_rx, s_ry, s_drx, s_dry, s_ddrx, s_ddry = zero, zero, zero, zero, zero, zero
    row = segment_row[0]
    for j in range(angle.shape[0]):
        if j > 0:
            last, row = row, segment_row[j]
            cos_l, sin_l = load(half, (8 * last,)), load(half, (8 * last + 4,))
            cos_r, sin_r = load(half, (8 * row,)), load(half, (8 * row + 4,))
            rot_cos, rot_sin = fma(cos_r, cos_l, -(sin_l * sin_r)), fma(sin_r, cos_l, sin_l * cos_r)
            co, si = fma(rot_cos, co, -(rot_sin * si)), fma(rot_cos, si, rot_sin * co)
        store(shape, (_at(j, 0),), co)
        store(shape, (_at(j, 1),), si)
        phi_t, phi_tt = _along(angle, j, pres, 4), _along(angle, j, pres, 8)
        square = phi_t * phi_t
        s_rx = _integrate(shape, 2, j, co, s_rx, h)
        s_ry = _integrate(shape, 3, j, si, s_ry, h)
        s_drx = _integrate(shape, 4, j, si * -phi_t, s_drx, h)
        s_dry = _integrate(shape, 5, j, co * phi_t, s_dry, h)
        s_ddrx = _integrate(shape, 6, j, fma(-phi_tt, si, -(square * co)), s_ddrx, h)
        s_ddry = _integrate(shape, 7, j, fma(co, phi_tt, -(square * si)), s_ddry, h)


@numba.njit(inline="always")
def _sum_along(shape, n, q, acc):
    """Σ_j of row ``q`` of the N segments of ``shape``, in the order of the fastmath build's
    vectorised loop: 16 partial sums (4 lanes × 4 registers) added pairwise, a 4-lane
    epilogue, then term by term. ``acc`` [16 × 4] is scratch."""
    main, tail = n - n % 16, n - n % 4
    total = splat(0.0)
    if main > 0:
        for i in range(16):
            store(acc, (4 * i,), total)
        for j in range(main):
            i = 4 * (j % 16)
            store(acc, (i,), load(acc, (i,)) + load(shape, (_at(j, q),)))
        for i in range(4):  # register i holds partials i, i + 4, i + 8, i + 12
            low = load(acc, (4 * i,)) + load(acc, (4 * i + 16,))
            store(acc, (4 * i,), low + (load(acc, (4 * i + 32,)) + load(acc, (4 * i + 48,))))
        total = _combine(acc, 0)
    if tail > main:
        store(acc, (0,), total)
        for i in range(1, 4):
            store(acc, (4 * i,), 0.0)
        for j in range(main, tail):
            i = 4 * (j % 4)
            store(acc, (i,), load(acc, (i,)) + load(shape, (_at(j, q),)))
        total = _combine(acc, 0)
    for j in range(tail, n):
        total = total + load(shape, (_at(j, q),))
    return total


@numba.njit(inline="always")
def _scatter(terms, rows, q, j, value, count):
    """Term ``q`` of segment ``j`` at the first ``count`` lanes' stage times (``rows``, see
    :func:`term_index`) = lane k of ``value`` (k a constant in each store, so that no lane
    goes through memory)."""
    at = 24 * (j // 4) + 4 * q + j % 4
    terms[rows[0] + at] = lane(value, 0)
    if count > 1:
        terms[rows[1] + at] = lane(value, 1)
    if count > 2:
        terms[rows[2] + at] = lane(value, 2)
    if count > 3:
        terms[rows[3] + at] = lane(value, 3)


@numba.njit(inline="always")
def _moment(acc, row, r_x, r_y, a, b):
    """``acc[row]`` += r_x a + r_y b, as two FMAs."""
    store(acc, (4 * row,), fma(r_y, b, fma(r_x, a, load(acc, (4 * row,)))))


@numba.njit(inline="always")
def _combine(acc, row):
    """The fastmath build's reduction of its 4 partial sums ``acc[row:row + 4]``, kept in
    ``acc[row]`` and returned."""
    total = load(acc, (4 * row,)) + load(acc, (4 * row + 8,))
    total = total + (load(acc, (4 * row + 4,)) + load(acc, (4 * row + 12,)))
    store(acc, (4 * row,), total)
    return total


@numba.njit(inline="always")
def _levers(shape, n, acc, gravity, terms, scalars, first, count):
    """I_0 is mean-free, so the means come out of rows 2-7 of ``shape``; then, for the first
    ``count`` lanes, the stage times ``first + k`` get their :func:`term_index` terms (cos φ,
    sin φ and the lever arms of ω and of the shape velocity on û_f and û_n) and ``scalars``
    = ρgh/I, İ/I and ρ∫r×r̈ ds / I (ρh cancels: I = ρh Σ|r|²). From N = 36 the fastmath build
    summed the moments in 4 lanes, below it one term at a time; its last iterations fused
    other products."""
    scale = 1.0 / n
    for q in range(6):  # the means, in acc[16:22] (_sum_along takes acc[:16])
        store(acc, (4 * (16 + q),), _sum_along(shape, n, q + 2, acc) * scale)
    mean = (
        load(acc, (64,)),
        load(acc, (68,)),
        load(acc, (72,)),
        load(acc, (76,)),
        load(acc, (80,)),
        load(acc, (84,)),
    )
    rows = (
        term_index(first, n, 0, 0),
        term_index(first + 1, n, 0, 0),
        term_index(first + 2, n, 0, 0),
        term_index(first + 3, n, 0, 0),
    )
    vector = n - n % 4 if n >= 36 else 0
    for i in range(12):
        store(acc, (4 * i,), 0.0)
    for j in range(n):
        if j == vector and j > 0:
            for row in (0, 4, 8):
                _combine(acc, row)
        part = j % 4 if j < vector else 0
        at = _at(j, 0)
        co, si = load(shape, (at,)), load(shape, (at + 4,))
        r_x, r_y = load(shape, (at + 8,)) - mean[0], load(shape, (at + 12,)) - mean[1]
        dr_x, dr_y = load(shape, (at + 16,)) - mean[2], load(shape, (at + 20,)) - mean[3]
        # r̈ enters as ρ∫r×r̈ ds: r_x (r̈_y − m) + r_y (m − r̈_x), as the build subtracted it.
        ddr_x, ddr_y = mean[4] - load(shape, (at + 24,)), load(shape, (at + 28,)) - mean[5]
        _moment(acc, part, r_x, r_y, r_x, r_y)
        _moment(acc, part + 4, r_x, r_y, dr_x, dr_y)
        _moment(acc, part + 8, r_x, r_y, ddr_y, ddr_x)
        # u = V_body + θ̄' ẑ × r + ṙ on û_f = t̂ and û_n = n̂: lever of θ̄', then shape velocity.
        lever_f, shape_n = fma(si, r_x, -(co * r_y)), fma(co, dr_y, -(si * dr_x))
        if j < vector:
            lever_n, shape_f = fma(co, r_x, si * r_y), fma(co, dr_x, si * dr_y)
        else:
            lever_n, shape_f = fma(si, r_y, co * r_x), fma(si, dr_y, co * dr_x)
        for q, value in enumerate((co, si, lever_f, shape_f, lever_n, shape_n)):
            _scatter(terms, rows, q, j, value, count)
    if vector == n:
        for row in (0, 4, 8):
            _combine(acc, row)
    for k in range(count):
        inverse = 1.0 / acc[k]
        scalars[first + k, 0] = inverse * gravity
        scalars[first + k, 1] = inverse * (acc[16 + k] + acc[16 + k])
        scalars[first + k, 2] = inverse * acc[32 + k]


@numba.njit
def workspace(n: int, u: int) -> tuple[np.ndarray, ...]:
    """The scratch arrays of :func:`stage_terms` for N segments and U distinct curvature rows,
    flat so that the offsets of their rows are constants."""
    return np.empty(12 * 4), np.empty(u * 2 * 4), np.empty(n * 8 * 4), np.empty(22 * 4)


@numba.njit(_nrt=False)
def stage_terms(
    t: np.ndarray,
    c: float,
    bias: np.ndarray,
    model: tuple[np.ndarray, ...],
    work: tuple[np.ndarray, ...],
    terms: np.ndarray,
    scalars: np.ndarray,
) -> None:
    """The shape terms and scalars of one robot at its stage times ``t`` [T] (padded to a
    multiple of 4 with copies of the last): ``terms`` [T × N/4 × 6 × 4] (:func:`term_index`),
    ``scalars`` [T, 3] (see :func:`_levers`). ``c`` is the wave direction, ``bias`` [8] the
    biases of this and the previous period (Eq. 11); ``work`` the scratch of :func:`workspace`."""
    pres, half, shape, acc = work
    angle, curvature, segment_row, consts = model
    lanes, n = scalars.shape[0], angle.shape[0]
    for first in range(0, lanes, 4):
        _pressures(load(t, (first,)), c, bias, consts, pres)
        _shape(angle, curvature, segment_row, consts[3], pres, half, shape)
        count = min(4, lanes - first)
        _levers(shape, n, acc, consts[4], terms, scalars, first, count)
