"""Environments: the bit-flip game and the soft snake robot, as TorchRL envs."""

from ber_torchrl.envs.bitflip import BitFlipEnv
from ber_torchrl.envs.reversible import ReversibleEnv, check_reversible

__all__ = ["BitFlipEnv", "ReversibleEnv", "check_reversible"]
