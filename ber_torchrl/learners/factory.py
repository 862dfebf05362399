"""Pick the learner that ``algo.base`` names."""

from __future__ import annotations

from torchrl.envs import EnvBase

from ber_torchrl.config import AlgoConfig
from ber_torchrl.learners.actor_critic import make_ddpg, make_sac, make_td3
from ber_torchrl.learners.base import Learner
from ber_torchrl.learners.dqn import make_dqn
from ber_torchrl.learners.ppo import make_ppo

_FACTORIES = {
    "dqn": make_dqn,
    "ddpg": make_ddpg,
    "td3": make_td3,
    "sac": make_sac,
    "ppo": make_ppo,
}


def make_learner(env: EnvBase, algo: AlgoConfig, action_space: str, epochs: int) -> Learner:
    learner = _FACTORIES[algo.resolved_base(action_space)](env, algo, epochs)
    learner.compile = algo.compile
    return learner
