"""One actuation period of the pneumatic robot in one compiled call: the env's fast path.

Same model and discretisation as :func:`pneumatic.simulate_period` (Eqs. 3-9 and 11, RK4 at a
fixed step, N segments), rearranged so that no step needs a tensor op:

* κ is linear in the path pressures (Eq. 6), and so are I_0 and its time derivatives, so
  φ = I_0[κ] = A p, φ̇ = A ṗ, φ̈ = A p̈ with one [N, 4] matrix A = K_b I_0 R W (R repeats a
  section's value over its segments, W is :func:`pneumatic.wiring_matrix`): the wiring
  enters only through A;
* the six integrals I_0[·] of the body frame shape (Eq. 4) are running sums, not an N × N
  matrix product;
* the shape terms of a stage time are computed once and shared by the RK4 stages that use
  them (the end of one step is the start of the next).

The loops run in a numba kernel (compiled on first use, cached on disk), one robot after the
other. Unlike :func:`integrate.simulate` it does not check RK4's stability per step: that is
proved once per (dt, robot) by :func:`check_step_size`, which the env calls when it is built.
The end state is still checked for NaN/inf.
"""

from __future__ import annotations

import functools
import math

import numba
import numpy as np
import torch

from ber_torchrl.envs.physics.params import SIMULATORS, PneumaticParams
from ber_torchrl.envs.physics.pneumatic import simulate_period, wiring_matrix

#: Everything but the flags that let LLVM assume away NaN and inf (the NaN guard needs them).
_FASTMATH = {"reassoc", "contract", "nsz", "arcp"}


def pressure_to_angle(params: PneumaticParams) -> np.ndarray:
    """A [N, 4] with φ = I_0[κ] = A p for path pressures p (Eqs. 5-6), in float64."""
    body = params.body
    n, h = body.n_segments, body.segment_length
    lower = np.tril(np.ones((n, n))) - 0.5 * np.eye(n)
    antiderivative = h * (lower - lower.mean(axis=0, keepdims=True))
    per_segment = np.repeat(
        wiring_matrix(params, torch.float64).numpy(), params.segments_per_section, 0
    )
    return params.k_b * antiderivative @ per_segment


@numba.njit(cache=True, fastmath=_FASTMATH)
def _path_pressure(t, c, i, wave, bias, bias_pre, consts):
    """Eq. 9 for path i + 1: p_i, ∂p_i/∂t, ∂²p_i/∂t² at relative time ``t``, given
    ``wave`` = sin(c ωt + kπ/2) for k = 0-3 (so that cos(c ωt + iπ/2) = wave[i + 1])."""
    p_m, omega, period = consts[0], consts[1], consts[2]
    sin, cos = wave[i], wave[(i + 1) % 4]
    ramp = (bias[i] - bias_pre[i]) / period
    return p_m * sin + bias_pre[i] + ramp * t, p_m * c * omega * cos + ramp, -p_m * omega**2 * sin


