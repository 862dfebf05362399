"""R_f alone (no BER): the valid steps of each trial into one TorchRL buffer, sampled
uniformly (``replay=uniform``) or relabelled by HER (``replay=her``, a
:class:`~ber_torchrl.replay.her.GoalHERReplayBuffer`)."""

from __future__ import annotations

from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import ReplayBuffer

from ber_torchrl.replay.base import SingleBufferReplay
from ber_torchrl.replay.transitions import valid_transitions


class ForwardReplay(SingleBufferReplay):
    """One replay R_f fed with the valid steps of each trial."""

    def __init__(
        self, replay: ReplayBuffer, keys: list[NestedKey] | None = None, fast: bool = True
    ) -> None:
        self.forward_replay = replay
        self.keys = keys  # sample only these entries (``Learner.in_keys``); None: all
        self.fast = fast  # False: TorchRL's ``sample``, not a draw from the storage

    def extend(self, trajectory: TensorDictBase) -> None:
        self.forward_replay.extend(valid_transitions(trajectory))
