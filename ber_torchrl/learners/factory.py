"""Pick the learner that ``algo.base`` names."""

from __future__ import annotations

from torchrl.envs import EnvBase

from ber_torchrl.config import AlgoConfig
from ber_torchrl.learners.base import Learner
from ber_torchrl.learners.dqn import make_dqn

_FACTORIES = {"dqn": make_dqn}


def make_learner(env: EnvBase, algo: AlgoConfig, action_space: str, epochs: int) -> Learner:
    base = algo.resolved_base(action_space)
    if base not in _FACTORIES:
        raise NotImplementedError(f"algo.base={base!r} is not implemented yet")
    return _FACTORIES[base](env, algo, epochs)
