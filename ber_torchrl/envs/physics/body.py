"""The body of Hu et al. (2009), paper Sec. III-A, Eqs. 3-5: an inextensible planar curve
of length L and linear density ρ whose curvature κ(s, t) is prescribed (s is arc length
from the tail); its shape follows from κ and the COM pose (X̄, θ̄) through the mean-zero
antiderivative I_0.

Discretisation: a chain of N rigid segments of length h = L/N; segment j carries mass ρh at
its midpoint s_j = (j + 1/2)h and has tangent angle θ(s_j), so the chain is exactly
inextensible and its node polyline is the drawn body (:func:`body_polyline`). I_0 is the
cumulative midpoint rule h(Σ_{i<j} f_i + f_j/2) minus its mean over j (one N × N matrix),
exact for a curvature that is constant over each segment; body integrals ∫·ds are sums over
the segments times h.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import torch

from ber_torchrl.envs.physics.checks import require_positive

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


@dataclass(frozen=True)
class BodyParams:
    """The body: length L (m), linear density ρ (kg/m), gravity g (m/s²), N segments."""

    length: float = 0.5
    density: float = 1.08
    gravity: float = 9.81
    n_segments: int = 48

    def __post_init__(self) -> None:
        require_positive(
            length=self.length,
            density=self.density,
            gravity=self.gravity,
            n_segments=self.n_segments,
        )

    @property
    def segment_length(self) -> float:
        return self.length / self.n_segments

    def arc_length(
        self, dtype: torch.dtype = torch.float32, device: torch.device | str = "cpu"
    ) -> torch.Tensor:
        """Segment midpoints s_j = (j + 1/2) h, measured from the tail."""
        h = self.segment_length
        return (torch.arange(self.n_segments, dtype=dtype, device=device) + 0.5) * h


def mean_zero_antiderivative(f: torch.Tensor, h: float) -> torch.Tensor:
    """I_0[f](s) = ∫_0^s f ds' − (1/L)∫_0^L ∫_0^s f ds' ds, along the last dim (Eq. 4's I_0).

    Cumulative midpoint rule at the segment midpoints, h(Σ_{i<j} f_i + f_j/2), minus its mean,
    applied as one N × N matrix (a matmul is much faster than cumsum on short rows).
    """
    return f @ antiderivative_matrix(f.shape[-1], h, f.dtype, f.device)


@functools.lru_cache(maxsize=16)
def antiderivative_matrix(
    n: int, h: float, dtype: torch.dtype, device: torch.device
) -> torch.Tensor:
    """Mᵀ with (I_0 f)_j = Σ_i M_ji f_i: h·(lower triangle, 1/2 on the diagonal), mean-free;
    made in float64 on the CPU, then cast and moved: the same operator on every device."""
    cpu64 = {"dtype": torch.float64, "device": "cpu"}
    lower = torch.tril(torch.ones(n, n, **cpu64)) - 0.5 * torch.eye(n, **cpu64)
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
