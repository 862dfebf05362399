"""snake_numpy.outcome, the CPU step's reward and relative target, is the torch one bit for bit."""

import math

import pytest
import torch

from ber_torchrl.envs import snake_numpy
from ber_torchrl.envs.snake import SoftSnakeEnv


def _states(n: int, dtype: torch.dtype, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Random s_{t+1} [n, 8] and goals [n, 2]: headings over several turns, a quarter of the
    rows within ε of their goal and a quarter started within ε of it (ΔL_0 floored)."""
    g = torch.Generator().manual_seed(seed)
    state = (torch.rand(n, 8, generator=g, dtype=torch.float64) * 2 - 1).to(dtype)
    state[:, 2] *= 4 * math.pi
    goal = (torch.rand(n, 2, generator=g, dtype=torch.float64) * 2 - 1).to(dtype)
    near = torch.rand(n, 2, generator=g, dtype=torch.float64).to(dtype) * 0.02
    quarter = n // 4
    state[:quarter, :2] = goal[:quarter] + near[:quarter]
    state[quarter : 2 * quarter, 6:] = goal[quarter : 2 * quarter] - near[quarter : 2 * quarter]
    state[-1, :2] = goal[-1]  # ΔL = 0: θ_g = atan2(0, 0)
    return state, goal


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("n", [1, 10, 256])
def test_outcome_is_the_torch_outcome_bit_for_bit(n, dtype):
    env = SoftSnakeEnv(dtype=dtype)
    weights = (env.w_1, env.w_2, env.success_reward, env.success_radius)
    for seed in range(20 if n > 1 else 200):
        state, goal = _states(n, dtype, seed)
        expected = env._outcome(state, goal)
        found = snake_numpy.outcome(state.numpy(), goal.numpy(), *weights)
        for want, got in zip(expected, found, strict=True):
            got = torch.from_numpy(got)
            assert got.dtype == want.dtype and torch.equal(got, want)
            if want.is_floating_point():  # −0 and +0 apart too
                assert torch.equal(got.signbit(), want.signbit())
