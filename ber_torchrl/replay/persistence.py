"""Compact replay-buffer checkpoints.

``ReplayBuffer.state_dict`` of a ``LazyTensorStorage`` holds the whole preallocated capacity
(10^6 slots by default), most of it empty. These two functions keep only the filled slots
and write them back without the buffer's write-time transform (R_b's BackStep must not run
again on twins it already made). TorchRL offers no call for this, so they reach the buffer's
storage, writer and sampler (its public properties).
"""

from __future__ import annotations

from typing import Any

import torch
from torchrl.data import ReplayBuffer


def buffer_state(replay: ReplayBuffer) -> dict[str, Any]:
    """The filled part of the storage, the writer's cursor and the sampler's state."""
    size = len(replay)
    return {
        "data": replay.storage[:size].clone() if size else None,
        "writer": replay.writer.state_dict(),
        "sampler": replay.sampler.state_dict(),
    }


def load_buffer_state(replay: ReplayBuffer, state: dict[str, Any]) -> None:
    """Refill an empty buffer from :func:`buffer_state`, bypassing its transforms."""
    if len(replay):
        raise ValueError("load_buffer_state needs an empty replay buffer")
    if state["data"] is not None:
        rows = torch.arange(state["data"].shape[0], device="cpu")  # indices, as the samplers'
        replay.storage.set(rows, state["data"])
    replay.writer.load_state_dict(state["writer"])
    replay.sampler.load_state_dict(state["sampler"])
