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

``render_mode``: ``None`` (default), ``"rgb_array"`` (``render()`` returns an RGB ``uint8``
frame drawn with numpy: the bit flip's bits above its goal bits; the snake's body, target
and start in a fixed frame around the start) or ``"human"`` (the same frame in a matplotlib
window, redrawn at every reset and step). Any other mode is refused when the env is made.
``"human"`` where no window can appear (no display, a file-only matplotlib backend) warns
once when the env is made and then shows nothing, so that headless checks (gymnasium's
``check_env``, which makes the env in every declared mode) and runs still work.

Reset rule: as under gymnasium's order enforcing, ``step`` before the first ``reset`` or
after the episode ended (terminated or truncated) raises :class:`ResetNeeded`, also on the
unwrapped env: stepping on would silently continue an episode that a library has already
counted as over. Reset after each end, as SB3 and gymnasium's vector envs do.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
import torch
from gymnasium import spaces
from tensordict import TensorDict, TensorDictBase

from ber_torchrl.envs import render
from ber_torchrl.envs.bitflip import BitFlipEnv
from ber_torchrl.envs.physics.pneumatic import PneumaticParams
from ber_torchrl.envs.reversible import ReversibleEnv
from ber_torchrl.envs.snake import SoftSnakeEnv
from ber_torchrl.envs.snake_state import STATE_DIM, start_com, with_com

BITFLIP_ID = "BitFlip-v0"
SOFT_SNAKE_ID = "SoftSnake-v0"
RENDER_MODES = ("human", "rgb_array")


class ResetNeeded(gymnasium.error.ResetNeeded, RuntimeError):
    """gymnasium's ``ResetNeeded``; also a ``RuntimeError``, what step-before-reset raised
    before this rule, so that code catching that still does."""


class TorchRLGoalEnv(gymnasium.Env):
    """A gymnasium goal env stepping an unbatched TorchRL :class:`ReversibleEnv`.

    Subclasses set the spaces and say how an action enters the env (:meth:`_action`), how
    the tensordict becomes the observation (:meth:`_observation`) and the frame
    (:meth:`_draw`). ``info["is_success"]`` says whether the goal is reached (SB3 logs it).
    """

    env_id = "TorchRLGoalEnv"  # the registered id, for messages
    metadata: dict[str, Any] = {"render_modes": list(RENDER_MODES), "render_fps": 4}

    def __init__(self, torchrl_env: ReversibleEnv, render_mode: str | None = None) -> None:
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise gymnasium.error.UnsupportedMode(
                f"{self.env_id}: render_mode={render_mode!r} is not supported; "
                f"use one of {[None, *RENDER_MODES]}"
            )
        # "human" without a window: a warning now, then no frames (what a headless check needs)
        self._no_window = render.why_no_window() if render_mode == "human" else None
        if self._no_window is not None:
            gymnasium.logger.warn(
                f"{self.env_id}: render_mode='human' shows no window here ({self._no_window}); "
                "no frames will be shown: use render_mode='rgb_array' for frames"
            )
        self.render_mode = render_mode
        self.torchrl_env = torchrl_env
        self._td: TensorDictBase | None = None  # the TorchRL env's current tensordict
        self._ended: str | None = None  # "terminated" or "truncated" once the episode is over
        self._window: render.Window | None = None

    def _action(self, action: Any) -> torch.Tensor:
        raise NotImplementedError

    def _observation(self, td: TensorDictBase) -> np.ndarray:
        raise NotImplementedError

    def _draw(self, td: TensorDictBase) -> np.ndarray:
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
        self._ended = None
        if self.render_mode == "human":
            self.render()
        return self._obs(), self._info(False)

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """One step of the TorchRL env; refused (:class:`ResetNeeded`) before the first reset
        and after the episode ended, whose last state the TorchRL env would otherwise carry
        on from."""
        if self._td is None:
            raise ResetNeeded(f"{self.env_id}: step() before the first reset(); call reset() first")
        if self._ended is not None:
            raise ResetNeeded(
                f"{self.env_id}: step() after the episode ended ({self._ended}); call reset() first"
            )
        self._td["action"] = self._action(action)
        td = self._td = self.torchrl_env._step(self._td)
        terminated, truncated = bool(td["terminated"]), bool(td["truncated"])
        self._ended = "terminated" if terminated else "truncated" if truncated else None
        if self.render_mode == "human":
            self.render()
        return self._obs(), float(td["reward"]), terminated, truncated, self._info(terminated)

    def render(self) -> np.ndarray | None:
        """The current frame: returned (RGB ``uint8``) for ``"rgb_array"``, shown in a window
        for ``"human"`` (nothing where no window can appear: the env warned when made); without
        a render mode, a warning and ``None``, as gymnasium's envs."""
        if self.render_mode is None:
            gymnasium.logger.warn(
                f"{self.env_id}: render() without a render_mode; make the env with "
                "render_mode='rgb_array' or 'human'"
            )
            return None
        if self._td is None:
            raise ResetNeeded(
                f"{self.env_id}: render() before the first reset(); call reset() first"
            )
        if self._no_window is not None:
            return None
        image = self._draw(self._td)
        if self.render_mode == "rgb_array":
            return image
        if self._window is None:
            self._window = render.Window(self.env_id, self.metadata["render_fps"])
        self._window.show(image)
        return None

    def close(self) -> None:
        """Close the "human" window, if any (safe to call twice)."""
        if self._window is not None:
            self._window.close()
            self._window = None


