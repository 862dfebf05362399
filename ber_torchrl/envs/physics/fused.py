"""One actuation period of the pneumatic robot in one compiled call: the env's fast path.

Same model and discretisation as :func:`pneumatic.simulate_period` (Eqs. 3-9 and 11, RK4 at a
fixed step, N segments), rearranged so that no step needs a tensor op:

* κ is linear in the path pressures (Eq. 6), and so are I_0 and its time derivatives, so
  φ = I_0[κ] = A p, φ̇ = A ṗ, φ̈ = A p̈ with one [N, 4] matrix A = K_b I_0 R W (R repeats a
  section's value over its segments, W is :func:`pneumatic.wiring_matrix`): the wiring
  enters only through A;
* the six integrals I_0[·] of the body frame shape (Eq. 4) are running sums, not an N × N
  matrix product;
* the shape terms depend on the robot's actions and the time only, so a robot's 2n + 1 RK4
  stage times are computed side by side, one SIMD lane per stage time, before its RK4 loop
  (the loops along the body are sequential, but not across stage times).

The loops run in one numba kernel (compiled on first use, cached on disk), one robot after the
other. Archived runs are replayed bit for bit, so every operation of the shape terms, the
friction and RK4 is the one the fastmath build of issue 13 compiled to (its fused
multiply-adds, its reciprocals, the order of its vectorised sums), written out under strict
IEEE semantics, and sin and cos are :mod:`trig`'s, not the C library's, whose bits depend on
the CPU (issue 33). The result is a function of the inputs alone, on any x86-64 CPU and for
any numba target: ``tests/physics/test_fused_replay.py`` pins it to the bit. Unlike
:func:`integrate.simulate` the kernel does not check RK4's stability per step: that is proved
once per (dt, robot) by :func:`check_step_size`, which the env calls when it is built. The
end state is still checked for NaN/inf.
"""

from __future__ import annotations

import functools
import math

import numba
import numpy as np
import torch
from numba import types
from numba.extending import overload

from ber_torchrl.envs.physics.fused_shape import stage_terms, term_index, workspace
from ber_torchrl.envs.physics.kernel_version import kernel_digest
from ber_torchrl.envs.physics.params import SIMULATORS, PneumaticParams
from ber_torchrl.envs.physics.pneumatic import simulate_period, wiring_matrix
from ber_torchrl.envs.physics.simd import fma, lane, load, splat, sqrt, sum_lanes
from ber_torchrl.envs.physics.trig import sincos


def pressure_to_angle(params: PneumaticParams) -> np.ndarray:
    """A [N, 4] with φ = I_0[κ] = A p for path pressures p (Eqs. 5-6), in float64."""
    body = params.body
    n, h = body.n_segments, body.segment_length
    lower = np.tril(np.ones((n, n))) - 0.5 * np.eye(n)
    antiderivative = h * (lower - lower.mean(axis=0, keepdims=True))
    per_segment = np.repeat(
        wiring_matrix(params, torch.float64).numpy(), params.segments_per_section, 0
    )
    # Each entry a correctly rounded sum, not BLAS's product, whose blocking (so its bits)
    # depends on the CPU.
    scaled = params.k_b * antiderivative
    return np.array([[math.fsum(row * column) for column in per_segment.T] for row in scaled])


def _frame_velocity(state):
    """cos θ̄, sin θ̄ and the body-frame COM velocity (v_x, v_y) = R(−θ̄) (ẋ̄, ẏ̄)."""


@overload(_frame_velocity, inline="always")
def _frame_velocity_in(state):
    # A float32 state (the env's, at the first stage of each step) was kept in float32 here.
    if state.dtype == types.float32:

        def single(state):
            sin64, cos64 = sincos(float(state[2]))
            sin, cos = np.float32(sin64), np.float32(cos64)
            v_x, v_y = fma(cos, state[3], state[4] * sin), fma(state[4], cos, -(state[3] * sin))
            return float(cos), float(sin), float(v_x), float(v_y)

        return single

    def double(state):
        sin, cos = sincos(state[2])
        return cos, sin, fma(state[4], sin, cos * state[3]), fma(state[4], cos, -(sin * state[3]))

    return double


