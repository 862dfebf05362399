"""Gymnasium registrations of the project's envs, for Stable-Baselines3 and other libraries.

Importing this module registers them::

    import gymnasium
    import ber_torchrl.envs.gym  # noqa: F401  (registers BitFlip-v0 and SoftSnake-v0)

    env = gymnasium.make("BitFlip-v0", n_bits=8)
    snake = gymnasium.make("SoftSnake-v0", task="fixed_target")

Each gymnasium env is a thin shell around an unbatched TorchRL env: ``reset`` and ``step``
call the TorchRL env's own ``_reset`` and ``_step`` (no second copy of the dynamics), and
``compute_reward`` calls its ``compute_reward``, so rewards, termination and truncation are
the TorchRL env's.

Observations follow the goal-env convention that SB3's ``HerReplayBuffer`` relies on: a
``Dict`` of ``observation`` (the raw state, *without* the goal, so that relabelling the
goal leaves nothing stale), ``achieved_goal`` and ``desired_goal``. The TorchRL env's own
``observation`` (s ⊙ g) is not exposed: a library builds its policy input from the three
entries (SB3's ``MultiInputPolicy`` concatenates them).

SB3's ``check_env`` looks for ``compute_reward`` on the env it is given, which gymnasium's
wrappers no longer forward: check ``gymnasium.make(...).unwrapped``. Training through the
wrappers works (SB3 reaches ``compute_reward`` with ``get_wrapper_attr``).
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
import torch
from gymnasium import spaces
from tensordict import TensorDict, TensorDictBase

from ber_torchrl.envs.bitflip import BitFlipEnv
from ber_torchrl.envs.reversible import ReversibleEnv
from ber_torchrl.envs.snake import SoftSnakeEnv
from ber_torchrl.envs.snake_state import STATE_DIM, with_com

BITFLIP_ID = "BitFlip-v0"
SOFT_SNAKE_ID = "SoftSnake-v0"


class TorchRLGoalEnv(gymnasium.Env):
    """A gymnasium goal env stepping an unbatched TorchRL :class:`ReversibleEnv`.

    Subclasses set the spaces and say how an action enters the env (:meth:`_action`) and
    how the tensordict becomes the observation (:meth:`_observation`).
    ``info["is_success"]`` says whether the goal is reached (SB3 logs it).
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, torchrl_env: ReversibleEnv) -> None:
        self.torchrl_env = torchrl_env
        self._td: TensorDictBase | None = None  # the TorchRL env's current tensordict

    def _action(self, action: Any) -> torch.Tensor:
        raise NotImplementedError

    def _observation(self, td: TensorDictBase) -> np.ndarray:
        raise NotImplementedError

    def _goal(self, value: torch.Tensor) -> np.ndarray:
        return value.numpy().astype(self.observation_space["desired_goal"].dtype)

    def _obs(self) -> dict[str, np.ndarray]:
        env, td = self.torchrl_env, self._td
        return {
            "observation": self._observation(td),
            "achieved_goal": self._goal(td[env.achieved_goal_key]),
            "desired_goal": self._goal(td[env.goal_key]),
        }

    def _info(self, success: bool) -> dict[str, Any]:
        return {"is_success": success}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Reset through the TorchRL env (its generator reseeded when ``seed`` is given).

        ``options`` may give the TorchRL env's reset entries (``state``, ``desired_goal``,
        and for the snake ``action_history``) as arrays, to start from a chosen start/goal.
        """
        super().reset(seed=seed)
        if seed is not None:
            self.torchrl_env.set_seed(seed)
        given = None
        if options:
            given = TensorDict({k: torch.as_tensor(np.asarray(v)) for k, v in options.items()})
        self._td = self.torchrl_env._reset(given)
        return self._obs(), self._info(False)

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        if self._td is None:
            raise RuntimeError("call reset() before step()")
        self._td["action"] = self._action(action)
        td = self._td = self.torchrl_env._step(self._td)
        terminated, truncated = bool(td["terminated"]), bool(td["truncated"])
        return self._obs(), float(td["reward"]), terminated, truncated, self._info(terminated)


class BitFlipGymEnv(TorchRLGoalEnv):
    """The n-bit flipping game as a gymnasium goal env (see :class:`BitFlipEnv`).

    Action ``Discrete(n)``: the bit to flip. Observation ``Dict`` of three
    ``MultiBinary(n)`` entries. Reward −1 until the goal is reached, 0 on the step that
    reaches it (then ``terminated``); ``truncated`` after ``max_steps`` (default n).
    """

    def __init__(self, n_bits: int = 8, max_steps: int | None = None) -> None:
        super().__init__(BitFlipEnv(n_bits, max_steps=max_steps))
        bits = spaces.MultiBinary(n_bits)
        self.observation_space = spaces.Dict(
            {"observation": bits, "achieved_goal": bits, "desired_goal": bits}
        )
        self.action_space = spaces.Discrete(n_bits)

    def _action(self, action: Any) -> torch.Tensor:
        return torch.as_tensor(np.asarray(action))  # the env refuses 2.5 rather than flip bit 2

    def _observation(self, td: TensorDictBase) -> np.ndarray:
        return td[self.torchrl_env.state_key].numpy().astype(np.int8)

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
        return _numpy_reward(reward)


class SoftSnakeGymEnv(TorchRLGoalEnv):
    """The soft snake robot as a gymnasium goal env (see :class:`SoftSnakeEnv`).

    Action ``Box(−1, 1, (3,))``. Observation ``Dict``: ``observation`` = the raw state
    (COM pose, velocity, start COM; 8) followed by the two-step bias history (4);
    ``achieved_goal`` = the COM (x̄, ȳ), ``desired_goal`` = the target, in metres.
    Keyword arguments go to :class:`SoftSnakeEnv` (``task``, ``max_steps``, ``dt``…).

    Unlike the goal-env convention, ``compute_reward`` cannot work from the goals alone: the
    reward (Eq. 13-14) depends on the heading and the start COM as well as on the achieved
    goal. ``info["state"]`` carries the raw next state and :meth:`compute_reward` reads it
    there (SB3's HER passes each transition's info); without it, it raises ``ValueError``.
    """

    def __init__(self, **kwargs: Any) -> None:
        kwargs.pop("batch_size", None)
        super().__init__(SoftSnakeEnv(**kwargs))
        width = STATE_DIM + 2 * self.torchrl_env.history_length
        self.observation_space = spaces.Dict(
            {
                "observation": spaces.Box(-np.inf, np.inf, (width,), np.float32),
                "achieved_goal": spaces.Box(-np.inf, np.inf, (2,), np.float32),
                "desired_goal": spaces.Box(-np.inf, np.inf, (2,), np.float32),
            }
        )
        self.action_space = spaces.Box(-1.0, 1.0, (3,), np.float32)

    def _action(self, action: Any) -> torch.Tensor:
        return torch.as_tensor(np.asarray(action, dtype=np.float32))

    def _observation(self, td: TensorDictBase) -> np.ndarray:
        env = self.torchrl_env
        return torch.cat([td[env.state_key], td[env.history_key]], -1).numpy().astype(np.float32)

    def _info(self, success: bool) -> dict[str, Any]:
        state = self._td[self.torchrl_env.state_key].numpy().astype(np.float32)
        return {"is_success": success, "state": state}

    def compute_reward(
        self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any
    ) -> np.ndarray | float:
        """r(achieved, desired), vectorised; ``info`` is one info dict or an array of them."""
        infos = [info] if isinstance(info, dict) else list(np.asarray(info, dtype=object).flat)
        if not all(isinstance(i, dict) and "state" in i for i in infos):
            raise ValueError("SoftSnake-v0's compute_reward needs info['state'] from step()")
        achieved = torch.as_tensor(np.asarray(achieved_goal, dtype=np.float32))
        state = torch.as_tensor(np.stack([i["state"] for i in infos]))
        # the (possibly relabelled) transition's COM
        state = with_com(state.reshape(*achieved.shape[:-1], STATE_DIM), achieved)
        desired = torch.as_tensor(np.asarray(desired_goal, dtype=np.float32))
        return _numpy_reward(self.torchrl_env.compute_reward(None, None, state, desired))


def _numpy_reward(reward: torch.Tensor) -> np.ndarray | float:
    """``[..., 1]`` torch reward → float32 array of the batch shape, or a float when unbatched."""
    reward = reward.squeeze(-1).numpy().astype(np.float32)
    return float(reward) if reward.ndim == 0 else reward


def register() -> None:
    """Register the envs with gymnasium (idempotent; done on import of this module)."""
    for env_id, entry_point in ((BITFLIP_ID, BitFlipGymEnv), (SOFT_SNAKE_ID, SoftSnakeGymEnv)):
        if env_id not in gymnasium.registry:
            gymnasium.register(env_id, entry_point=entry_point)


register()
