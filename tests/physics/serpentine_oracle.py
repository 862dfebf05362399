"""A slow float64 reference for the serpentine model: scipy ``solve_ivp`` on a world-frame RHS.

Written independently of the torch code: positions, velocities and friction in the world
frame, the rotation from dH/dt = τ with H = ρ∫(X − X̄) × Ẋ ds solved for θ̄'' directly,
and the pneumatic curvature rebuilt from Eq. 9 and the wiring table path by path. It shares
only the spatial discretisation (N segments, cumulative-midpoint I_0).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from ber_torchrl.envs.physics.pneumatic import PneumaticParams


def _i0(f: np.ndarray, h: float) -> np.ndarray:
    cumulative = h * (np.cumsum(f, axis=-1) - 0.5 * f)
    return cumulative - cumulative.mean(axis=-1, keepdims=True)


def pneumatic_rates(t: float, b_a, b_a_pre, c: float, params: PneumaticParams):
    """κ, κ̇, κ̈ per segment [N] for one body at relative time t (Eqs. 6, 9, 11)."""
    w = 2 * math.pi / params.period

    def biases(b):
        return [max(0.0, b[0]), max(0.0, b[1]), -min(0.0, b[0]), -min(0.0, b[1])]

    b, b_pre = biases(b_a), biases(b_a_pre)
    p, dp, ddp = [], [], []
    for i in range(4):
        phase = c * w * t + i * math.pi / 2
        ramp = (b[i] - b_pre[i]) / params.period
        p.append(params.p_m * math.sin(phase) + b_pre[i] + ramp * t)
        dp.append(params.p_m * c * w * math.cos(phase) + ramp)
        ddp.append(-params.p_m * w * w * math.sin(phase))
    out = []
    for q in (p, dp, ddp):
        section = [params.k_b * (q[left - 1] - q[right - 1]) for left, right in params.wiring]
        out.append(np.repeat(np.array(section), params.segments_per_section))
    return out


def oracle_rhs(t, y, rates, params: PneumaticParams):
    body, fr = params.body, params.friction
    h, rho, g = body.segment_length, body.density, body.gravity
    vx, vy, om = y[3], y[4], y[5]
    kappa, kappa_t, kappa_tt = rates(t)
    theta = y[2] + _i0(kappa, h)
    theta_t = om + _i0(kappa_t, h)
    tangent = np.stack([np.cos(theta), np.sin(theta)])
    normal = np.stack([-np.sin(theta), np.cos(theta)])
    rel = _i0(tangent, h)
    rel_dot = _i0(theta_t * normal, h)
    u = np.array([vx, vy])[:, None] + rel_dot
    u_f, u_n = (u * tangent).sum(0), (u * normal).sum(0)
    speed = np.sqrt(u_f**2 + u_n**2 + fr.v_reg**2)
    heaviside = 0.5 * (1 + u_f / np.sqrt(u_f**2 + fr.v_reg**2))
    mu_l = fr.mu_f * heaviside + fr.mu_b * (1 - heaviside)
    force = -rho * g * (mu_l * u_f / speed * tangent + fr.mu_t * u_n / speed * normal)
    total = h * force.sum(1)
    torque = h * (rel[0] * force[1] - rel[1] * force[0]).sum()

    def cross_sum(a):
        return rho * h * (rel[0] * a[1] - rel[1] * a[0]).sum()

    # Ẍ − X̄'' = I_0[θ_tt n − θ_t² t], θ_tt = θ̄'' + I_0[κ_tt]; dH/dt = ρ∫ rel × that = τ.
    known = cross_sum(_i0(_i0(kappa_tt, h) * normal - theta_t**2 * tangent, h))
    alpha = (torque - known) / cross_sum(_i0(normal, h))
    mass = rho * body.length
    return [vx, vy, om, total[0] / mass, total[1] / mass, alpha]


def oracle_period(
    b_a, b_a_pre, c: float, params: PneumaticParams, y0=None, t_eval=None
) -> np.ndarray:
    """State (x̄, ȳ, θ̄, ẋ̄, ẏ̄, θ̄') [len(t_eval), 6] over one period for one body."""
    y0 = np.zeros(6) if y0 is None else np.asarray(y0, dtype=float)
    t_eval = np.array([params.period]) if t_eval is None else t_eval

    def rates(t):
        return pneumatic_rates(t, b_a, b_a_pre, c, params)

    sol = solve_ivp(
        oracle_rhs,
        (0.0, params.period),
        y0,
        method="DOP853",
        rtol=1e-10,
        atol=1e-12,
        t_eval=t_eval,
        args=(rates, params),
    )
    if not sol.success:
        raise RuntimeError(sol.message)
    return sol.y.T
