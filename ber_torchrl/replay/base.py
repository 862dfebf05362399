"""The replay protocol: what the training loop of Algorithm 1 asks of a replay scheme.

The loop speaks only this protocol, so a scheme answers for itself instead of being
recognised by type. Per epoch the loop (``algorithm.run_epoch``) calls, in order:
:meth:`Replay.set_epoch` (the schedules of epoch i, line 3), :meth:`Replay.extend` with each
trial (lines 11-16, and 20 for a backward trial: store R_f, and R_b where the scheme has
one), :meth:`Replay.backward_trial_rows` after the forward trial (line 18: which episodes a
backward trial follows), then :meth:`Replay.updates` times :meth:`Replay.sample` (lines
22-25). ``state_dict``/``load_state_dict`` keep only the filled
slots of each TorchRL buffer (``persistence``), the one path every checkpoint takes.
"""

from __future__ import annotations

import abc
from collections.abc import Sequence
from typing import Any, Protocol, runtime_checkable

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import LazyTensorStorage, ReplayBuffer
from torchrl.envs.transforms import Compose

from ber_torchrl._torchrl_internals import plain_sample, storage_draw
from ber_torchrl.replay.persistence import buffer_state, load_buffer_state


def lazy_storage(size: int) -> LazyTensorStorage:
    """A ``LazyTensorStorage`` of ``size`` slots on the device of the first data written
    (TorchRL's ``device="auto"``): the env's, where the learner reads its minibatches, and
    a checkpoint's as it was loaded."""
    return LazyTensorStorage(size, device="auto")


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

    def end_epoch(self, window: Sequence[float]) -> None:  # noqa: B027 (an optional hook)
        """The epoch's end, with the successes of the last (up to 50) episodes, in order."""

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


@runtime_checkable
class Relabels(Protocol):
    """A buffer whose ``sample`` is TorchRL's plain draw followed by ``relabel`` (HER's)."""

    relabel_keys: tuple[NestedKey, ...]  # the entries relabel reads or writes

    def relabel(self, data: TensorDictBase, index: torch.Tensor) -> None:
        """Relabel ``data``, drawn at ``index``, in place."""


def draw(
    replay: ReplayBuffer,
    batch_size: int | None = None,
    keys: list[NestedKey] | None = None,
    fast: bool = True,
) -> TensorDictBase:
    """``replay.sample(batch_size)`` with the same draws and the same batch, ``index``
    included; ``fast``: at a third of the cost, the sampler's indices, then one index of the
    storage, then a relabelling buffer's ``relabel`` (:class:`Relabels`; TorchRL's internals:
    ``_torchrl_internals``). ``keys``: only these entries (those the learner reads, where
    stored), at half the cost.

    TorchRL's ``sample`` adds locks, a storage slice, collation and an empty transform pass
    per call, about 0.1 ms, as much as the indexing. Buffers for which those steps do
    something (a sampling of their own other than HER's relabelling, a sample unit,
    prefetching, generation tracking, a sample-time transform) take their own ``sample``.
    """
    batch_size = replay.batch_size if batch_size is None else batch_size
    if not (fast and batch_size is not None and _plain_draw(replay)):
        data = replay.sample(batch_size)
        return data if keys is None else data.select(*keys, "index", strict=False)
    relabels = isinstance(replay, Relabels)
    read = (*keys, *replay.relabel_keys) if relabels and keys is not None else keys
    data = storage_draw(replay, batch_size, read)
    if relabels:
        replay.relabel(data, data["index"])
        data = data if keys is None else data.select(*keys, "index", strict=False)
    return data


def _plain_draw(replay: ReplayBuffer) -> bool:
    transform = replay.transform
    parts = transform.transforms if isinstance(transform, Compose) else [transform]
    return plain_sample(replay, isinstance(replay, Relabels)) and all(
        part is None or getattr(part, "write_time_only", False) for part in parts
    )


class SingleBufferReplay(Replay):
    """A scheme over one TorchRL buffer ``forward_replay`` (R_f): its persistence."""

    forward_replay: ReplayBuffer
    keys: list[NestedKey] | None = None  # the entries sampled (``draw``); None: all
    fast: bool = True  # ``draw`` from the storage; False: TorchRL's ``sample``

    def sample(self) -> TensorDictBase:
        return draw(self.forward_replay, keys=self.keys, fast=self.fast)

    def state_dict(self) -> dict[str, Any]:
        return {"forward_replay": buffer_state(self.forward_replay)}

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        load_buffer_state(self.forward_replay, state_dict["forward_replay"])
