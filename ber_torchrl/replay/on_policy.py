"""The on-policy batch of PPO: the latest epoch's trials, with GAE advantages."""

from __future__ import annotations

from typing import Any

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.data import SamplerWithoutReplacement, TensorDictReplayBuffer

from ber_torchrl.replay.base import SingleBufferReplay, lazy_storage
from ber_torchrl.replay.transitions import valid_transitions


class OnPolicyReplay(SingleBufferReplay):
    """Holds only trials of the current policy: the first ``extend`` after a ``sample``
    replaces the batch, so the trials of a warm-up (no updates, the policy unchanged) add up
    into the first batch instead of being thrown away.

    Advantages are computed on the whole ``[B, T]`` rollout (GAE reads its done flags)
    before the steps after each row's first episode are dropped. Minibatches are drawn
    without replacement; :meth:`updates` is how many make ``passes`` over the batch. The
    batch is stored on the trials' device.
    """

    def __init__(
        self,
        advantage: TensorDictModuleBase,
        capacity: int,
        batch_size: int,
        passes: int,
    ) -> None:
        self.advantage = advantage
        self.passes = passes
        self.forward_replay = TensorDictReplayBuffer(
            storage=lazy_storage(capacity),
            sampler=SamplerWithoutReplacement(),
            batch_size=batch_size,
        )
        self.consumed = False  # sampled from since the last extend: the policy has moved

    def sample(self) -> TensorDictBase:
        self.consumed = True
        return self.forward_replay.sample()

    def extend(self, trajectory: TensorDictBase) -> None:
        with torch.no_grad():
            self.advantage(trajectory)
        if self.consumed:
            self.forward_replay.empty()
            self.consumed = False
        self.forward_replay.extend(valid_transitions(trajectory))

    def updates(self, default: int) -> int:
        """Minibatch steps for ``passes`` passes over the current batch (not ``default``)."""
        batch_size = self.forward_replay.batch_size
        return self.passes * -(-len(self.forward_replay) // batch_size)

    def state_dict(self) -> dict[str, Any]:
        return {**super().state_dict(), "consumed": self.consumed}

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        super().load_state_dict(state_dict)
        self.consumed = state_dict.get("consumed", True)  # before: every extend replaced