@numba.njit(inline="always")
def _friction(segment, motion, mu, sums):
    """Eq. 7 at four segments (``segment`` = their shape terms, see :mod:`fused_shape`),
    regularised as in :func:`friction.friction_density`, added to ``sums`` = the load on x̂,
    ŷ and the torque in the body frame: u = V_body + θ̄' ẑ × r + ṙ on û_f = t̂ and û_n = n̂."""
    c, s, lever_f, shape_f, lever_n, shape_n = segment
    v_x, v_y, omega = motion
    half_difference, mu_b, minus_mu_t, v2 = mu  # (μ_f − μ_b)/2, μ_b, −μ_t, v_reg²
    load_x, load_y, torque = sums
    u_f = fma(omega, lever_f, fma(v_y, s, fma(v_x, c, shape_f)))
    u_n = fma(lever_n, omega, -fma(-c, v_y, s * v_x)) + shape_n
    square_f = fma(u_f, u_f, v2)
    inverse = 1.0 / sqrt(fma(u_n, u_n, square_f))
    if half_difference == 0.0:  # μ_f = μ_b: 0·s + μ_b is μ_b whatever s, so skip its root
        mu_l = splat(mu_b)
    else:
        mu_l = fma(half_difference, fma(u_f, 1.0 / sqrt(square_f), 1.0), mu_b)
    g_f, g_n = (u_f * inverse) * -mu_l, (u_n * minus_mu_t) * inverse
    load_x = fma(g_f, c, -fma(g_n, s, -load_x))
    return load_x, fma(g_f, s, fma(g_n, c, load_y)), fma(g_f, lever_f, fma(g_n, lever_n, torque))


@numba.njit(inline="always")
def _segments(terms, at):
    """The six shape terms of 4 segments, from :func:`fused_shape.term_index` ``at``."""
    return (
        load(terms, (at,)),
        load(terms, (at + 4,)),
        load(terms, (at + 8,)),
        load(terms, (at + 12,)),
        load(terms, (at + 16,)),
        load(terms, (at + 20,)),
    )


@numba.njit(_nrt=False)
def _acceleration(state, terms, scalars, stage, n, consts, deriv):
    """d/dt (x̄, ȳ, θ̄, ẋ̄, ẏ̄, θ̄') of Eq. 8 integrated over the body at stage time ``stage``,
    summed as the fastmath build's loop did: 8 segments at a time in two sets of 4 lanes,
    then one by one."""
    cos, sin, v_x, v_y = _frame_velocity(state)
    omega = float(state[5])
    motion = (v_x, v_y, omega)
    mu = ((consts[6] - consts[7]) * 0.5, consts[7], -consts[8], consts[9])  # see _friction
    zero = splat(0.0)
    low, high = (zero, zero, zero), (zero, zero, zero)
    for j in range(0, n - n % 8, 8):
        low = _friction(_segments(terms, term_index(stage, n, 0, j)), motion, mu, low)
        high = _friction(_segments(terms, term_index(stage, n, 0, j + 4)), motion, mu, high)
    sums = (
        splat(sum_lanes(low[0] + high[0])),
        splat(sum_lanes(low[1] + high[1])),
        splat(sum_lanes(low[2] + high[2])),
    )
    for j in range(n - n % 8, n):  # one segment, in every lane
        at = term_index(stage, n, 0, j)
        segment = (
            splat(terms[at]),
            splat(terms[at + 4]),
            splat(terms[at + 8]),
            splat(terms[at + 12]),
            splat(terms[at + 16]),
            splat(terms[at + 20]),
        )
        sums = _friction(segment, motion, mu, sums)
    scale = consts[4] * consts[3] / consts[5]
    load_x, load_y = lane(sums[0], 0) * scale, lane(sums[1], 0) * scale
    deriv[0], deriv[1], deriv[2] = float(state[3]), float(state[4]), omega
    deriv[3] = fma(load_x, cos, -(load_y * sin))
    deriv[4] = fma(load_y, cos, sin * load_x)
    spin = fma(omega, scalars[stage, 1], scalars[stage, 2])
    deriv[5] = fma(lane(sums[2], 0), scalars[stage, 0], -spin)


