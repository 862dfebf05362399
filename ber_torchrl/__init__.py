"""ber_torchrl: Back-stepping Experience Replay on TorchRL.

What a user of BER needs, importable from the package itself::

    from ber_torchrl import BERReplay, BitFlipEnv, make_backward_replay, make_schedule

The names load on first use (PEP 562), so that ``python -m ber_torchrl.<tool> --help``
answers before torch is imported.
"""

from __future__ import annotations

from ber_torchrl.lazy import lazy_exports

#: name -> the module that defines it
_EXPORTS = {
    "BitFlipEnv": "ber_torchrl.envs.bitflip",
    "SoftSnakeEnv": "ber_torchrl.envs.snake",
    "ReversibleEnv": "ber_torchrl.envs.reversible",
    "check_reversible": "ber_torchrl.envs.reversible",
    "BackStep": "ber_torchrl.transforms.back_step",
    "BERReplay": "ber_torchrl.replay.ber_replay",
    "make_backward_replay": "ber_torchrl.replay.ber_replay",
    "make_her_replay": "ber_torchrl.replay.her",
    "make_schedule": "ber_torchrl.replay.schedules",
    "Config": "ber_torchrl.config",
    "train": "ber_torchrl.training",
}
__all__ = sorted(_EXPORTS)


__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
