"""Newton's law for the body, paper Eq. 8, integrated over it: internal forces drop out
because ∫f_int ds = 0 and ∫(X − X̄) × f_int ds = 0, which leaves six ODEs for the COM pose and
its velocity, driven by friction (Eq. 7) and the shape's own motion.

κ̇ and κ̈ come from the field's own ``rates`` (:class:`~.body.CurvatureField`, analytic for
the pneumatic robot) or from forward-mode autodiff of a plain callable, so the shape-change
terms of the rotation equation are exact for the prescribed field.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from ber_torchrl.envs.physics.body import BodyParams, CurvatureField, CurvatureFn
from ber_torchrl.envs.physics.friction import FrictionParams, friction_density


def with_time_derivatives(
    curvature: CurvatureFn | CurvatureField, s: torch.Tensor, t: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """κ, ∂κ/∂t, ∂²κ/∂t² at times ``t`` [T, 1, 1]: the field's own ``rates`` when it has
    them, else nested forward-mode autodiff of the callable."""
    if isinstance(curvature, CurvatureField):
        return curvature.rates(s, t)
    ones = torch.ones_like(t)

    def value_and_rate(tt: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return torch.func.jvp(lambda x: curvature(s, x), (tt,), (ones,))

    (kappa, kappa_t), (_, kappa_tt) = torch.func.jvp(value_and_rate, (t,), (ones,))
    return kappa, kappa_t, kappa_tt


@dataclass
class ShapeTerms:
    """Body-frame shape quantities at each stage time (leading dims T, B).

    ``coeff`` [T, B, 4, 2N] maps (V_body, ω, 1) to the local (u_f, u_n) of every segment,
    u_f in the first N columns and u_n in the last N; its first three rows map the friction
    densities back to (F_body, torque) (the same lever arms, by virtual work).
    ``load_scale`` [T, B, 3] = (g h / L, g h / L, ρ g h / I) turns Σ (friction / ρg) into
    accelerations; ``spin_damping`` = İ/I; ``deformation_torque`` = ρ∫ r × r̈ ds / I.
    """

    coeff: torch.Tensor
    load_scale: torch.Tensor
    spin_damping: torch.Tensor
    deformation_torque: torch.Tensor


def shape_terms(
    kappa: torch.Tensor,
    kappa_t: torch.Tensor,
    kappa_tt: torch.Tensor,
    body: BodyParams,
    antiderivative: torch.Tensor,
) -> ShapeTerms:
    """Shape r = X − X̄ in the body frame (rotated by −θ̄) and its rates, from Eqs. 4-5.

    With φ = I_0[κ]: r = I_0[t̂], ṙ = I_0[φ̇ n̂], r̈ = I_0[φ̈ n̂ − φ̇² t̂], t̂ = (cos φ, sin φ),
    n̂ = (−sin φ, cos φ). ``antiderivative`` is I_0's matrix (built outside compiled code).
    """
    h, rho = body.segment_length, body.density
    phi, phi_t, phi_tt = torch.stack([kappa, kappa_t, kappa_tt]) @ antiderivative
    cos, sin = torch.cos(phi), torch.sin(phi)
    phi_t2 = phi_t * phi_t
    integrands = [cos, sin, -phi_t * sin, phi_t * cos]
    integrands += [-phi_tt * sin - phi_t2 * cos, phi_tt * cos - phi_t2 * sin]
    rx, ry, drx, dry, ddrx, ddry = torch.stack(integrands) @ antiderivative

    inertia = rho * h * (rx * rx + ry * ry).sum(-1)
    inertia_rate = 2 * rho * h * (rx * drx + ry * dry).sum(-1)
    # d/dt of the deformation's angular momentum ρ∫ r × ṙ ds is ρ∫ r × r̈ ds.
    deformation = rho * h * (rx * ddry - ry * ddrx).sum(-1)

    # u = V_body + θ̄' ẑ × r + ṙ, projected on t̂ and n̂.
    forward = torch.stack([cos, sin, rx * sin - ry * cos, drx * cos + dry * sin], dim=-2)
    transverse = torch.stack([-sin, cos, rx * cos + ry * sin, dry * cos - drx * sin], dim=-2)
    linear = torch.full_like(inertia, body.gravity * h / body.length)
    return ShapeTerms(
        coeff=torch.cat([forward, transverse], dim=-1),
        load_scale=torch.stack([linear, linear, rho * body.gravity * h / inertia], dim=-1),
        spin_damping=inertia_rate / inertia,
        deformation_torque=deformation / inertia,
    )


def _body_velocity(state: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(cos θ̄, sin θ̄, [V_body, θ̄', 1]) from the state (x̄, ȳ, θ̄, ẋ̄, ẏ̄, θ̄')."""
    cos, sin = torch.cos(state[:, 2]), torch.sin(state[:, 2])
    vx, vy, omega = state[:, 3], state[:, 4], state[:, 5]
    v = torch.stack([cos * vx + sin * vy, cos * vy - sin * vx, omega, torch.ones_like(omega)], -1)
    return cos, sin, v


def com_acceleration(
    state: torch.Tensor, terms: ShapeTerms, k: int, friction: FrictionParams
) -> tuple[torch.Tensor, torch.Tensor]:
    """d/dt (x̄, ȳ, θ̄, ẋ̄, ẏ̄, θ̄') from Eq. 8 integrated over the body, at stage time k.

    ρL X̄'' = ∫ f_fric ds (as ∫f_int = 0); d/dt[I θ̄' + ρ∫ r×ṙ ds] = ∫ r × f_fric ds (as
    ∫ r × f_int = 0), i.e. θ̄'' = (τ − İ θ̄' − ρ∫ r×r̈ ds) / I. Also returns the local
    velocities u [B, 2N], for the stability check.
    """
    cos, sin, v = _body_velocity(state)
    coeff = terms.coeff[k]
    u = (coeff * v.unsqueeze(-1)).sum(-2)
    g = friction_density(u.unflatten(-1, (2, -1)), friction).flatten(-2)
    load = (g.unsqueeze(-2) * coeff[:, :3]).sum(-1) * terms.load_scale[k]
    alpha = load[:, 2] - terms.spin_damping[k] * v[:, 2] - terms.deformation_torque[k]
    accel_x = cos * load[:, 0] - sin * load[:, 1]
    accel_y = sin * load[:, 0] + cos * load[:, 1]
    deriv = torch.stack([state[:, 3], state[:, 4], state[:, 5], accel_x, accel_y, alpha], -1)
    return deriv, u
