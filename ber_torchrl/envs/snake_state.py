"""The snake's raw state, named: the COM's pose and velocity, and the episode's start COM.

``[x̄, ȳ, θ̄, dx̄/dt, dȳ/dt, dθ̄/dt, x̄_0, ȳ_0]`` (m, rad, per second): the first six are what
the simulator integrates (Eq. 8 for the COM, one period at a time); the start COM fixes ΔL_0
of the reward (Eq. 13). Build states with :func:`make_state` and read them with the
accessors, so that no other module slices the vector by index.
"""

from __future__ import annotations

import torch

STATE_DIM = 8
MOTION_DIM = 6  # pose and velocity: what the simulator moves


def make_state(motion: torch.Tensor, start_com: torch.Tensor | None = None) -> torch.Tensor:
    """The raw state from ``motion`` (pose and velocity ``[..., 6]``, or a pose ``[..., 3]``
    at rest, or a COM ``[..., 2]``) and ``start_com`` (default: the COM of ``motion``)."""
    if motion.shape[-1] < MOTION_DIM:
        missing = motion.new_zeros(*motion.shape[:-1], MOTION_DIM - motion.shape[-1])
        motion = torch.cat([motion, missing], dim=-1)
    start_com = com(motion) if start_com is None else start_com.to(motion.dtype)
    return torch.cat([motion[..., :MOTION_DIM], start_com], dim=-1)


def com(state: torch.Tensor) -> torch.Tensor:
    """(x̄, ȳ) ``[..., 2]``: the achieved goal."""
    return state[..., 0:2]


def heading(state: torch.Tensor) -> torch.Tensor:
    """θ̄ ``[...]``."""
    return state[..., 2]


def pose(state: torch.Tensor) -> torch.Tensor:
    """(x̄, ȳ, θ̄) ``[..., 3]``."""
    return state[..., 0:3]


def motion(state: torch.Tensor) -> torch.Tensor:
    """Pose and velocity ``[..., 6]``, what the simulator takes and returns."""
    return state[..., 0:MOTION_DIM]


def start_com(state: torch.Tensor) -> torch.Tensor:
    """(x̄_0, ȳ_0) ``[..., 2]``: where the episode began."""
    return state[..., MOTION_DIM:STATE_DIM]


def with_com(state: torch.Tensor, new_com: torch.Tensor) -> torch.Tensor:
    """``state`` with its COM replaced (a relabelled achieved goal)."""
    return torch.cat([new_com.to(state.dtype), state[..., 2:]], dim=-1)


def time_reversed(state: torch.Tensor) -> torch.Tensor:
    """The state seen running backwards: the COM's velocity (ẋ̄, ẏ̄, θ̄') negated, the pose and
    the start kept. Eq. 12's state holds no velocity (⊙ drops it), so that only the re-step
    (K, the twin filter) reads it."""
    pose_and_velocity = motion(state)
    return make_state(torch.cat([pose(state), -pose_and_velocity[..., 3:]], -1), start_com(state))
