"""HER (Andrychowicz et al. 2017) via TorchRL's ``HERReplayBuffer``, built from the env contract.

The relabelled reward is the env's own r(s, a, s', g). Two choices on top of TorchRL's buffer:

* goals come from ``("next", achieved_goal)`` of the chosen transition, so ``future``
  draws from the goals achieved *after* the transition (including the one it reaches), as
  in the HER paper; the root achieved goal would offer s_t, which the transition leaves;
* ``HERReplayBuffer`` rewrites the reward but not ``("next", "terminated")``. Left stale, a
  relabelled transition that reaches its new goal would bootstrap past it, and one whose
  old goal ended the episode would stop bootstrapping; so :class:`GoalHERReplayBuffer`
  recomputes terminated = goal_reached(next achieved goal, new goal) and done =
  terminated | truncated on the relabelled rows. Episode boundaries in storage are not
  touched.

The stored policy input (``observation``) is left stale by relabelling: rebuild it with
``env.goal_conditioner()`` in front of the networks.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import torch
from tensordict import TensorDictBase
from torchrl.data import HERReplayBuffer

from ber_torchrl._torchrl_internals import her_relabel
from ber_torchrl.envs.reversible import ReversibleEnv, check_reversible
from ber_torchrl.replay.base import lazy_storage


def make_her_reward_fn(env: ReversibleEnv) -> Callable[[TensorDictBase], torch.Tensor]:
    """reward_fn(td) = env.compute_reward(s, a, s', g) with g the (relabelled) desired goal."""
    env = check_reversible(env, back_step=False)
    state_key, goal_key = env.state_key, env.goal_key
    action_key = getattr(env, "action_key", "action")

    def reward_fn(td: TensorDictBase) -> torch.Tensor:
        return env.compute_reward(
            td[state_key], td[action_key], td["next", state_key], td[goal_key]
        )

    return reward_fn


class GoalHERReplayBuffer(HERReplayBuffer):
    """``HERReplayBuffer`` whose relabelled transitions also get the env's termination. Its
    ``sample`` is TorchRL's; :meth:`relabel` does the same relabelling on a batch drawn
    plainly, so that ``replay.base.draw`` may draw from the storage and relabel
    (``Relabels``)."""

    def __init__(self, env: ReversibleEnv, **kwargs: Any) -> None:
        self.env = check_reversible(env, back_step=False)
        kwargs.setdefault("goal_key", env.goal_key)
        kwargs.setdefault("achieved_goal_key", ("next", env.achieved_goal_key))
        super().__init__(make_her_reward_fn(env), **kwargs)
        goal = self.goal_key
        # what relabel and the reward read or write
        self.relabel_keys = (
            goal,
            ("next", *((goal,) if isinstance(goal, str) else goal)),
            self.reward_key,
            self.achieved_goal_key,
            env.state_key,
            getattr(env, "action_key", "action"),
            ("next", env.state_key),
            ("next", env.achieved_goal_key),
            ("next", "terminated"),
            ("next", "truncated"),
            ("next", "done"),
        )

    def sample(
        self, batch_size: int | None = None, return_info: bool = False, **kwargs: Any
    ) -> Any:
        # TorchRL's ``sample`` rather than the ``_sample`` it calls, which is private
        data, info = super().sample(batch_size, return_info=True, **kwargs)
        # HERReplayBuffer relabels the first int(n · her_ratio) rows of the batch.
        self._terminate(data[: int(data.shape[0] * self.her_ratio)], data)
        return (data, info) if return_info else data

    def relabel(self, data: TensorDictBase, index: torch.Tensor | tuple) -> None:
        """HERReplayBuffer's relabelling of the batch drawn at ``index``, in place, with its
        draws, but for the goals only the achieved goal is read from storage, not each goal's
        transition whole (that read was half of a FetchReach sample's time)."""
        relabelled = her_relabel(self, data, index)
        if relabelled is not None:
            self._terminate(relabelled, data)

    def _terminate(self, relabelled: TensorDictBase, data: TensorDictBase) -> None:
        """terminated = goal_reached(next achieved goal, new goal) and done = terminated |
        truncated on the ``relabelled`` rows of ``data``."""
        if not relabelled.shape[0]:
            return
        nxt = relabelled.get("next")
        terminated = self.env.goal_reached(
            nxt[self.env.achieved_goal_key], relabelled[self.env.goal_key]
        )
        truncated = nxt.get("truncated", torch.zeros_like(terminated))
        with data.unlock_():
            nxt.set_("terminated", terminated.reshape(nxt["terminated"].shape))
            nxt.set_("done", (terminated | truncated).reshape(nxt["done"].shape))


def make_her_replay(
    env: ReversibleEnv,
    storage_size: int,
    her_ratio: float = 0.8,
    strategy: str = "future",
    **kwargs: Any,
) -> GoalHERReplayBuffer:
    """A HER replay over a 1-D ``LazyTensorStorage`` (``HERReplayBuffer`` needs 1-D) on the
    env's device.

    ``kwargs`` go to the buffer (``batch_size``, ``sampler``, ``generator``…). Extend it
    with whole episodes in time order: HER finds episodes from ``("next", "done")``.
    """
    return GoalHERReplayBuffer(
        env,
        storage=lazy_storage(storage_size),
        her_ratio=her_ratio,
        strategy=strategy,
        **kwargs,
    )
