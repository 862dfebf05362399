"""Gymnasium registrations of the project's envs, for Stable-Baselines3 and other libraries.

Importing this module registers them::

    import gymnasium
    import ber_torchrl.envs.gym  # noqa: F401  (registers BitFlip-v0)

    env = gymnasium.make("BitFlip-v0", n_bits=8)

Each gymnasium env is a thin shell around an unbatched TorchRL env: ``reset`` and ``step``
call the TorchRL env's own ``_reset`` and ``_step`` (no second copy of the dynamics), and
``compute_reward`` calls its ``compute_reward``, so rewards, termination and truncation are
the TorchRL env's.

Observations follow the goal-env convention that SB3's ``HerReplayBuffer`` relies on: a
``Dict`` of ``observation`` (the raw state, *without* the goal, so that relabelling the
goal leaves nothing stale), ``achieved_goal`` and ``desired_goal``. The TorchRL env's own
``observation`` (s ⊙ g) is not exposed: a library builds its policy input from the three
entries (SB3's ``MultiInputPolicy`` concatenates them).
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
import torch
from gymnasium import spaces
from tensordict import TensorDict

from ber_torchrl.envs.bitflip import BitFlipEnv

BITFLIP_ID = "BitFlip-v0"


class BitFlipGymEnv(gymnasium.Env):
    """The n-bit flipping game as a gymnasium goal env (see :class:`BitFlipEnv`).

    Action ``Discrete(n)``: the bit to flip. Observation ``Dict`` of three
    ``MultiBinary(n)`` entries. Reward −1 until the goal is reached, 0 on the step that
    reaches it (then ``terminated``); ``truncated`` after ``max_steps`` (default n).
    ``info["is_success"]`` says whether the goal is reached (SB3 logs it).
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, n_bits: int = 8, max_steps: int | None = None) -> None:
        self.torchrl_env = BitFlipEnv(n_bits, max_steps=max_steps)
        self.n_bits = n_bits
        bits = spaces.MultiBinary(n_bits)
        self.observation_space = spaces.Dict(
            {"observation": bits, "achieved_goal": bits, "desired_goal": bits}
        )
        self.action_space = spaces.Discrete(n_bits)
        self._td = None  # the TorchRL env's current tensordict

    def _obs(self) -> dict[str, np.ndarray]:
        env, td = self.torchrl_env, self._td
        return {
            "observation": td[env.state_key].numpy().astype(np.int8),
            "achieved_goal": td[env.achieved_goal_key].numpy().astype(np.int8),
            "desired_goal": td[env.goal_key].numpy().astype(np.int8),
        }

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Draw start and goal from the TorchRL env's generator (reseeded when ``seed`` is given).

        ``options`` may give ``state`` and ``desired_goal`` (bit arrays) to start from.
        """
        super().reset(seed=seed)
        if seed is not None:
            self.torchrl_env.set_seed(seed)
        given = _given_start(self.torchrl_env, options) if options else None
        self._td = self.torchrl_env._reset(given)
        return self._obs(), {"is_success": False}

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        if self._td is None:
            raise RuntimeError("call reset() before step()")
        self._td["action"] = torch.as_tensor(int(action))
        self._td = self.torchrl_env._step(self._td)
        terminated = bool(self._td["terminated"])
        info = {"is_success": terminated}
        return self._obs(), float(self._td["reward"]), terminated, bool(self._td["truncated"]), info

    def compute_reward(
        self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any = None
    ) -> np.ndarray | float:
        """r(achieved, desired), vectorised over leading dimensions (SB3's HER passes batches).

        The bit flip's reward depends only on the next state, whose achieved goal is the
        state itself, so the TorchRL env's ``compute_reward`` is called with it alone.
        """
        achieved = torch.as_tensor(np.asarray(achieved_goal), dtype=torch.int64)
        desired = torch.as_tensor(np.asarray(desired_goal), dtype=torch.int64)
        reward = self.torchrl_env.compute_reward(None, None, achieved, desired)
        reward = reward.squeeze(-1).numpy().astype(np.float32)
        return float(reward) if reward.ndim == 0 else reward


def _given_start(env: BitFlipEnv, options: dict[str, Any]):
    """Reset input with a chosen start and/or goal, in the TorchRL env's keys."""
    given = TensorDict(batch_size=env.batch_size)
    for option, key in (("state", env.state_key), ("desired_goal", env.goal_key)):
        if option in options:
            given[key] = torch.as_tensor(np.asarray(options[option]), dtype=torch.int64)
    return given


def register() -> None:
    """Register the envs with gymnasium (idempotent; done on import of this module)."""
    if BITFLIP_ID not in gymnasium.registry:
        gymnasium.register(BITFLIP_ID, entry_point=BitFlipGymEnv)


register()
