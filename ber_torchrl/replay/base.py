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
from collections.abc import Sequence
from typing import Any

import torch
from tensordict import TensorDictBase, is_tensor_collection
from tensordict.utils import NestedKey
from torchrl.data import LazyTensorStorage, ReplayBuffer, TensorDictReplayBuffer, TensorStorage
from torchrl.data.replay_buffers.samplers import Sampler
from torchrl.data.replay_buffers.storages.utils import _collate_id
from torchrl.envs.transforms import Compose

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


def draw(
    replay: ReplayBuffer, batch_size: int | None = None, keys: list[NestedKey] | None = None
) -> TensorDictBase:
    """``replay.sample(batch_size)`` with the same draws and the same batch, ``index``
    included, at a third of the cost: the sampler's indices, then one index of the storage.
    ``keys``: only these entries (those the learner reads, where stored), at half the cost.

    TorchRL's ``sample`` adds locks, a storage slice, collation and an empty transform pass
    per call, about 0.1 ms, as much as the indexing. Buffers for which those steps do
    something (a ``_sample`` of their own such as HER's relabelling, a sample unit,
    prefetching, generation tracking, a sample-time transform) take their own ``sample``.
    """
    batch_size = replay._batch_size if batch_size is None else batch_size
    if batch_size is None or not _plain_draw(replay):
        data = replay.sample(batch_size)
        return data if keys is None else data.select(*keys, "index", strict=False)
    index, _ = replay._sampler.sample(replay._storage, batch_size)
    stored = replay._storage._storage
    data = (stored if keys is None else stored.select(*keys, strict=False))[index]
    data.set("index", index)
    return data


def _plain_draw(replay: ReplayBuffer) -> bool:
    kind, storage, transform = type(replay), replay._storage, replay._transform
    parts = transform.transforms if isinstance(transform, Compose) else [transform]
    return (
        kind.sample is TensorDictReplayBuffer.sample
        and kind._sample is TensorDictReplayBuffer._sample
        and replay._sample_unit is None
        and not replay._prefetch
        and not replay._writer.tracks_generations
        and replay._collate_fn is _collate_id
        and type(replay._sampler)._set_sample_names is Sampler._set_sample_names
        and isinstance(storage, TensorStorage)
        and is_tensor_collection(storage._storage)
        and storage._storage.ndim == 1
        # transforms that say they act at write time alone (BackStep, TwinFilter) are no-ops here
        and all(part is None or getattr(part, "write_time_only", False) for part in parts)
    )


class SingleBufferReplay(Replay):
    """A scheme over one TorchRL buffer ``forward_replay`` (R_f): its persistence."""

    forward_replay: ReplayBuffer
    keys: list[NestedKey] | None = None  # the entries sampled (``draw``); None: all

    def sample(self) -> TensorDictBase:
        return draw(self.forward_replay, keys=self.keys)

    def state_dict(self) -> dict[str, Any]:
        return {"forward_replay": buffer_state(self.forward_replay)}

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        load_buffer_state(self.forward_replay, state_dict["forward_replay"])
