"""A test-only curvature field given by samples (the oracle comparisons use it)."""

from __future__ import annotations

import torch

from ber_torchrl.envs.physics.body import CurvatureFn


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
