"""Environments: the bit-flip game and the soft snake robot, as TorchRL envs."""

from ber_torchrl.envs.bitflip import BitFlipEnv
from ber_torchrl.envs.reversible import ReversibleEnv, check_reversible
from ber_torchrl.envs.snake import SoftSnakeEnv, snake_policy_input

__all__ = ["BitFlipEnv", "ReversibleEnv", "SoftSnakeEnv", "check_reversible", "snake_policy_input"]
