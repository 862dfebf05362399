"""Pick the learner that ``algo.base`` names, for the env's action space."""

from __future__ import annotations

from torchrl.envs import EnvBase

from ber_torchrl.config import AlgoConfig
from ber_torchrl.learners.actor_critic import make_ddpg, make_sac, make_td3
from ber_torchrl.learners.base import Learner
from ber_torchrl.learners.dqn import make_dqn
from ber_torchrl.learners.ppo import make_ppo

_CONTINUOUS = {"ddpg": make_ddpg, "td3": make_td3, "sac": make_sac, "ppo": make_ppo}


def action_space(env: EnvBase) -> str:
    """``"discrete"`` or ``"continuous"``, as the env's action spec says."""
    return env.full_action_spec_unbatched["action"].domain


def make_learner(env: EnvBase, algo: AlgoConfig, epochs: int) -> Learner:
    """The learner for ``env``; ``epochs`` (the run's length) bounds DQN's ε annealing."""
    base = algo.resolved_base(action_space(env))
    learner = make_dqn(env, algo, epochs) if base == "dqn" else _CONTINUOUS[base](env, algo)
    learner.compile = algo.compile
    return learner
