"""Continuous-action learners from TorchRL parts: DDPG, TD3 and SAC.

All three share the networks' shape: an actor on s ⊙ g and Q critics on (s ⊙ g, a), each
behind the env's goal conditioner ⊙, so relabelled goals (HER, BER) reach them fresh.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict.nn import NormalParamExtractor, TensorDictModule, TensorDictSequential
from torchrl.envs import EnvBase
from torchrl.modules import (
    AdditiveGaussianModule,
    ProbabilisticActor,
    TanhModule,
    TanhNormal,
    ValueOperator,
)
from torchrl.objectives import DDPGLoss, LossModule, SACLoss, TD3Loss

from ber_torchrl.learners.base import Learner, adam, make_mlp, obs_action_dims, soft_update
from ber_torchrl.learners.direct import DirectDDPG, DirectSAC, DirectTD3


def _critic(env: EnvBase, hidden_sizes: Sequence[int]) -> TensorDictSequential:
    obs_dim, act_dim = obs_action_dims(env)
    net = make_mlp(obs_dim + act_dim, 1, hidden_sizes, env.device)
    q = ValueOperator(net, in_keys=[env.observation_key, "action"])
    return TensorDictSequential(env.goal_conditioner(), q)


def _deterministic_actor(env: EnvBase, hidden_sizes: Sequence[int]) -> TensorDictSequential:
    """a = tanh-squashed MLP(s ⊙ g), within the action bounds."""
    obs_dim, act_dim = obs_action_dims(env)
    spec = env.full_action_spec_unbatched["action"]
    mlp = make_mlp(obs_dim, act_dim, hidden_sizes, env.device)
    net = TensorDictModule(mlp, [env.observation_key], ["raw_action"])
    squash = TanhModule(["raw_action"], ["action"], spec=spec)
    return TensorDictSequential(env.goal_conditioner(), net, squash)


#: The Gaussian noise's state, a setting (``Learner.settings``): ``sigma`` is constant here.
NOISE_SETTINGS = ("sigma_init", "sigma_end", "sigma", "mean", "std")


def _gaussian_exploration(env: EnvBase, sigma: float) -> AdditiveGaussianModule:
    spec = env.full_action_spec_unbatched["action"]
    return AdditiveGaussianModule(
        spec, sigma_init=sigma, sigma_end=sigma, safe=True, device=env.device
    )


def _learner(
    loss: LossModule,
    policy,
    explore_policy,
    *,
    lr: float,
    actor_lr: float,
    gamma: float,
    tau: float,
    exploration=None,
    fast: bool = True,
) -> Learner:
    """Adam with the actor at ``actor_lr`` and the critics (and SAC's α) at ``lr``."""
    actor, rest = [], []
    for name, parameter in loss.named_parameters():
        (actor if name.startswith("actor_network") else rest).append(parameter)
    optimizer = adam([{"params": actor, "lr": actor_lr}, {"params": rest}], lr=lr)
    loss.make_value_estimator(gamma=gamma)
    return Learner(
        policy=policy,
        explore_policy=explore_policy,
        loss=loss,
        target_updater=soft_update(loss, tau, fast),
        optimizer=optimizer,
        exploration=exploration,
    )


def make_ddpg(
    env: EnvBase,
    *,
    hidden_sizes: Sequence[int],
    lr: float,
    actor_lr: float,
    gamma: float,
    tau: float,
    noise_sigma: float,
    fast: bool = True,
) -> Learner:
    """DDPG (Lillicrap et al. 2016) with Gaussian action noise of std ``noise_sigma``; the
    critic learns at ``lr``, the actor at ``actor_lr``, the targets by Polyak steps ``tau``;
    ``fast=False``: TorchRL's public path (the loss's ``forward``, ``SoftUpdate``)."""
    actor = _deterministic_actor(env, hidden_sizes)
    loss = DDPGLoss(actor, _critic(env, hidden_sizes), delay_actor=True, delay_value=True)
    explore = TensorDictSequential(actor, _gaussian_exploration(env, noise_sigma))
    learner = _learner(
        loss, actor, explore, lr=lr, actor_lr=actor_lr, gamma=gamma, tau=tau, fast=fast
    )
    learner.direct = DirectDDPG(loss) if fast else None  # DDPGLoss's maths on the tensors
    learner.settings += NOISE_SETTINGS
    return learner


def make_td3(
    env: EnvBase,
    *,
    hidden_sizes: Sequence[int],
    lr: float,
    actor_lr: float,
    gamma: float,
    tau: float,
    noise_sigma: float,
    policy_delay: int,
    fast: bool = True,
) -> Learner:
    """TD3 (Fujimoto et al. 2018): twin critics and target-policy smoothing (TorchRL's
    TD3Loss), and the actor and targets updated every ``policy_delay`` critic updates."""
    actor = _deterministic_actor(env, hidden_sizes)
    spec = env.full_action_spec_unbatched["action"]
    loss = TD3Loss(actor, _critic(env, hidden_sizes), action_spec=spec, num_qvalue_nets=2)
    explore = TensorDictSequential(actor, _gaussian_exploration(env, noise_sigma))
    learner = _learner(
        loss, actor, explore, lr=lr, actor_lr=actor_lr, gamma=gamma, tau=tau, fast=fast
    )
    learner.direct = DirectTD3(loss) if fast else None  # TD3Loss's maths on the tensors
    learner.settings += NOISE_SETTINGS
    learner.policy_delay = policy_delay
    return learner


def tanh_gaussian_actor(
    env: EnvBase, hidden_sizes: Sequence[int], return_log_prob: bool = False
) -> ProbabilisticActor:
    """A stochastic actor on s ⊙ g: a Gaussian squashed into the action bounds (SAC, PPO)."""
    obs_dim, act_dim = obs_action_dims(env)
    spec = env.full_action_spec_unbatched["action"]
    mlp = make_mlp(obs_dim, 2 * act_dim, hidden_sizes, env.device)
    net = TensorDictModule(
        torch.nn.Sequential(mlp, NormalParamExtractor()),
        [env.observation_key],
        ["loc", "scale"],
    )
    return ProbabilisticActor(
        TensorDictSequential(env.goal_conditioner(), net),
        in_keys=["loc", "scale"],
        spec=spec,
        distribution_class=TanhNormal,
        distribution_kwargs={"low": spec.space.low, "high": spec.space.high},
        return_log_prob=return_log_prob,
    )


def make_sac(
    env: EnvBase,
    *,
    hidden_sizes: Sequence[int],
    lr: float,
    actor_lr: float,
    gamma: float,
    tau: float,
    fast: bool = True,
) -> Learner:
    """SAC (Haarnoja et al. 2018): a tanh-Gaussian actor; exploration is its own sampling."""
    actor = tanh_gaussian_actor(env, hidden_sizes)
    spec = env.full_action_spec_unbatched["action"]
    loss = SACLoss(actor, _critic(env, hidden_sizes), num_qvalue_nets=2, action_spec=spec)
    learner = _learner(
        loss, actor, actor, lr=lr, actor_lr=actor_lr, gamma=gamma, tau=tau, fast=fast
    )
    learner.direct = DirectSAC(loss) if fast else None  # SACLoss's maths on the tensors
    return learner


def q_critics(loss: LossModule) -> list[tuple[TensorDictSequential, object]] | None:
    """The (network, parameters) of each Q(s, a) critic of an actor-critic loss: one for
    DDPG, the ensemble for TD3 and SAC; None for a loss without one (PPO's critic is a state
    value). Use as ``with params.to_module(network): network(td)``."""
    if isinstance(loss, DDPGLoss):
        return [(loss.value_network, loss.value_network_params)]
    if isinstance(loss, TD3Loss | SACLoss):
        params = loss.qvalue_network_params
        return [(loss.qvalue_network, params[i]) for i in range(params.shape[0])]
    return None
