"""Anisotropic Coulomb friction, paper Eq. 7: the only external force on the body, and its
derivative in the local velocities (for the stability check), from the one definition."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from ber_torchrl.envs.physics.checks import require_positive


@dataclass(frozen=True)
class FrictionParams:
    """Coulomb coefficients of Eq. 7 and the regularisation speed v_reg (m/s).

    ``v_reg`` smooths both singularities of Eq. 7: the velocity direction is
    û = u / sqrt(|u|² + v_reg²) and the Heaviside of the tangential speed u_f is
    H(u_f) = (1 + u_f / sqrt(u_f² + v_reg²)) / 2. Body points move at ~0.1-1 m/s, so the
    default 5 mm/s only touches points that are momentarily at rest.
    """

    mu_f: float = 0.2
    mu_b: float = 0.2
    mu_t: float = 0.3
    v_reg: float = 5e-3

    def __post_init__(self) -> None:
        require_positive(mu_f=self.mu_f, mu_b=self.mu_b, mu_t=self.mu_t, v_reg=self.v_reg)


def friction_density(u: torch.Tensor, friction: FrictionParams) -> torch.Tensor:
    """f_fric / (ρg) of Eq. 7 in the local frame; ``u`` [..., 2, N] = (u·f̂, u·t̂) per segment.

    f = −(μ_l (û·f̂) f̂ + μ_t (û·t̂) t̂), μ_l = μ_f H(û·f̂) + μ_b (1 − H(û·f̂)), with û and H
    regularised by ``friction.v_reg`` (see :class:`FrictionParams`). Returns [..., 2, N].
    """
    v2 = friction.v_reg**2
    inv_speed = torch.rsqrt((u * u).sum(-2, keepdim=True) + v2)
    mu = torch.tensor([[friction.mu_f], [friction.mu_t]], dtype=u.dtype, device=u.device)
    if friction.mu_f != friction.mu_b:
        u_f = u[..., :1, :]
        heaviside = 0.5 * (1.0 + u_f * torch.rsqrt(u_f * u_f + v2))
        mu_l = friction.mu_b + (friction.mu_f - friction.mu_b) * heaviside
        mu = torch.cat([mu_l, torch.full_like(mu_l, friction.mu_t)], dim=-2)
    return -(mu * u) * inv_speed


def friction_jacobian(u: torch.Tensor, friction: FrictionParams) -> torch.Tensor:
    """∂g_k/∂u_l [..., 2, 2, N] (k, l ∈ {forward, transverse}) of g = :func:`friction_density`
    at ``u`` [..., 2, N], by forward-mode autodiff of it (segments are independent, so one
    tangent per local direction gives every segment's column at once)."""

    def column(direction: int) -> torch.Tensor:
        tangent = torch.zeros_like(u)
        tangent[..., direction, :] = 1.0
        return torch.func.jvp(lambda x: friction_density(x, friction), (u,), (tangent,))[1]

    return torch.stack([column(0), column(1)], dim=-2)
