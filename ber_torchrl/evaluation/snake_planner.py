"""The ceiling of the snake task: model-predictive control with the simulator as its model.

A learner can at best match a controller that knows the physics exactly. :class:`GreedyPlanner`
is such a controller: at every period it simulates each action of a grid from the robot's true
state (COM pose, velocity and the last biases of Eq. 9), holds it for ``horizon`` periods, and
applies the first period of the best one. The cost is the distance left to the target plus
``heading_weight`` times the deflection Δθ_r of Eq. 14, so that the robot also faces the
target it approaches (the paper's reward, Eq. 13, weights the same two terms).
"""

from __future__ import annotations

import itertools

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from ber_torchrl.envs.physics.fused import PERIODS
from ber_torchrl.envs.snake import SoftSnakeEnv, deflection, relative_target, wave_direction
from ber_torchrl.envs.snake_state import STATE_DIM, com, make_state, motion, start_com


def action_grid(levels: tuple[float, ...]) -> torch.Tensor:
    """Every normalised action (b_{a,1}, b_{a,2}, c) with biases in ``levels`` ([K, 3])."""
    return torch.tensor(list(itertools.product(levels, levels, (1.0, -1.0))))


#: The bias levels searched by default: 5 × 5 pairs, each with both waves, 50 actions.
LEVELS = (-1.0, -0.5, 0.0, 0.5, 1.0)


class GreedyPlanner(TensorDictModuleBase):
    """A policy (``"action"`` from the snake env's raw keys) that searches ``action_grid(levels)``
    through ``env``'s own simulator (``env.physics``, ``env.dt``, ``env.params``), ``horizon``
    periods ahead, each period."""

    def __init__(
        self,
        env: SoftSnakeEnv,
        levels: tuple[float, ...] = LEVELS,
        horizon: int = 1,
        heading_weight: float = 0.05,
    ) -> None:
        super().__init__()
        if horizon < 1:
            raise ValueError(f"horizon must be >= 1, got {horizon}")
        self.in_keys = [env.state_key, env.history_key, env.goal_key]
        self.out_keys = ["action"]
        self.env = env
        self.candidates = action_grid(levels).to(env.dtype)
        self.horizon = horizon
        self.heading_weight = heading_weight

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        env, params = self.env, self.env.params
        state = tensordict[env.state_key].reshape(-1, STATE_DIM)
        goal = tensordict[env.goal_key].reshape(-1, 2)
        last_bias = tensordict[env.history_key].reshape(-1, 4)[:, :2]
        n, k = state.shape[0], self.candidates.shape[0]
        # Every (robot, candidate) pair as one batch of simulated robots.
        action = self.candidates.repeat(n, 1)
        moved = motion(state).repeat_interleave(k, 0)
        previous = last_bias.repeat_interleave(k, 0) * params.b_m
        bias, c = action[:, :2] * params.b_m, wave_direction(action)
        for _ in range(self.horizon):
            moved = PERIODS[env.physics](bias, previous, c, moved, env.dt, params)
            previous = bias
        predicted = make_state(moved, start_com(state).repeat_interleave(k, 0))
        target = goal.repeat_interleave(k, 0)
        distance = torch.linalg.vector_norm(target - com(predicted), dim=-1)
        bend = deflection(relative_target(predicted, target)[:, 2])
        cost = (distance + self.heading_weight * bend).reshape(n, k)
        best = self.candidates[cost.argmin(-1)]
        tensordict.set("action", best.reshape(*tensordict.batch_size, 3))
        return tensordict
