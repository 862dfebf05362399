"""Serpentine locomotion of an inextensible planar body (Hu et al. 2009; paper Sec. III-A).

The body is a curve of length L and linear density ρ whose curvature κ(s, t) is prescribed
(s is arc length from the tail). Its shape follows from κ and the COM pose (X̄, θ̄) through
the mean-zero antiderivative I_0 (Eqs. 3-5); anisotropic Coulomb friction (Eq. 7) is the only
external force, and Newton's law (Eq. 8) integrated over the body — internal forces drop out
because ∫f_int ds = 0 and ∫(X − X̄) × f_int ds = 0 — leaves six ODEs for the COM pose and its
velocity.

Discretisation (used throughout):

* the body is a chain of N rigid segments of length h = L/N; segment j carries mass ρh at its
  midpoint s_j = (j + 1/2)h and has tangent angle θ(s_j), so the chain is exactly
  inextensible and its node polyline is the drawn body (:func:`body_polyline`);
* I_0 is the cumulative midpoint rule h(Σ_{i<j} f_i + f_j/2) minus its mean over j (one
  N × N matrix), exact for a curvature that is constant over each segment;
* body integrals ∫·ds are sums over the segments times h;
* κ̇ and κ̈ come from the field's own ``rates`` (:class:`CurvatureField`, analytic for the
  pneumatic robot) or from forward-mode autodiff of a plain callable, so the shape-change
  terms of the rotation equation are exact for the prescribed field;
* time stepping is classical RK4 at a fixed step, with the shape precomputed for every stage
  time of the whole run at once (vectorised over time, bodies and segments); a step size
  outside RK4's stability region for the friction relaxation is detected after the run
  (:func:`_check_stability`).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import torch

#: Largest excess amplification of perturbations that RK4 may add over a run of steps.
MAX_EXCESS_GROWTH = 2.0

#: κ(s, t): s of shape [N], t of shape [T, 1, 1]; returns κ broadcastable to [T, B, N] (1/m).
CurvatureFn = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]


@runtime_checkable
class CurvatureField(Protocol):
    """A curvature field that knows its own time derivatives (faster than autodiff)."""

    def __call__(self, s: torch.Tensor, t: torch.Tensor) -> torch.Tensor: ...

    def rates(
        self, s: torch.Tensor, t: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """κ, ∂κ/∂t, ∂²κ/∂t², each broadcastable to [T, B, N]."""


def _require_positive(**params: float) -> None:
    for name, value in params.items():
        if not value > 0:
            raise ValueError(f"{name} must be positive, got {value}")


@dataclass(frozen=True)
class BodyParams:
    """The body: length L (m), linear density ρ (kg/m), gravity g (m/s²), N segments."""

    length: float = 0.5
    density: float = 1.08
    gravity: float = 9.81
    n_segments: int = 48

    def __post_init__(self) -> None:
        _require_positive(
            length=self.length,
            density=self.density,
            gravity=self.gravity,
            n_segments=self.n_segments,
        )

    @property
    def segment_length(self) -> float:
        return self.length / self.n_segments

    def arc_length(self, dtype: torch.dtype = torch.float32) -> torch.Tensor:
        """Segment midpoints s_j = (j + 1/2) h, measured from the tail."""
        h = self.segment_length
        return (torch.arange(self.n_segments, dtype=dtype) + 0.5) * h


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
        _require_positive(mu_f=self.mu_f, mu_b=self.mu_b, mu_t=self.mu_t, v_reg=self.v_reg)


@dataclass
class SerpentineTrajectory:
    """Output of :func:`simulate`, at the saved times.

    ``pose``: [T, B, 3] (x̄, ȳ, θ̄); ``velocity``: [T, B, 3] (ẋ̄, ẏ̄, θ̄̇);
    ``shape``: [T, B, N, 2] segment midpoints in the world frame; ``times``: [T].
    """

    times: torch.Tensor
    pose: torch.Tensor
    velocity: torch.Tensor
    shape: torch.Tensor


def mean_zero_antiderivative(f: torch.Tensor, h: float) -> torch.Tensor:
    """I_0[f](s) = ∫_0^s f ds' − (1/L)∫_0^L ∫_0^s f ds' ds, along the last dim (Eq. 4's I_0).

    Cumulative midpoint rule at the segment midpoints, h(Σ_{i<j} f_i + f_j/2), minus its mean,
    applied as one N × N matrix (a matmul is much faster than cumsum on short rows).
    """
    return f @ _antiderivative_matrix(f.shape[-1], h, f.dtype, f.device)


@functools.lru_cache(maxsize=16)
def _antiderivative_matrix(
    n: int, h: float, dtype: torch.dtype, device: torch.device
) -> torch.Tensor:
    """Mᵀ with (I_0 f)_j = Σ_i M_ji f_i: h·(lower triangle, 1/2 on the diagonal), mean-free."""
    lower = torch.tril(torch.ones(n, n, dtype=torch.float64)) - 0.5 * torch.eye(
        n, dtype=torch.float64
    )
    operator = h * (lower - lower.mean(dim=0, keepdim=True))
    return operator.T.contiguous().to(dtype=dtype, device=device)


def tangent_angle(theta_bar: torch.Tensor, kappa: torch.Tensor, h: float) -> torch.Tensor:
    """θ(s, t) = θ̄(t) + I_0[κ](s, t) (Eq. 5); ``theta_bar`` [...], ``kappa`` [..., N]."""
    return theta_bar.unsqueeze(-1) + mean_zero_antiderivative(kappa, h)


def body_points(
    com: torch.Tensor, theta_bar: torch.Tensor, kappa: torch.Tensor, h: float
) -> torch.Tensor:
    """X(s, t) = X̄(t) + I_0[X_s](s, t), X_s = (cos θ, sin θ) (Eq. 4), at segment midpoints.

    ``com`` [..., 2], ``theta_bar`` [...], ``kappa`` [..., N] → [..., N, 2].
    """
    theta = tangent_angle(theta_bar, kappa, h)
    offset = torch.stack(
        [
            mean_zero_antiderivative(torch.cos(theta), h),
            mean_zero_antiderivative(torch.sin(theta), h),
        ],
        dim=-1,
    )
    return com.unsqueeze(-2) + offset


def body_polyline(
    com: torch.Tensor, theta_bar: torch.Tensor, kappa: torch.Tensor, h: float
) -> torch.Tensor:
    """The N + 1 nodes of the segment chain, tail first ([..., N + 1, 2]); |ΔX| = h exactly."""
    theta = tangent_angle(theta_bar, kappa, h)
    tangent = torch.stack([torch.cos(theta), torch.sin(theta)], dim=-1)
    mid = body_points(com, theta_bar, kappa, h)
    tail = mid[..., :1, :] - 0.5 * h * tangent[..., :1, :]
    return torch.cat([tail, tail + h * torch.cumsum(tangent, dim=-2)], dim=-2)


def friction_density(u: torch.Tensor, friction: FrictionParams) -> torch.Tensor:
    """f_fric / (ρg) of Eq. 7 in the local frame; ``u`` [..., 2, N] = (u·f̂, u·t̂) per segment.

    f = −(μ_l (û·f̂) f̂ + μ_t (û·t̂) t̂), μ_l = μ_f H(û·f̂) + μ_b (1 − H(û·f̂)), with û and H
    regularised by ``friction.v_reg`` (see :class:`FrictionParams`). Returns [..., 2, N].
    """
    v2 = friction.v_reg**2
    inv_speed = torch.rsqrt((u * u).sum(-2, keepdim=True) + v2)
    mu = torch.tensor([[friction.mu_f], [friction.mu_t]], dtype=u.dtype)
    if friction.mu_f != friction.mu_b:
        u_f = u[..., :1, :]
        heaviside = 0.5 * (1.0 + u_f * torch.rsqrt(u_f * u_f + v2))
        mu_l = friction.mu_b + (friction.mu_f - friction.mu_b) * heaviside
        mu = torch.cat([mu_l, torch.full_like(mu_l, friction.mu_t)], dim=-2)
    return -(mu * u) * inv_speed


def _with_time_derivatives(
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
class _ShapeTerms:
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


def _shape_terms(
    kappa: torch.Tensor,
    kappa_t: torch.Tensor,
    kappa_tt: torch.Tensor,
    body: BodyParams,
    antiderivative: torch.Tensor,
) -> _ShapeTerms:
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
    return _ShapeTerms(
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


def _com_acceleration(
    state: torch.Tensor, terms: _ShapeTerms, k: int, friction: FrictionParams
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


def _friction_jacobian(
    u: torch.Tensor,
    coeff: torch.Tensor,
    load_scale: torch.Tensor,
    spin_damping: torch.Tensor,
    friction: FrictionParams,
) -> torch.Tensor:
    """∂(V̇_body, θ̈)/∂(V_body, θ̄') [M, 3, 3] of the friction and spin terms, for the
    stability check (the stiff part of the dynamics; frame rotation is neglected).
    ``u`` [M, 2N], ``coeff`` [M, 4, 2N], ``load_scale`` [M, 3], ``spin_damping`` [M]."""
    n = u.shape[-1] // 2
    u_f, u_n = u[:, :n], u[:, n:]
    v2 = friction.v_reg**2
    inv = torch.rsqrt(u_f * u_f + u_n * u_n + v2)
    inv3 = inv**3
    heaviside = 0.5 * (1.0 + u_f * torch.rsqrt(u_f * u_f + v2))
    mu_l = friction.mu_b + (friction.mu_f - friction.mu_b) * heaviside
    dh = 0.5 * v2 * torch.rsqrt(u_f * u_f + v2) ** 3
    d_ff = -mu_l * inv + mu_l * u_f * u_f * inv3 - (friction.mu_f - friction.mu_b) * dh * u_f * inv
    d_fn = mu_l * u_f * u_n * inv3
    d_nf = friction.mu_t * u_n * u_f * inv3
    d_nn = -friction.mu_t * inv + friction.mu_t * u_n * u_n * inv3
    c_f, c_n = coeff[:, :3, :n], coeff[:, :3, n:]
    left = torch.cat(
        [
            c_f * d_ff.unsqueeze(1) + c_n * d_nf.unsqueeze(1),
            c_f * d_fn.unsqueeze(1) + c_n * d_nn.unsqueeze(1),
        ],
        -1,
    )
    jac = torch.bmm(left, coeff[:, :3].transpose(1, 2)) * load_scale.unsqueeze(-1)
    jac[:, 2, 2] -= spin_damping
    return jac


def _rk4_step(
    state: torch.Tensor,
    coeff: torch.Tensor,
    load_scale: torch.Tensor,
    spin_damping: torch.Tensor,
    deformation_torque: torch.Tensor,
    dt: float,
    friction: FrictionParams,
) -> tuple[torch.Tensor, torch.Tensor]:
    """One classical RK4 step; the shape terms are given at the stage times t, t + dt/2,
    t + dt (leading index 0, 1, 2). Also returns the local velocities at the first stage."""
    terms = _ShapeTerms(coeff, load_scale, spin_damping, deformation_torque)
    k1, u = _com_acceleration(state, terms, 0, friction)
    k2 = _com_acceleration(state + 0.5 * dt * k1, terms, 1, friction)[0]
    k3 = _com_acceleration(state + 0.5 * dt * k2, terms, 1, friction)[0]
    k4 = _com_acceleration(state + dt * k3, terms, 2, friction)[0]
    return state + (dt / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4), u


@functools.cache
def _compiled(fn: Callable) -> Callable:
    return torch.compile(fn, dynamic=False)


def _check_stability(jacobians: torch.Tensor, dt: float, batch_size: int) -> None:
    """Raise when RK4 amplifies perturbations beyond the dynamics' own growth by more than
    ``MAX_EXCESS_GROWTH`` over any run of consecutive steps.

    Per step and body, from the frozen-coefficient eigenvalues λ of ``jacobians``
    [steps · B, 3, 3]: excess = max_λ |R(λ dt)| / max(1, |e^{λ dt}|), with
    R(z) = 1 + z + z²/2 + z³/6 + z⁴/24 the RK4 amplification factor. The log-excess is
    accumulated like a CUSUM (reset at zero), so an isolated step just outside the stability
    region — a body point passing through rest — is tolerated, a step size that is too
    large everywhere is not.
    """
    z = torch.linalg.eigvals(jacobians.double()) * dt
    amplification = (1 + z * (1 + z / 2 * (1 + z / 3 * (1 + z / 4)))).abs()
    allowed = torch.clamp(z.real.exp(), min=1.0)
    log_excess = (amplification / allowed).log().amax(-1).view(-1, batch_size)
    total = torch.cumsum(log_excess, dim=0)
    running_min = torch.cummin(torch.cat([torch.zeros_like(total[:1]), total]), dim=0).values
    worst = float((total - running_min[1:]).max())
    if worst > math.log(MAX_EXCESS_GROWTH):
        raise FloatingPointError(
            f"dt = {dt} s is too large for stability: RK4 amplified perturbations "
            f"{math.exp(worst):.3g}x beyond the dynamics (limit {MAX_EXCESS_GROWTH}x); reduce dt"
        )


def simulate(
    curvature: CurvatureFn,
    duration: float,
    dt: float,
    body: BodyParams | None = None,
    friction: FrictionParams | None = None,
    pose: torch.Tensor | None = None,
    velocity: torch.Tensor | None = None,
    batch_size: int = 1,
    t0: float = 0.0,
    save_every: int | None = None,
    dtype: torch.dtype = torch.float32,
    compile: bool = False,
) -> SerpentineTrajectory:
    """Integrate the COM dynamics for ``duration`` seconds under the curvature field κ(s, t).

    ``curvature(s, t)`` gets s [N] (segment midpoints) and t [T, 1, 1] and returns κ (1/m)
    broadcastable to [T, B, N]; it must be written in differentiable torch ops (its time
    derivatives come from forward-mode autodiff). Use :func:`sampled_curvature` for a field
    given as samples. ``pose`` [B, 3] = (x̄, ȳ, θ̄) and ``velocity`` [B, 3] default to zero.
    ``duration / dt`` must be an integer; the state is saved every ``save_every`` steps
    (default: only the start and the end).

    ``compile=True`` runs the shape precomputation and the RK4 step through
    ``torch.compile`` (about 3x faster on CPU once compiled; the first call per batch size
    and dtype compiles for ~10-20 s).

    Raises ``ValueError`` for non-positive parameters and ``FloatingPointError`` when ``dt``
    is outside the RK4 stability region of the friction relaxation at any step (see
    :func:`_check_stability`) or the state stops being finite.
    """
    body = body or BodyParams()
    friction = friction or FrictionParams()
    _require_positive(duration=duration, dt=dt, batch_size=batch_size)
    n_steps = round(duration / dt)
    if n_steps < 1 or abs(n_steps * dt - duration) > 1e-9 * max(duration, 1.0):
        raise ValueError(f"duration / dt must be a positive integer, got {duration} / {dt}")
    save_every = n_steps if save_every is None else save_every
    if save_every < 1 or n_steps % save_every:
        raise ValueError(f"save_every must divide the {n_steps} steps, got {save_every}")

    state = torch.zeros(batch_size, 6, dtype=dtype)
    if pose is not None:
        state[:, :3] = pose.to(dtype)
    if velocity is not None:
        state[:, 3:] = velocity.to(dtype)
    s = body.arc_length(dtype)
    stage_times = t0 + 0.5 * dt * torch.arange(2 * n_steps + 1, dtype=dtype).view(-1, 1, 1)
    kappa, kappa_t, kappa_tt = (
        k.expand(-1, batch_size, -1) for k in _with_time_derivatives(curvature, s, stage_times)
    )
    antiderivative = _antiderivative_matrix(body.n_segments, body.segment_length, dtype, s.device)
    terms_fn = _compiled(_shape_terms) if compile else _shape_terms
    terms = terms_fn(kappa, kappa_t, kappa_tt, body, antiderivative)

    step_fn = _compiled(_rk4_step) if compile else _rk4_step
    saved, local_velocity = [state], []
    for step in range(n_steps):
        window = slice(2 * step, 2 * step + 3)
        state, u = step_fn(
            state,
            terms.coeff[window],
            terms.load_scale[window],
            terms.spin_damping[window],
            terms.deformation_torque[window],
            dt,
            friction,
        )
        local_velocity.append(u)
        if (step + 1) % save_every == 0:
            saved.append(state)

    if not torch.isfinite(state).all():
        raise FloatingPointError("the simulated state is no longer finite; reduce dt")
    # One batched Jacobian over all steps (at each step's first stage) keeps the check cheap.
    starts = slice(0, 2 * n_steps, 2)
    jacobian_fn = _compiled(_friction_jacobian) if compile else _friction_jacobian
    jacobians = jacobian_fn(
        torch.cat(local_velocity),
        terms.coeff[starts].flatten(0, 1),
        terms.load_scale[starts].flatten(0, 1),
        terms.spin_damping[starts].flatten(),
        friction,
    )
    _check_stability(jacobians, dt, batch_size)

    states = torch.stack(saved)
    save_idx = torch.arange(0, 2 * n_steps + 1, 2 * save_every)
    shape = body_points(states[..., :2], states[..., 2], kappa[save_idx], body.segment_length)
    return SerpentineTrajectory(
        times=stage_times[save_idx].view(-1),
        pose=states[..., :3],
        velocity=states[..., 3:],
        shape=shape,
    )


def sampled_curvature(times: torch.Tensor, values: torch.Tensor) -> CurvatureFn:
    """A curvature field from samples: ``values`` [T_s, B or 1, N] at increasing ``times``.

    Between samples the field is the quintic Hermite interpolant of the values and of their
    first and second time derivatives, which are estimated by second-order finite
    differences (``torch.gradient``, one-sided at the ends). So κ, κ̇ and κ̈ — all three
    enter the dynamics — are continuous and second-order accurate in the sample spacing.
    The samples must be given at the segment midpoints of the body that is simulated.
    """
    if values.dim() != 3 or values.shape[0] != times.shape[0] or times.shape[0] < 3:
        raise ValueError("values must be [T_s, B, N] with T_s = len(times) >= 3")
    rate = torch.gradient(values, spacing=(times,), dim=0, edge_order=2)[0]
    accel = torch.gradient(rate, spacing=(times,), dim=0, edge_order=2)[0]

    def curvature(s: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        flat = t.reshape(-1)
        knots = times.to(flat.dtype)
        i = torch.searchsorted(knots, flat.detach(), right=True).sub(1).clamp(0, len(knots) - 2)
        gap = (knots[i + 1] - knots[i]).view(-1, 1, 1)
        x = (flat - knots[i]).view(-1, 1, 1) / gap
        x3 = x**3
        lo = 1 - x3 * (10 - 15 * x + 6 * x * x)
        lo_rate = x - x3 * (6 - 8 * x + 3 * x * x)
        lo_accel = 0.5 * x * x - x3 * (1.5 - 1.5 * x + 0.5 * x * x)
        hi_rate = -x3 * (4 - 7 * x + 3 * x * x)
        hi_accel = x3 * (0.5 - x + 0.5 * x * x)
        return (
            lo * values[i]
            + lo_rate * gap * rate[i]
            + lo_accel * gap**2 * accel[i]
            + (1 - lo) * values[i + 1]
            + hi_rate * gap * rate[i + 1]
            + hi_accel * gap**2 * accel[i + 1]
        )

    return curvature
