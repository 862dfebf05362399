"""Small test doubles shared by the test modules."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
import torch
from matplotlib.figure import Figure
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from ber_torchrl.envs import BitFlipEnv, ReversibleEnv


def point_policy_input(state, history, goal):
    """s ⊙ g for PointEnv: offset to the goal and the action history."""
    return torch.cat([goal - state, history], dim=-1)


class PointEnv(ReversibleEnv, EnvBase):
    """A point in the plane, moved by a = (dx, dy, c) to s + sign(c)·(dx, dy).

    Like the snake's (b_1, b_2, c): f(a) = (dx, dy, −c) undoes a step, and only (dx, dy)
    enters the two-step action history (most recent first).
    """

    history_length = 2

    def __init__(self, batch_size=(), eps=0.05, max_steps=10):
        super().__init__(batch_size=torch.Size(batch_size))
        self.eps, self.max_steps = eps, max_steps
        b = self.batch_size
        self.observation_spec = Composite(
            state=Unbounded((*b, 2)),
            desired_goal=Unbounded((*b, 2)),
            achieved_goal=Unbounded((*b, 2)),
            action_history=Unbounded((*b, 4)),
            observation=Unbounded((*b, 6)),
            step_count=Unbounded((*b, 1), dtype=torch.int64),
            shape=b,
        )
        self.action_spec = Bounded(-1.0, 1.0, shape=(*b, 3))
        self.reward_spec = Unbounded((*b, 1))
        self.done_spec = Composite(
            done=Categorical(2, (*b, 1), dtype=torch.bool),
            terminated=Categorical(2, (*b, 1), dtype=torch.bool),
            truncated=Categorical(2, (*b, 1), dtype=torch.bool),
            shape=b,
        )

    def back_step_action(self, transition):
        action = transition["action"]
        return torch.cat([action[..., :2], -action[..., 2:]], -1)

    def achieved_goal(self, state):
        return state

    def goal_reached(self, achieved_goal, goal):
        return (achieved_goal - goal).norm(dim=-1, keepdim=True) < self.eps

    def compute_reward(self, state, action, next_state, goal):
        return self.goal_reached(next_state, goal).float() - 1.0

    def history_entry(self, action):
        return action[..., :2]

    def goal_conditioner(self):
        return TensorDictModule(
            point_policy_input,
            in_keys=["state", "action_history", "desired_goal"],
            out_keys=["observation"],
        )

    def _observe(self, state, history, goal, step_count):
        return TensorDict(
            state=state,
            desired_goal=goal,
            achieved_goal=state,
            action_history=history,
            observation=point_policy_input(state, history, goal),
            step_count=step_count,
            batch_size=self.batch_size,
        )

    def _reset(self, tensordict=None, **kwargs):
        given = tensordict if tensordict is not None else TensorDict(batch_size=self.batch_size)
        zeros = torch.zeros((*self.batch_size, 2))
        state = given.get("state", zeros)
        goal = given.get("desired_goal", torch.ones_like(zeros))
        history = torch.zeros((*self.batch_size, 4))
        step_count = torch.zeros((*self.batch_size, 1), dtype=torch.int64)
        return self._observe(state, history, goal, step_count)

    def _step(self, tensordict):
        state, action, goal = tensordict["state"], tensordict["action"], tensordict["desired_goal"]
        sign = torch.where(action[..., 2:] >= 0, 1.0, -1.0)
        next_state = state + sign * action[..., :2]
        history = torch.cat([self.history_entry(action), tensordict["action_history"][..., :2]], -1)
        step_count = tensordict["step_count"] + 1
        terminated = self.goal_reached(next_state, goal)
        truncated = (step_count >= self.max_steps) & ~terminated
        out = self._observe(next_state, history, goal, step_count)
        out.update(
            reward=self.compute_reward(state, action, next_state, goal),
            terminated=terminated,
            truncated=truncated,
            done=terminated | truncated,
        )
        return out

    def _set_seed(self, seed):
        return None


class WithoutBackStep(BitFlipEnv):
    """A bit flip with no back-step map f: an env for HER and DQN, not for BER."""

    back_step_action = None


class WithoutReward(BitFlipEnv):
    """A bit flip that lacks a member of the contract."""

    compute_reward = None


class WithoutRng(BitFlipEnv):
    """A bit flip that keeps no generator of its own, which a checkpoint could not save."""

    def _set_seed(self, seed):
        return None


def padded(row: TensorDictBase, length: int) -> TensorDictBase:
    """``row`` zero-padded to ``length`` steps, with the collector's validity mask."""
    pad = row[:1].clone().zero_().expand(length - row.shape[0]).clone()
    out = torch.cat([row, pad])
    out["collector", "mask"] = torch.arange(length) < row.shape[0]
    return out


@contextmanager
def drawn_figures() -> Iterator[dict[str, dict]]:
    """What each figure saved inside the block draws, by file name: ``lines`` (label →
    y-data of each labelled line), ``images`` (the arrays of its images) and ``xlims`` (each
    axes' x-range)."""
    drawn: dict[str, dict] = {}
    save = Figure.savefig

    def record(fig: Figure, path, *args, **kwargs):
        lines: dict[str, list[np.ndarray]] = {}
        images = []
        for ax in fig.axes:
            for line in ax.get_lines():
                if not line.get_label().startswith("_"):
                    lines.setdefault(line.get_label(), []).append(np.asarray(line.get_ydata()))
            images += [np.asarray(image.get_array()) for image in ax.get_images()]
        xlims = [ax.get_xlim() for ax in fig.axes]
        drawn[Path(path).name] = {"lines": lines, "images": images, "xlims": xlims}
        return save(fig, path, *args, **kwargs)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(Figure, "savefig", record)
        yield drawn
