"""Environments: the bit-flip game and the soft snake robot, as TorchRL envs, and what an env
of one's own answers (``reversible``: BER's contract; ``protocols``: the loop's).

The names load on first use (``ber_torchrl.lazy``): the config imports the torch-free
defaults of ``snake_task`` and ``physics.params`` without loading torch.
"""

from ber_torchrl.lazy import lazy_exports

_EXPORTS = {
    "BitFlipEnv": "ber_torchrl.envs.bitflip",
    "BodyView": "ber_torchrl.envs.protocols",
    "Curriculum": "ber_torchrl.envs.protocols",
    "EpisodeMetrics": "ber_torchrl.envs.protocols",
    "GoalGymEnv": "ber_torchrl.envs.goal_gym",
    "Trainable": "ber_torchrl.envs.protocols",
    "ReversibleEnv": "ber_torchrl.envs.reversible",
    "check_reversible": "ber_torchrl.envs.reversible",
    "SoftSnakeEnv": "ber_torchrl.envs.snake",
    "snake_policy_input": "ber_torchrl.envs.snake",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
