"""The learners' own settings, one dataclass each, nested under ``algo.<base>``.

Each names its factory by ``_target_`` (which ``build.learner_from_config`` instantiates) and
holds the keyword arguments only that learner takes; the keys every learner shares
(``algo.hidden_sizes``, ``algo.gamma``, ``algo.lr``, ``algo.tau``) stay on ``algo``, and a
factory gets those its signature names. A learner of one's own needs no dataclass:
``algo.learner`` holds its ``_target_`` and arguments (docs/own_learner.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from ber_torchrl.config.checks import require, require_probability


@dataclass
class DQNConfig:
    """DQN: ε of the ε-greedy policy, annealed linearly over ``eps_decay_epochs`` epochs."""

    _target_: str = "ber_torchrl.learners.dqn.make_dqn"
    eps_start: float = 1.0
    eps_end: float = 0.05
    eps_decay_epochs: int = 300  # bounded by the run's epochs

    def __post_init__(self) -> None:
        require_probability(self.eps_start, "algo.dqn.eps_start")
        require_probability(self.eps_end, "algo.dqn.eps_end")
        require(self.eps_decay_epochs >= 1, "algo.dqn.eps_decay_epochs", "must be >= 1")


@dataclass
class DDPGConfig:
    """DDPG: the actor's learning rate (``algo.lr`` is the critic's) and its action noise."""

    key: ClassVar[str] = "algo.ddpg"  # where its errors point
    _target_: str = "ber_torchrl.learners.actor_critic.make_ddpg"
    actor_lr: float = 1e-3
    noise_sigma: float = 0.2  # std of the Gaussian action noise

    def __post_init__(self) -> None:
        require(self.actor_lr > 0, f"{self.key}.actor_lr", f"must be > 0, got {self.actor_lr}")
        require(self.noise_sigma >= 0, f"{self.key}.noise_sigma", "must be >= 0")


@dataclass
class TD3Config(DDPGConfig):
    """TD3: DDPG's settings, and the critic updates per actor and target update."""

    key: ClassVar[str] = "algo.td3"
    _target_: str = "ber_torchrl.learners.actor_critic.make_td3"
    policy_delay: int = 2  # Fujimoto et al. 2018

    def __post_init__(self) -> None:
        super().__post_init__()
        require(
            self.policy_delay >= 1,
            "algo.td3.policy_delay",
            f"must be >= 1, got {self.policy_delay}",
        )


@dataclass
class SACConfig:
    """SAC: the actor's learning rate (``algo.lr`` is the critics' and α's)."""

    _target_: str = "ber_torchrl.learners.actor_critic.make_sac"
    actor_lr: float = 1e-3

    def __post_init__(self) -> None:
        require(self.actor_lr > 0, "algo.sac.actor_lr", f"must be > 0, got {self.actor_lr}")


@dataclass
class PPOConfig:
    """PPO's own settings (its batch is each epoch's trials, not a replay:
    ``minibatch_size`` and ``passes`` are the on-policy batch's)."""

    _target_: str = "ber_torchrl.learners.ppo.make_ppo"
    lr: float = 3e-4
    minibatch_size: int = 64
    passes: int = 10  # passes over each epoch's batch
    clip_epsilon: float = 0.2  # clipping of the probability ratio
    gae_lambda: float = 0.95  # λ of the advantage estimate
    entropy_coef: float = 1e-3  # weight of the entropy bonus

    def __post_init__(self) -> None:
        require(self.lr > 0, "algo.ppo.lr", f"must be > 0, got {self.lr}")
        require(self.minibatch_size >= 1, "algo.ppo.minibatch_size", "must be >= 1")
        require(self.passes >= 1, "algo.ppo.passes", "must be >= 1")
        require(
            self.clip_epsilon > 0, "algo.ppo.clip_epsilon", f"must be > 0, got {self.clip_epsilon}"
        )
        require_probability(self.gae_lambda, "algo.ppo.gae_lambda")