@numba.njit(cache=True, fastmath=_FASTMATH)
def _stage_terms(t, c, bias, bias_pre, model, work, terms, scalars):
    """Body-frame shape at relative time ``t`` (Eqs. 4, 5, 9): fills ``terms`` [6, N] with
    cos φ, sin φ and the lever arms of ω and of the shape velocity on û_f and û_n, and
    ``scalars`` [3] with ρgh/I, İ/I and ρ∫r×r̈ ds / I (ρh cancels: I = ρh Σ|r|²).
    ``model`` is :func:`_constants`' tuple."""
    angle, curvature, section_row, consts = model
    h = consts[3]
    n = angle.shape[0]
    per_section = n // section_row.shape[0]
    sin, cos = math.sin(c * consts[1] * t), math.cos(c * consts[1] * t)
    wave = (sin, cos, -sin, -cos)
    p0, dp0, ddp0 = _path_pressure(t, c, 0, wave, bias, bias_pre, consts)
    p1, dp1, ddp1 = _path_pressure(t, c, 1, wave, bias, bias_pre, consts)
    p2, dp2, ddp2 = _path_pressure(t, c, 2, wave, bias, bias_pre, consts)
    p3, dp3, ddp3 = _path_pressure(t, c, 3, wave, bias, bias_pre, consts)
    # φ_j − φ_{j−1} = h(κ_{j−1} + κ_j)/2, so e^{iφ} follows from e^{iφ_0} by the half-segment
    # rotations e^{ihκ/2} of each section; sections on the same pair of paths share theirs.
    half_cos, half_sin = work[6], work[7]
    for k in range(curvature.shape[0]):
        kappa = curvature[k, 0] * p0 + curvature[k, 1] * p1 + curvature[k, 2] * p2
        kappa += curvature[k, 3] * p3
        half_cos[k], half_sin[k] = math.cos(0.5 * h * kappa), math.sin(0.5 * h * kappa)
    phi_0 = angle[0, 0] * p0 + angle[0, 1] * p1 + angle[0, 2] * p2 + angle[0, 3] * p3
    cos, sin = terms[0], terms[1]
    co, si = math.cos(phi_0), math.sin(phi_0)
    cos[0], sin[0] = co, si
    row = section_row[0]
    for j in range(1, n):
        last, row = row, section_row[j // per_section]
        rot_cos = half_cos[last] * half_cos[row] - half_sin[last] * half_sin[row]
        rot_sin = half_sin[last] * half_cos[row] + half_cos[last] * half_sin[row]
        co, si = co * rot_cos - si * rot_sin, si * rot_cos + co * rot_sin
        cos[j], sin[j] = co, si
    # r = I_0[t̂], ṙ = I_0[φ̇ n̂], r̈ = I_0[φ̈ n̂ − φ̇² t̂] (t̂ = (cos φ, sin φ), n̂ = ẑ × t̂) as
    # running sums h(Σ_{i<j} f_i + f_j/2), all six in one loop so that their additions overlap.
    rx, ry, drx, dry, ddrx, ddry = work[0], work[1], work[2], work[3], work[4], work[5]
    s_rx = s_ry = s_drx = s_dry = s_ddrx = s_ddry = 0.0
    for j in range(n):
        phi_t = angle[j, 0] * dp0 + angle[j, 1] * dp1 + angle[j, 2] * dp2 + angle[j, 3] * dp3
        phi_tt = angle[j, 0] * ddp0 + angle[j, 1] * ddp1 + angle[j, 2] * ddp2 + angle[j, 3] * ddp3
        co, si = cos[j], sin[j]
        f_drx, f_dry = -phi_t * si, phi_t * co
        f_ddrx = -phi_tt * si - phi_t * phi_t * co
        f_ddry = phi_tt * co - phi_t * phi_t * si
        rx[j], s_rx = h * (s_rx + 0.5 * co), s_rx + co
        ry[j], s_ry = h * (s_ry + 0.5 * si), s_ry + si
        drx[j], s_drx = h * (s_drx + 0.5 * f_drx), s_drx + f_drx
        dry[j], s_dry = h * (s_dry + 0.5 * f_dry), s_dry + f_dry
        ddrx[j], s_ddrx = h * (s_ddrx + 0.5 * f_ddrx), s_ddrx + f_ddrx
        ddry[j], s_ddry = h * (s_ddry + 0.5 * f_ddry), s_ddry + f_ddry
    # I_0 is mean-free: subtract each sum's mean over the body.
    m_rx, m_ry, m_drx, m_dry, m_ddrx, m_ddry = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    for j in range(n):
        m_rx += rx[j]
        m_ry += ry[j]
        m_drx += drx[j]
        m_dry += dry[j]
        m_ddrx += ddrx[j]
        m_ddry += ddry[j]
    inertia, inertia_rate, deformation = 0.0, 0.0, 0.0
    for j in range(n):
        r_x, r_y = rx[j] - m_rx / n, ry[j] - m_ry / n
        dr_x, dr_y = drx[j] - m_drx / n, dry[j] - m_dry / n
        inertia += r_x * r_x + r_y * r_y
        inertia_rate += r_x * dr_x + r_y * dr_y
        deformation += r_x * (ddry[j] - m_ddry / n) - r_y * (ddrx[j] - m_ddrx / n)
        # u = V_body + θ̄' ẑ × r + ṙ on û_f = t̂ and û_n = n̂: lever of θ̄', then shape velocity.
        terms[2, j] = r_x * sin[j] - r_y * cos[j]
        terms[3, j] = dr_x * cos[j] + dr_y * sin[j]
        terms[4, j] = r_x * cos[j] + r_y * sin[j]
        terms[5, j] = dr_y * cos[j] - dr_x * sin[j]
    scalars[0] = consts[4] / inertia
    scalars[1] = 2.0 * inertia_rate / inertia
    scalars[2] = deformation / inertia


@numba.njit(cache=True, fastmath=_FASTMATH)
def _com_acceleration(state, terms, scalars, consts, deriv):
    """d/dt (x̄, ȳ, θ̄, ẋ̄, ẏ̄, θ̄') of Eq. 8 integrated over the body, with the friction of
    Eq. 7 regularised as in :func:`friction.friction_density`."""
    h, gravity, length = consts[3], consts[4], consts[5]
    mu_f, mu_b, mu_t, v2 = consts[6], consts[7], consts[8], consts[9]
    cos_t, sin_t = math.cos(state[2]), math.sin(state[2])
    vx = cos_t * state[3] + sin_t * state[4]
    vy = cos_t * state[4] - sin_t * state[3]
    omega = state[5]
    cos, sin = terms[0], terms[1]
    load_x, load_y, torque = 0.0, 0.0, 0.0
    for j in range(terms.shape[1]):
        u_f = cos[j] * vx + sin[j] * vy + terms[2, j] * omega + terms[3, j]
        u_n = cos[j] * vy - sin[j] * vx + terms[4, j] * omega + terms[5, j]
        # x ** -0.5 vectorises (math.sqrt does not); with μ_f = μ_b the Heaviside drops out.
        inv_speed = (u_f * u_f + u_n * u_n + v2) ** -0.5
        mu_l = mu_b + (mu_f - mu_b) * 0.5 * (1.0 + u_f * (u_f * u_f + v2) ** -0.5)
        g_f, g_n = -mu_l * u_f * inv_speed, -mu_t * u_n * inv_speed
        load_x += g_f * cos[j] - g_n * sin[j]
        load_y += g_f * sin[j] + g_n * cos[j]
        torque += g_f * terms[2, j] + g_n * terms[4, j]
    load_x *= gravity * h / length
    load_y *= gravity * h / length
    deriv[0], deriv[1], deriv[2] = state[3], state[4], state[5]
    deriv[3] = cos_t * load_x - sin_t * load_y
    deriv[4] = sin_t * load_x + cos_t * load_y
    deriv[5] = torque * scalars[0] - scalars[1] * omega - scalars[2]


@numba.njit(cache=True, fastmath=_FASTMATH)
def _period_kernel(state, b_a, b_a_pre, c, model, n_steps, dt, out):
    """RK4 over one period for each robot in turn; ``state`` [B, 6] → ``out`` [B, 6]."""
    consts, n = model[3], model[0].shape[0]
    work, terms, scalars = np.empty((8, n)), np.empty((3, 6, n)), np.empty((3, 3))
    k1, k2, k3, k4, probe = np.empty((5, 6))
    bias, bias_pre = np.empty(4), np.empty(4)
    for b in range(state.shape[0]):
        for i in range(2):  # Eq. 11: b_1, b_2 = max(0, b_a), b_3, b_4 = −min(0, b_a)
            bias[i], bias[i + 2] = max(0.0, b_a[b, i]), -min(0.0, b_a[b, i])
            bias_pre[i], bias_pre[i + 2] = max(0.0, b_a_pre[b, i]), -min(0.0, b_a_pre[b, i])
        x = state[b].copy()
        start, mid, end = 0, 1, 2
        robot = (c[b], bias, bias_pre, model, work)
        _stage_terms(0.0, *robot, terms[start], scalars[start])
        for step in range(n_steps):
            t = step * dt
            _stage_terms(t + 0.5 * dt, *robot, terms[mid], scalars[mid])
            _stage_terms(t + dt, *robot, terms[end], scalars[end])
            _com_acceleration(x, terms[start], scalars[start], consts, k1)
            for i in range(6):
                probe[i] = x[i] + 0.5 * dt * k1[i]
            _com_acceleration(probe, terms[mid], scalars[mid], consts, k2)
            for i in range(6):
                probe[i] = x[i] + 0.5 * dt * k2[i]
            _com_acceleration(probe, terms[mid], scalars[mid], consts, k3)
            for i in range(6):
                probe[i] = x[i] + dt * k3[i]
            _com_acceleration(probe, terms[end], scalars[end], consts, k4)
            for i in range(6):
                x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
            start, end = end, start
        out[b] = x


@functools.lru_cache(maxsize=16)
def _constants(params: PneumaticParams) -> tuple[np.ndarray, ...]:
    """A [N, 4]; the distinct rows of K_b W [U, 4] and the row of each section [sections];
    the scalar parameters."""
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
    curvature = params.k_b * wiring
    return pressure_to_angle(params), curvature, section_row.astype(np.int64), np.array(consts)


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
    ``c`` [B] ∈ {−1, 1}. CPU tensors; the kernel computes in float64 and returns the dtype
    of ``state``. Raises ``FloatingPointError`` when the end state is not finite.
    """
    n_steps = round(params.period / dt)
    if n_steps < 1 or abs(n_steps * dt - params.period) > 1e-9 * max(params.period, 1.0):
        raise ValueError(f"period / dt must be a positive integer, got {params.period} / {dt}")
    # Zero-copy views; numba compiles (and caches) one kernel per input dtype and layout.
    inputs = (x.detach().numpy() for x in (state, b_a, b_a_pre, c))
    out = np.empty((state.shape[0], 6))
    _period_kernel(*inputs, _constants(params), n_steps, dt, out)
    if not np.isfinite(out).all():
        raise FloatingPointError("the simulated state is no longer finite; reduce dt")
    return torch.from_numpy(out).to(state.dtype)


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
    g = torch.Generator().manual_seed(0)
    state = torch.zeros(robots, 6, dtype=torch.float64)
    b_a_pre = torch.zeros(robots, 2, dtype=torch.float64)
    for _ in range(periods):
        levels = torch.randint(-1, 2, (robots, 3), generator=g).to(torch.float64)
        b_a = levels[:, :2] * params.b_m
        c = torch.where(levels[:, 2] >= 0, 1.0, -1.0).to(torch.float64)
        state = reference_period(b_a, b_a_pre, c, state, dt, params)
        b_a_pre = b_a
