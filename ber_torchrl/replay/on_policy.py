"""The on-policy batch of PPO: the latest epoch's trials, with GAE advantages."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.data import LazyTensorStorage, SamplerWithoutReplacement, TensorDictReplayBuffer

from ber_torchrl.replay.base import SingleBufferReplay
from ber_torchrl.trials import valid_transitions


class OnPolicyReplay(SingleBufferReplay):
    """Holds only the newest trials; each ``extend`` replaces the batch.

    Advantages are computed on the whole ``[B, T]`` rollout (GAE reads its done flags)
    before the steps after each row's first episode are dropped. Minibatches are drawn
    without replacement; :meth:`updates` is how many make ``passes`` over the batch.
    """

    def __init__(
        self, advantage: TensorDictModuleBase, capacity: int, batch_size: int, passes: int
    ) -> None:
        self.advantage = advantage
        self.passes = passes
        self.forward_replay = TensorDictReplayBuffer(
            storage=LazyTensorStorage(capacity),
            sampler=SamplerWithoutReplacement(),
            batch_size=batch_size,
        )

    def extend(self, trajectory: TensorDictBase) -> None:
        with torch.no_grad():
            self.advantage(trajectory)
        self.forward_replay.empty()
        self.forward_replay.extend(valid_transitions(trajectory))

    def updates(self, default: int) -> int:
        """Minibatch steps for ``passes`` passes over the current batch (not ``default``)."""
        batch_size = self.forward_replay.batch_size
        return self.passes * -(-len(self.forward_replay) // batch_size)
