"""The reversible-env contract: what BER asks of an environment, every member in one place.

BER (paper Sec. II-B, Algorithm 1) turns each real transition (s_t, a_t, s_{t+1}) into a
back-stepped one (s_{t+1}, ã_t, s_t) whose goal is the trajectory's own start s_0. A TorchRL
``EnvBase`` of batch shape [*B], raw state [*B, S], goal [*B, G] and action [*B, A] answers:

* ``back_step_action(transition)`` → ã_t [*B, A]: f, the action that takes s_{t+1} back to
  ≈ s_t (Eq. 2), read from the forward transition (``action`` and the env's keys at the
  root for s_t, under ``"next"`` for s_{t+1}). Only BER needs it;
* ``achieved_goal(state)`` → [*B, G]: the goal-space image of a raw state;
* ``goal_reached(achieved, goal)`` → bool [*B, 1], and ``compute_reward(s, a, s', g)`` →
  [*B, 1], equal to what ``step`` returns: relabelled transitions get the env's own reward;
* ``goal_conditioner()`` → a TensorDictModule writing ⊙, the policy input s ⊙ g under
  ``observation_key``, from the raw keys, so that it never goes stale under relabelling;
* a reset to a given start: ``reset(td)`` with ``state_key`` and ``goal_key`` set (and no
  ``"_reset"`` mask: a partial reset after a done draws afresh) starts there. A backward
  trial starts from ``backward_start`` (by default, the forward trial's goal and start
  swapped);
* the keys ``state_key``, ``goal_key``, ``achieved_goal_key`` and ``observation_key``.

Optional, with defaults: an action history in the state (``history_length`` > 0 entries of
``history_entry(a)`` [*B, d] under ``history_key``, most recent first, rebuilt for reversed
time), ``with_episode_start``, for a state that records where its episode began, and
``time_reversed(state)``, the same state seen running backwards (its velocities negated;
the identity by default), which ``BackStep`` applies to both states of every twin where
``algo.ber.time_reversal`` asks. Then f reads the reversed states: it is written for them. What the
loop, the checkpoint and the logger ask beside this: ``envs.protocols``.
"""

from __future__ import annotations

import abc

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule
from tensordict.utils import NestedKey


class ReversibleEnv(abc.ABC):
    """Mixin for TorchRL envs that BER can back-step (the module's contract, with defaults)."""

    state_key: NestedKey = "state"
    goal_key: NestedKey = "desired_goal"
    achieved_goal_key: NestedKey = "achieved_goal"
    observation_key: NestedKey = "observation"
    history_key: NestedKey = "action_history"
    history_length: int = 0

    @abc.abstractmethod
    def back_step_action(self, transition: TensorDictBase) -> torch.Tensor:
        """ã = f(s_t, a_t, s_{t+1}) [*B, A]: the action that takes s_{t+1} back to ≈ s_t."""

    @abc.abstractmethod
    def achieved_goal(self, state: torch.Tensor) -> torch.Tensor:
        """The goal-space image [*B, G] of a raw state [*B, S]."""

    @abc.abstractmethod
    def goal_reached(self, achieved_goal: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        """The success test, bool [*B, 1]."""

    @abc.abstractmethod
    def compute_reward(
        self,
        state: torch.Tensor,
        action: torch.Tensor,
        next_state: torch.Tensor,
        goal: torch.Tensor,
    ) -> torch.Tensor:
        """r(s, a, s', g) [*B, 1], equal to what ``step`` would return."""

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

    def time_reversed(self, state: torch.Tensor) -> torch.Tensor:
        """``state`` [*B, S] seen running backwards: every velocity in it negated, positions
        kept. By default a state holds no velocity and is returned unchanged."""
        return state

    def history_entry(self, action: torch.Tensor) -> torch.Tensor:
        """The part of an action that enters the state's history (``[..., d]``)."""
        raise NotImplementedError(f"{type(self).__name__} keeps no action history")


#: f, which only BER calls: an env without it trains with every other replay.
BACK_STEP_METHOD = "back_step_action"
#: What the learners (⊙), HER and BER call on every env, and the keys they read.
GOAL_METHODS = ("achieved_goal", "goal_reached", "compute_reward", "goal_conditioner")
REQUIRED_METHODS = (BACK_STEP_METHOD, *GOAL_METHODS)
REQUIRED_KEYS = ("state_key", "goal_key", "achieved_goal_key", "observation_key")


def missing_methods(env: object, back_step: bool = True) -> list[str]:
    """The contract's methods that ``env`` lacks (all but f unless ``back_step``), then any
    other it leaves abstract. ``env`` may be a class: a run checks its task's env class so
    before any env is built, since building one can take seconds (the snake's)."""
    names = REQUIRED_METHODS if back_step else GOAL_METHODS
    env_class = env if isinstance(env, type) else type(env)
    abstract = set(getattr(env_class, "__abstractmethods__", ()))
    missing = [name for name in names if name in abstract or not callable(getattr(env, name, None))]
    return missing + sorted(abstract - set(missing))


def check_reversible(env: object, back_step: bool = True) -> ReversibleEnv:
    """Return ``env`` if it honours the contract (all but f unless ``back_step``: what HER
    needs), else raise naming what is missing: a method that is not there or not callable, a
    key that is not set, or, for an env that keeps an action history, a ``history_entry``
    left as the mixin's placeholder."""
    missing = missing_methods(env, back_step)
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
