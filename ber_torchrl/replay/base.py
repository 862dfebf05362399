"""The replay protocol: what the training loop of Algorithm 1 asks of a replay scheme.

The loop speaks only this protocol, so a scheme answers for itself instead of being
recognised by type. Per epoch the loop calls, in order: :meth:`Replay.set_epoch` (the
schedules, lines 4-5), :meth:`Replay.extend` with each trial (lines 13 and 21: store R_f,
and R_b where the scheme has one), :meth:`Replay.backward_trial_rows` after the forward
trial (line 19: which episodes a backward trial follows), then :meth:`Replay.updates` times
:meth:`Replay.sample` (lines 23-26). ``state_dict``/``load_state_dict`` keep only the filled
slots of each TorchRL buffer (``persistence``), the one path every checkpoint takes.
"""

from __future__ import annotations

import abc
from typing import Any

import torch
from tensordict import TensorDictBase
from torchrl.data import ReplayBuffer

from ber_torchrl.replay.persistence import buffer_state, load_buffer_state


class Replay(abc.ABC):
    """A replay scheme; the defaults are those of a scheme without schedule or R_b."""

    @abc.abstractmethod
    def extend(self, trajectory: TensorDictBase) -> None:
        """Store a trial (TorchRL layout, time last; ``("collector", "mask")`` marks its
        valid steps)."""

    @abc.abstractmethod
    def sample(self) -> TensorDictBase:
        """One minibatch for the learner."""

    def set_epoch(self, epoch: int) -> None:  # noqa: B027 (an optional hook)
        """Enter the loop's epoch ``epoch`` (from 1, as Algorithm 1)."""

    def updates(self, default: int) -> int:
        """Optimisation steps this epoch; ``default`` is the config's updates_per_epoch."""
        return default

    def backward_trial_rows(self) -> torch.Tensor | None:
        """Which of the epoch's episodes a backward trial follows (bool ``[B]``); ``None``:
        the scheme runs no backward trials."""
        return None

    def epoch_figures(self) -> dict[str, float]:
        """The scheme's own columns of the epoch's metrics row."""
        return {}

    @abc.abstractmethod
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue as if never stopped."""

    @abc.abstractmethod
    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` into a freshly built, empty replay."""


class SingleBufferReplay(Replay):
    """A scheme over one TorchRL buffer ``forward_replay`` (R_f): its persistence."""

    forward_replay: ReplayBuffer

    def sample(self) -> TensorDictBase:
        return self.forward_replay.sample()

    def state_dict(self) -> dict[str, Any]:
        return {"forward_replay": buffer_state(self.forward_replay)}

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        load_buffer_state(self.forward_replay, state_dict["forward_replay"])
