"""The pneumatic soft snake robot on top of the serpentine model (paper Sec. III-A/B, III-C).

Four air paths carry sinusoidal pressures 90° apart (Eq. 9) plus biases set by the action
(Eqs. 10-11). Six bending actuators of four chambers make twelve sections along the body;
each section has a left and a right chamber, each on one air path (the wiring table, named in
``params.WIRINGS``: per actuator by default), and bends with κ = K_b Δp, Δp = p_left − p_right
(Eq. 6).

Spread of Δp over a section: a chamber holds one pressure, so Δp — and κ — is uniform over
its section and jumps at section boundaries; each section is resolved by
``segments_per_section`` segments of the serpentine chain. Units: kPa, m, s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from ber_torchrl.envs.physics.integrate import SerpentineTrajectory, simulate
from ber_torchrl.envs.physics.params import PneumaticParams


def wiring_matrix(
    params: PneumaticParams,
    dtype: torch.dtype = torch.float32,
    device: torch.device | str = "cpu",
) -> torch.Tensor:
    """W [sections, 4] with Δp = W p: +1 on the left chamber's path, −1 on the right's."""
    w = torch.zeros(len(params.wiring), 4, dtype=dtype, device="cpu")
    for k, (left, right) in enumerate(params.wiring):
        w[k, left - 1] += 1.0
        w[k, right - 1] -= 1.0
    return w.to(device)


def path_biases(b_a: torch.Tensor) -> torch.Tensor:
    """Eq. 11: (b_{a,1}, b_{a,2}) [..., 2] → (b_1, b_2, b_3, b_4) [..., 4].

    b_1 = max(0, b_{a,1}), b_3 = −min(0, b_{a,1}); b_2 = max(0, b_{a,2}), b_4 = −min(0, b_{a,2}).
    """
    pos, neg = b_a.clamp(min=0.0), -b_a.clamp(max=0.0)
    return torch.stack([pos[..., 0], pos[..., 1], neg[..., 0], neg[..., 1]], dim=-1)


def path_pressures(
    t_r: torch.Tensor,
    c: torch.Tensor,
    bias: torch.Tensor,
    bias_pre: torch.Tensor,
    params: PneumaticParams,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Eq. 9: p_i = p_m sin(c 2π t_r/T + (i−1)π/2) + b_{i,pre} + (b_i − b_{i,pre}) t_r/T.

    ``t_r`` [..., 1] relative time in the period, ``c`` [..., 1], biases [..., 4]. Returns
    p, ∂p/∂t and ∂²p/∂t², each [..., 4] (kPa, kPa/s, kPa/s²).
    """
    omega = 2 * math.pi / params.period
    phase = c * omega * t_r + torch.arange(4, dtype=bias.dtype, device=bias.device) * (math.pi / 2)
    sin, cos = torch.sin(phase), torch.cos(phase)
    ramp = (bias - bias_pre) / params.period
    pressure = params.p_m * sin + bias_pre + ramp * t_r
    rate = params.p_m * c * omega * cos + ramp
    return pressure, rate, -params.p_m * omega**2 * sin


def section_curvature(pressures: torch.Tensor, params: PneumaticParams) -> torch.Tensor:
    """Eq. 6: κ_k = K_b (p_left,k − p_right,k), per section [..., sections], in 1/m."""
    return params.k_b * pressures @ wiring_matrix(params, pressures.dtype, pressures.device).T


@dataclass
class PeriodCurvature:
    """κ(s, t_r) over one actuation period, a :class:`body.CurvatureField`.

    ``b_a``, ``b_a_pre`` [B, 2] in kPa (this period's and the previous period's action
    biases), ``c`` [B] ∈ {−1, 1}. Each section's κ is repeated over its segments (uniform
    spread). Time derivatives are analytic (Eq. 9 is a sine plus a ramp).
    """

    b_a: torch.Tensor
    b_a_pre: torch.Tensor
    c: torch.Tensor
    params: PneumaticParams

    def rates(
        self, s: torch.Tensor, t: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        bias, bias_pre = path_biases(self.b_a), path_biases(self.b_a_pre)
        c = self.c.reshape(-1, 1).to(bias.dtype)
        m = self.params.segments_per_section
        return tuple(  # type: ignore[return-value]
            section_curvature(p, self.params).repeat_interleave(m, dim=-1)
            for p in path_pressures(t, c, bias, bias_pre, self.params)
        )

    def __call__(self, s: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        return self.rates(s, t)[0]


def simulate_period(
    b_a: torch.Tensor,
    b_a_pre: torch.Tensor,
    c: torch.Tensor,
    pose: torch.Tensor,
    velocity: torch.Tensor,
    dt: float,
    params: PneumaticParams,
    compile: bool = False,
) -> SerpentineTrajectory:
    """One actuation period of B robots from ``pose``/``velocity`` [B, 3] (dtype of ``pose``);
    biases in kPa as in :class:`PeriodCurvature`."""
    return simulate(
        PeriodCurvature(b_a, b_a_pre, c, params),
        params.period,
        dt,
        body=params.body,
        friction=params.friction,
        pose=pose,
        velocity=velocity,
        batch_size=pose.shape[0],
        dtype=pose.dtype,
        compile=compile,
    )


def static_curvature(batch_size: int, params: PneumaticParams, dtype: torch.dtype) -> torch.Tensor:
    """κ at t_r = 0 with zero biases — the start shape of every episode ([B, N])."""
    zeros = torch.zeros(batch_size, 2, dtype=dtype)
    field = PeriodCurvature(zeros, zeros, torch.ones(batch_size, dtype=dtype), params)
    return field(params.body.arc_length(dtype), torch.zeros(1, 1, 1, dtype=dtype))[0]
