"""The reversible-env contract: what BER asks of an environment.

BER (paper Sec. II-B, Algorithm 1) turns each real transition (s_t, a_t, s_{t+1}) into a
back-stepped one (s_{t+1}, ã_t, s_t) whose goal is the trajectory's own start s_0. To do
that on any env it needs five things from it, gathered here:

* ``back_step_action`` — ã_t = f(s_t, a_t, s_{t+1}), the action that (approximately,
  Eq. 2) undoes a_t, read from the forward transition (so that f may use the state's
  history as well as the raw states), as the paper gives it or as exactly as the env can;
* ``achieved_goal`` — the goal-space image of a raw state (what "reaching s_0" means);
* ``compute_reward`` and ``goal_reached`` — r(s, a, s', g) and the success test, vectorised
  over any batch shape, so relabelled transitions get the env's own reward;
* ``history_length`` and ``history_entry`` — how the sequential part of the state (an
  action history) is rebuilt when time runs backwards, and ``with_episode_start`` for a
  state that records where its episode began (a reversed episode begins at the end);
* reset to a given start and goal (``reset`` with ``state_key`` and ``goal_key`` set in the
  input tensordict and no ``"_reset"`` mask: a partial reset after a done draws afresh),
  and ``backward_start``, which swaps a trial's start and goal, for backward trials.

The replay stores raw states and goals under ``state_key``, ``goal_key`` and
``achieved_goal_key``; the policy input s ⊙ g is rebuilt from them by
:meth:`goal_conditioner` (a TensorDict module), so it never goes stale under relabelling.
"""

from __future__ import annotations

import abc

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule
from tensordict.utils import NestedKey


class ReversibleEnv(abc.ABC):
    """Mixin for TorchRL envs that BER can back-step.

    Keys: raw state ``state_key``, desired goal ``goal_key``, achieved goal
    ``achieved_goal_key``, policy input ``observation_key`` (s ⊙ g) and, when
    ``history_length > 0``, the action history ``history_key`` laid out as
    ``[..., history_length * d]``, most recent entry first.
    """

    state_key: NestedKey = "state"
    goal_key: NestedKey = "desired_goal"
    achieved_goal_key: NestedKey = "achieved_goal"
    observation_key: NestedKey = "observation"
    history_key: NestedKey = "action_history"
    history_length: int = 0

    @abc.abstractmethod
    def back_step_action(self, transition: TensorDictBase, exact: bool = False) -> torch.Tensor:
        """ã = f(s_t, a_t, s_{t+1}): the action that takes s_{t+1} back to ≈ s_t.

        ``transition`` holds forward transitions (``action`` and the env's keys at the root
        for s_t, under ``"next"`` for s_{t+1}). ``exact`` asks for the env's most exact f
        where it knows one better than the paper's; envs whose f is exact ignore it.
        """

    @abc.abstractmethod
    def achieved_goal(self, state: torch.Tensor) -> torch.Tensor:
        """The goal-space image of a raw state."""

    @abc.abstractmethod
    def goal_reached(self, achieved_goal: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        """Success test, bool of shape ``[..., 1]``."""

    @abc.abstractmethod
    def compute_reward(
        self,
        state: torch.Tensor,
        action: torch.Tensor,
        next_state: torch.Tensor,
        goal: torch.Tensor,
    ) -> torch.Tensor:
        """r(s, a, s', g) of shape ``[..., 1]``, equal to what ``step`` would return."""

    @abc.abstractmethod
    def goal_conditioner(self) -> TensorDictModule:
        """⊙: a module writing ``observation_key`` from the raw state, history and goal."""

    def backward_start(self, forward_start: TensorDictBase) -> TensorDictBase:
        """The reset input of a backward trial: start and goal of ``forward_start`` swapped.

        The default suits envs whose goal space is their state space (the bit flip);
        envs whose goal is only part of the state override it.
        """
        state = forward_start[self.state_key]
        return forward_start.empty().update(
            {
                self.state_key: forward_start[self.goal_key].to(state.dtype),
                self.goal_key: self.achieved_goal(state),
            }
        )

    def with_episode_start(self, state: torch.Tensor, start: torch.Tensor) -> torch.Tensor:
        """``state`` with its record of the episode's start set to ``start``'s; by default
        states keep no such record and are returned unchanged."""
        return state

    def history_entry(self, action: torch.Tensor) -> torch.Tensor:
        """The part of an action that enters the state's history (``[..., d]``)."""
        raise NotImplementedError(f"{type(self).__name__} keeps no action history")

    # -- what the training loop asks of every env; the defaults suit a static task ---------

    def set_epoch(self, epoch: int) -> None:  # noqa: B027 (an optional hook)
        """Enter training epoch ``epoch`` (from 1), for tasks that change with it (a
        curriculum); by default nothing changes."""

    def episode_metrics(
        self, trajectory: TensorDictBase, mask: torch.Tensor
    ) -> dict[str, torch.Tensor]:
        """The env's own figures of merit per episode (``[*B]`` each), beyond return,
        success and length; ``mask`` marks each row's valid steps. None by default."""
        return {}

    def body_polyline(self, tensordict: TensorDictBase) -> torch.Tensor | None:
        """A body's shape as world-frame points (``[*B, K, 2]``), for the episode view;
        ``None`` for envs without a body."""
        return None


#: What BER calls on an env (``check_reversible``), and the keys it reads.
REQUIRED_METHODS = (
    "back_step_action",
    "achieved_goal",
    "goal_reached",
    "compute_reward",
    "goal_conditioner",
)
REQUIRED_KEYS = ("state_key", "goal_key", "achieved_goal_key")


def check_reversible(env: object) -> ReversibleEnv:
    """Return ``env`` if it honours the contract, else raise naming what is missing: a method
    that is not there or not callable, a key that is not set, or, for an env that keeps an
    action history, a ``history_entry`` left as the mixin's placeholder."""
    missing = [name for name in REQUIRED_METHODS if not callable(getattr(env, name, None))]
    missing += [name for name in REQUIRED_KEYS if getattr(env, name, None) is None]
    if getattr(env, "history_length", 0) > 0:
        entry = getattr(type(env), "history_entry", None)
        if entry is None or entry is ReversibleEnv.history_entry:
            missing.append("history_entry")
    if missing:
        raise TypeError(
            f"{type(env).__name__} does not implement the reversible-env contract "
            f"BER needs: missing {', '.join(missing)}"
        )
    return env  # type: ignore[return-value]
