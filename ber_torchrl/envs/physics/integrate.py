"""Time stepping of the COM dynamics (Eq. 8): classical RK4 at a fixed step, and the check
that the step lies inside RK4's stability region for the friction relaxation.

The shape is precomputed for every stage time of the whole run at once (vectorised over
time, bodies and segments); a step size outside the stability region is detected after the
run (:func:`_check_stability`).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass

import torch

from ber_torchrl.envs.physics.body import (
    BodyParams,
    CurvatureFn,
    antiderivative_matrix,
    body_points,
)
from ber_torchrl.envs.physics.checks import require_positive
from ber_torchrl.envs.physics.dynamics import (
    ShapeTerms,
    com_acceleration,
    shape_terms,
    with_time_derivatives,
)
from ber_torchrl.envs.physics.friction import FrictionParams, friction_jacobian

#: Largest excess amplification of perturbations that RK4 may add over a run of steps.
MAX_EXCESS_GROWTH = 2.0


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
    d = friction_jacobian(u.unflatten(-1, (2, n)), friction)  # ∂g_k/∂u_l [M, 2, 2, N]
    c_f, c_n = coeff[:, :3, :n], coeff[:, :3, n:]
    left = torch.cat(
        [
            c_f * d[:, 0, 0].unsqueeze(1) + c_n * d[:, 1, 0].unsqueeze(1),
            c_f * d[:, 0, 1].unsqueeze(1) + c_n * d[:, 1, 1].unsqueeze(1),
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
    terms = ShapeTerms(coeff, load_scale, spin_damping, deformation_torque)
    k1, u = com_acceleration(state, terms, 0, friction)
    k2 = com_acceleration(state + 0.5 * dt * k1, terms, 1, friction)[0]
    k3 = com_acceleration(state + 0.5 * dt * k2, terms, 1, friction)[0]
    k4 = com_acceleration(state + dt * k3, terms, 2, friction)[0]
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
    derivatives come from forward-mode autodiff). ``pose`` [B, 3] = (x̄, ȳ, θ̄) and
    ``velocity`` [B, 3] default to zero; the state lives on ``pose``'s device (else
    ``velocity``'s, else the CPU).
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
    require_positive(duration=duration, dt=dt, batch_size=batch_size)
    n_steps = round(duration / dt)
    if n_steps < 1 or abs(n_steps * dt - duration) > 1e-9 * max(duration, 1.0):
        raise ValueError(f"duration / dt must be a positive integer, got {duration} / {dt}")
    save_every = n_steps if save_every is None else save_every
    if save_every < 1 or n_steps % save_every:
        raise ValueError(f"save_every must divide the {n_steps} steps, got {save_every}")

    given = pose if pose is not None else velocity
    device = given.device if given is not None else torch.device("cpu")
    state = torch.zeros(batch_size, 6, dtype=dtype, device=device)
    if pose is not None:
        state[:, :3] = pose.to(dtype)
    if velocity is not None:
        state[:, 3:] = velocity.to(dtype)
    s = body.arc_length(dtype, device)
    stage_times = t0 + 0.5 * dt * torch.arange(2 * n_steps + 1, dtype=dtype, device=device)
    stage_times = stage_times.view(-1, 1, 1)
    kappa, kappa_t, kappa_tt = (
        k.expand(-1, batch_size, -1) for k in with_time_derivatives(curvature, s, stage_times)
    )
    antiderivative = antiderivative_matrix(body.n_segments, body.segment_length, dtype, s.device)
    terms_fn = _compiled(shape_terms) if compile else shape_terms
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
    # Eager even with ``compile``: one batched call, through forward-mode autodiff.
    jacobians = _friction_jacobian(
        torch.cat(local_velocity),
        terms.coeff[starts].flatten(0, 1),
        terms.load_scale[starts].flatten(0, 1),
        terms.spin_damping[starts].flatten(),
        friction,
    )
    _check_stability(jacobians, dt, batch_size)

    states = torch.stack(saved)
    save_idx = torch.arange(0, 2 * n_steps + 1, 2 * save_every, device=device)
    shape = body_points(states[..., :2], states[..., 2], kappa[save_idx], body.segment_length)
    return SerpentineTrajectory(
        times=stage_times[save_idx].view(-1),
        pose=states[..., :3],
        velocity=states[..., 3:],
        shape=shape,
    )
