"""Environments: the bit-flip game and the soft snake robot, as TorchRL envs.

The names load on first use (``ber_torchrl.lazy``): the config imports the torch-free
defaults of ``snake_task`` and ``physics.params`` without loading torch.
"""

from ber_torchrl.lazy import lazy_exports

_EXPORTS = {
    "BitFlipEnv": "ber_torchrl.envs.bitflip",
    "ReversibleEnv": "ber_torchrl.envs.reversible",
    "check_reversible": "ber_torchrl.envs.reversible",
    "SoftSnakeEnv": "ber_torchrl.envs.snake",
    "snake_policy_input": "ber_torchrl.envs.snake",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
