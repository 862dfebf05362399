"""Pick the learner that a name (``algo.base``) gives, for the env's action space."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from torchrl.envs import EnvBase

from ber_torchrl.learners.actor_critic import make_ddpg, make_sac, make_td3
from ber_torchrl.learners.base import Learner
from ber_torchrl.learners.dqn import make_dqn
from ber_torchrl.learners.ppo import make_ppo

#: name -> factory; each takes the env and its own hyperparameters as keyword arguments.
LEARNERS: dict[str, Callable[..., Learner]] = {
    "dqn": make_dqn,
    "ddpg": make_ddpg,
    "td3": make_td3,
    "sac": make_sac,
    "ppo": make_ppo,
}


def action_space(env: EnvBase) -> str:
    """``"discrete"`` or ``"continuous"``, as the env's action spec says."""
    return env.full_action_spec_unbatched["action"].domain


def make_learner(env: EnvBase, base: str, compile: bool = False, **hyperparameters: Any) -> Learner:
    """The learner ``base`` (a key of :data:`LEARNERS`) for ``env``, built from the factory's
    own ``hyperparameters``; ``compile``: torch.compile the loss forward at its first update."""
    if base not in LEARNERS:
        raise ValueError(f"unknown learner {base!r}; expected one of {sorted(LEARNERS)}")
    learner = LEARNERS[base](env, **hyperparameters)
    learner.compile = compile
    return learner
