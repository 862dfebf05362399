"""The reward and relative target of a snake step (Eqs. 12-14) in numpy, for a step on the CPU.

At B = 1 a torch op costs a few microseconds whatever its size, and the ~30 of
:meth:`SoftSnakeEnv._outcome <ber_torchrl.envs.snake.SoftSnakeEnv._outcome>` cost more than
the period's kernel (issue 35); a numpy op on a few numbers costs a fraction of that. The
result is torch's bit for bit: each operation here is correctly rounded in IEEE arithmetic of
the state's dtype (±, ×, ÷, |·|, fmod, comparisons), with each Python constant rounded to that
dtype first, as torch rounds a scalar operand; the two that are not, atan2 and the 2-norm, are
torch's own calls on tensors of the shape and layout that ``_outcome`` gives them, so they run
torch's kernels. ``tests/envs/test_snake_numpy.py`` compares both on random states.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from ber_torchrl.envs.snake_state import com, heading, start_com


def _norm(delta: np.ndarray) -> np.ndarray:
    """|delta| [N, 1] by ``torch.linalg.vector_norm``, whose summation order is its own."""
    return torch.linalg.vector_norm(torch.from_numpy(delta), dim=-1, keepdim=True).numpy()


def _torch_remainder(a: np.ndarray, b: float) -> np.ndarray:
    """``torch.remainder(a, b)`` for b > 0: fmod, moved into [0, b) when negative."""
    mod = np.fmod(a, b)
    return np.where(mod < 0, mod + b, mod)


def outcome(
    next_state: np.ndarray,
    goal: np.ndarray,
    w_1: float,
    w_2: float,
    success_reward: float,
    success_radius: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The reward [N, 1], ΔL ≤ ε [N, 1] and (ΔX, ΔY, Δθ) [N, 3] at s_{t+1} [N, 8] for the
    goal [N, 2]: ``SoftSnakeEnv._outcome``'s operations, in its order."""
    x = next_state.dtype.type  # a constant in the state's dtype, as torch casts a scalar
    pi, radius = x(math.pi), x(success_radius)
    delta = goal - com(next_state)
    distance = _norm(delta)
    start_distance = np.maximum(_norm(goal - start_com(next_state)), radius)
    delta_t = torch.from_numpy(delta)
    theta_g = torch.atan2(delta_t[..., 1], delta_t[..., 0]).numpy()
    # wrap_angle(θ_g − θ̄) = π − remainder(π − (θ_g − θ̄), 2π)
    delta_theta = pi - _torch_remainder(pi - (theta_g - heading(next_state)), x(2 * math.pi))
    magnitude = np.abs(delta_theta)[:, None]
    bend = np.where(magnitude <= x(math.pi / 2), magnitude, pi - magnitude)  # deflection
    heading_error = x(2) * bend / pi
    reward = x(w_1) * distance / start_distance + x(w_2) * heading_error
    reached = distance <= radius
    reward = reward + x(success_reward) * reached.astype(reward.dtype)
    return reward, reached, np.concatenate([delta, delta_theta[:, None]], axis=-1)