@numba.njit(_nrt=False)
def _rk4(x, terms, scalars, n, consts, dt, k):
    """RK4 over one period from ``x`` (in place), with the stage terms of
    :func:`fused_shape.stage_terms`; ``k`` [5, 6] is scratch. Without the runtime's
    reference counts: nothing is allocated here, and counting each view costs more than
    a segment's friction."""
    k1, k2, k3, k4, probe = k[0], k[1], k[2], k[3], k[4]
    sixth = dt * (1.0 / 6.0)
    for step in range(scalars.shape[0] // 2):
        start, mid, end = 2 * step, 2 * step + 1, 2 * step + 2
        _acceleration(x, terms, scalars, start, n, consts, k1)
        for i in range(6):
            probe[i] = fma(dt * 0.5, k1[i], float(x[i]))
        _acceleration(probe, terms, scalars, mid, n, consts, k2)
        for i in range(6):
            probe[i] = fma(dt * 0.5, k2[i], float(x[i]))
        _acceleration(probe, terms, scalars, mid, n, consts, k3)
        for i in range(6):
            probe[i] = fma(dt, k3[i], float(x[i]))
        _acceleration(probe, terms, scalars, end, n, consts, k4)
        for i in range(6):
            x[i] = fma(sixth, fma(2.0, k2[i] + k3[i], k4[i] + k1[i]), float(x[i]))


def _compile(sources: str):
    """The cached kernel, its cache keyed on ``sources`` (:func:`kernel_digest`) too: numba
    hashes a closure's cells into the key; the functions it calls compile into it and are
    not cached apart."""

    @numba.njit(cache=True)
    def period_kernel(state, b_a, b_a_pre, c, angle, curvature, rows, consts, n_steps, dt, out):
        """RK4 over one period for each robot in turn: ``state`` [B, 6] → ``out`` [B, 6] (same
        dtype); False when an end state is not finite. The robot is :func:`_constants`."""
        sources  # noqa: B018 (a closure cell: part of the cache key)
        lanes, n, model = 2 * n_steps + 1, angle.shape[0], (angle, curvature, rows, consts)
        t = np.empty(lanes + 3)  # the stage times 0, t + dt/2, t + dt of each step, padded
        t[0] = 0.0
        for step in range(n_steps):
            t[2 * step + 1], t[2 * step + 2] = step * dt + dt * 0.5, step * dt + dt
        t[lanes:] = t[lanes - 1]
        work, k = workspace(n, curvature.shape[0]), np.empty((5, 6))
        terms, scalars = np.empty(lanes * ((n + 3) // 4) * 24), np.empty((lanes, 3))
        bias, x = np.empty(8), np.empty_like(state[0])  # x: the state's dtype, as RK4 rounds it
        finite = True
        for b in range(state.shape[0]):
            for i in range(2):  # Eq. 11: b_1, b_2 = max(0, b_a), b_3, b_4 = −min(0, b_a)
                for offset, value in ((0, float(b_a[b, i])), (4, float(b_a_pre[b, i]))):
                    bias[offset + i] = value if value > 0.0 else 0.0
                    bias[offset + i + 2] = -value if value < 0.0 else -0.0
            stage_terms(t, float(c[b]), bias, model, work, terms, scalars)
            x[:] = state[b]
            _rk4(x, terms, scalars, n, consts, dt, k)
            for i in range(6):
                out[b, i] = x[i]
                finite &= math.isfinite(x[i])
        return finite

    return period_kernel


_period_kernel = _compile(kernel_digest())


@functools.lru_cache(maxsize=16)
def _constants(params: PneumaticParams) -> tuple[np.ndarray, ...]:
    """A [N, 4]; the distinct rows of K_b W [U, 4] and the row of each segment [N]; the
    scalar parameters."""
    body, friction = params.body, params.friction
    consts = [
        params.p_m,
        2 * math.pi / params.period,
        params.period,
        body.segment_length,
        body.gravity,
        body.length,
        friction.mu_f,
        friction.mu_b,
        friction.mu_t,
        friction.v_reg**2,
    ]
    wiring, section_row = np.unique(
        wiring_matrix(params, torch.float64).numpy(), axis=0, return_inverse=True
    )
    segment_row = np.repeat(section_row.astype(np.int64), params.segments_per_section)
    return pressure_to_angle(params), params.k_b * wiring, segment_row, np.array(consts)


def fused_period(
    b_a: torch.Tensor,
    b_a_pre: torch.Tensor,
    c: torch.Tensor,
    state: torch.Tensor,
    dt: float,
    params: PneumaticParams,
) -> torch.Tensor:
    """The state (x̄, ȳ, θ̄, ẋ̄, ẏ̄, θ̄') [B, 6] after one period from ``state`` [B, 6].

    ``b_a``, ``b_a_pre`` [B, 2]: this and the previous period's action biases (kPa);
    ``c`` [B] ∈ {−1, 1}. The kernel runs on the CPU: inputs on another device (``device=cuda``)
    are copied there and the result back. It computes in float64 and returns the dtype
    of ``state``, except that a float32 state stays float32 between RK4 steps (and in the
    body-frame velocity of each step's first stage), as issue 13's kernel rounded it.
    Raises ``FloatingPointError`` when the end state is not finite.
    """
    n_steps = round(params.period / dt)
    if n_steps < 1 or abs(n_steps * dt - params.period) > 1e-9 * max(params.period, 1.0):
        raise ValueError(f"period / dt must be a positive integer, got {params.period} / {dt}")
    # Zero-copy views; numba compiles (and caches) one kernel per input dtype and layout.
    out = torch.empty(state.shape[0], 6, dtype=state.dtype, device="cpu")
    inputs = (x.detach().cpu().numpy() for x in (state, b_a, b_a_pre, c))
    if not _period_kernel(*inputs, *_constants(params), n_steps, dt, out.numpy()):
        raise FloatingPointError("the simulated state is no longer finite; reduce dt")
    return out.to(state.device)


def reference_period(
    b_a: torch.Tensor,
    b_a_pre: torch.Tensor,
    c: torch.Tensor,
    state: torch.Tensor,
    dt: float,
    params: PneumaticParams,
) -> torch.Tensor:
    """:func:`fused_period` through :func:`pneumatic.simulate_period` (torch, eager, in the
    dtype of ``state``, with the per-step stability check): the path the kernel is tested on."""
    out = simulate_period(b_a, b_a_pre, c, state[:, :3], state[:, 3:], dt, params)
    return torch.cat([out.pose[-1], out.velocity[-1]], dim=-1)


#: The env's choice of simulator: one signature, ``(b_a, b_a_pre, c, state, dt, params)``.
PERIODS = dict(zip(SIMULATORS, (fused_period, reference_period), strict=True))


@functools.lru_cache(maxsize=16)
def check_step_size(dt: float, params: PneumaticParams, periods: int = 4, robots: int = 32) -> None:
    """Raise ``FloatingPointError`` when RK4 at ``dt`` is unstable for this robot.

    Runs the reference path (float64), whose per-step check is
    :func:`integrate._check_stability`, on ``robots`` robots for ``periods`` periods of
    extreme actions (each bias at −b_m, 0 or b_m, either wave direction, seed 0): a sample
    that stands in for the per-step check the kernel skips (``benchmarks/step_size.py``
    runs it larger).
    """
    g, cpu64 = torch.Generator().manual_seed(0), {"dtype": torch.float64, "device": "cpu"}
    state, b_a_pre = torch.zeros(robots, 6, **cpu64), torch.zeros(robots, 2, **cpu64)
    for _ in range(periods):
        levels = torch.randint(-1, 2, (robots, 3), generator=g, device="cpu").to(torch.float64)
        b_a = levels[:, :2] * params.b_m
        c = torch.where(levels[:, 2] >= 0, 1.0, -1.0).to(torch.float64)
        state = reference_period(b_a, b_a_pre, c, state, dt, params)
        b_a_pre = b_a