class BitFlipGymEnv(TorchRLGoalEnv):
    """The n-bit flipping game as a gymnasium goal env (see :class:`BitFlipEnv`).

    Action ``Discrete(n)``: the bit to flip. Observation ``Dict`` of three
    ``MultiBinary(n)`` entries. Reward −1 until the goal is reached, 0 on the step that
    reaches it (then ``terminated``); ``truncated`` after ``max_steps`` (default n).

    Frame: a row of squares for the current bits above a row for the goal bits, a bit set
    dark (blue, green), a bit clear pale grey; ``cell_px`` square, ``gap_px`` apart.
    """

    env_id = BITFLIP_ID
    cell_px, gap_px = 32, 4
    colours = {"state": (30, 70, 160), "goal": (40, 140, 60), "clear": (215, 215, 215)}

    def __init__(
        self, n_bits: int = 8, max_steps: int | None = None, render_mode: str | None = None
    ) -> None:
        super().__init__(BitFlipEnv(n_bits, max_steps=max_steps), render_mode)
        bits = spaces.MultiBinary(n_bits)
        self.observation_space = spaces.Dict(
            {"observation": bits, "achieved_goal": bits, "desired_goal": bits}
        )
        self.action_space = spaces.Discrete(n_bits)

    def _action(self, action: Any) -> torch.Tensor:
        return torch.as_tensor(np.asarray(action))  # the env refuses 2.5 rather than flip bit 2

    def _observation(self, td: TensorDictBase) -> np.ndarray:
        return td[self.torchrl_env.state_key].numpy().astype(np.int8)

    def _draw(self, td: TensorDictBase) -> np.ndarray:
        env, pitch = self.torchrl_env, self.cell_px + self.gap_px
        rows = {"state": td[env.state_key].numpy(), "goal": td[env.goal_key].numpy()}
        image = render.canvas(2 * pitch + self.gap_px, env.n_bits * pitch + self.gap_px)
        for row, (name, bits) in enumerate(rows.items()):
            top = self.gap_px + row * pitch
            for i, bit in enumerate(bits):
                left = self.gap_px + i * pitch
                colour = self.colours[name] if bit else self.colours["clear"]
                image[top : top + self.cell_px, left : left + self.cell_px] = colour
        return image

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

    Frame (``frame_px`` square, x to the right, y up): the body (dark blue, its head a dot),
    the target (red, of the success radius, at least 4 px) and the start COM (grey), in a
    frame centred on the start, 1.25 × the larger of the target distance and the body length
    to each edge: fixed through an episode, so the robot is seen moving. ``render_fps``: one
    period T per step, real time.
    """

    env_id = SOFT_SNAKE_ID
    metadata: dict[str, Any] = {
        "render_modes": list(RENDER_MODES),
        "render_fps": 1.0 / PneumaticParams().period,
    }
    frame_px = 400
    colours = {"body": (30, 70, 160), "target": (215, 40, 40), "start": (150, 150, 150)}

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        kwargs.pop("batch_size", None)
        super().__init__(SoftSnakeEnv(**kwargs), render_mode)
        self.metadata = {**self.metadata, "render_fps": 1.0 / self.torchrl_env.params.period}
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

    def _draw(self, td: TensorDictBase) -> np.ndarray:
        env, size = self.torchrl_env, self.frame_px
        start = start_com(td[env.state_key]).numpy()
        target = td[env.goal_key].numpy()
        half_width = 1.25 * max(float(np.hypot(*(target - start))), env.params.body.length)
        scale = (size - 1) / (2 * half_width)

        def pixels(xy: np.ndarray) -> np.ndarray:
            return render.world_to_pixels(xy, start, half_width, size)

        image = render.canvas(size, size)
        target_px = max(env.success_radius * scale, 4.0)
        render.draw_disc(image, pixels(target), target_px, self.colours["target"])
        body = pixels(env.body_polyline(td).numpy())
        render.draw_polyline(image, body, self.colours["body"], radius=1)
        render.draw_disc(image, body[-1], 4, self.colours["body"])  # the head (tail first)
        # the start last: at t = 0 the body lies over it
        render.draw_disc(image, pixels(start), 3, self.colours["start"])
        return image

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
