"""The plain-PyTorch floor of ``roofline.py``: our learners' maths written directly in torch.

What ours costs above the arithmetic it must do: the same layer sizes, fused Adam and loss
maths as the library's learners, on tensor buffers holding a copy of our replay's
transitions, sampled with ``torch.randint``. ``step(batch, optimize=False)`` is the
arithmetic alone (forward and backward, no optimiser step, no target update).
"""

from __future__ import annotations

import copy
import math
from functools import partial, reduce

import torch
import torch.nn.functional as F
from torch import nn

from ber_torchrl.config import AlgoConfig
from ber_torchrl.learners.base import adam, obs_action_dims
from ber_torchrl.replay.base import Replay
from ber_torchrl.replay.ber_replay import BERReplay

# -- plain PyTorch: a tensor buffer ---------------------------------------------------------


class TensorBuffer:
    """Preallocated tensors of the keys a plain update reads, sampled with ``torch.randint``."""

    def __init__(self, stored, input_keys: list[str]) -> None:
        keys = {"action": "action", "reward": ("next", "reward")}
        keys.update({key: key for key in input_keys})
        keys.update({f"next_{key}": ("next", key) for key in input_keys})
        self.data = {name: stored[key].clone() for name, key in keys.items()}
        self.data["terminated"] = stored["next", "terminated"].float()
        self.size = len(stored)

    def sample(self, n: int) -> dict[str, torch.Tensor]:
        index = torch.randint(self.size, (n,))
        return {name: tensor[index] for name, tensor in self.data.items()}


class TwoBufferDraw:
    """BER's S_t in plain torch: each draw from R_b w.p. ``p``, from R_f otherwise."""

    def __init__(self, forward: TensorBuffer, backward: TensorBuffer, p: float) -> None:
        self.forward, self.backward, self.p = forward, backward, p

    def sample(self, n: int) -> dict[str, torch.Tensor]:
        k = int((torch.rand(n) < self.p).sum())
        parts = self.backward.sample(k), self.forward.sample(n - k)
        return {name: torch.cat([part[name] for part in parts]) for name in parts[0]}


def plain_sampler(replay: Replay, input_keys: list[str]) -> TensorBuffer | TwoBufferDraw:
    """The transitions of our filled replay, copied into tensor buffers."""

    def copied(buffer) -> TensorBuffer:
        return TensorBuffer(buffer.storage[: len(buffer)], input_keys)

    forward = copied(replay.forward_replay)
    if isinstance(replay, BERReplay):
        return TwoBufferDraw(forward, copied(replay.backward_replay), replay.p_backward)
    return forward


# -- plain PyTorch: the updates -------------------------------------------------------------


def mlp(n_in: int, n_out: int, hidden: list[int]) -> nn.Sequential:
    layers, width = [], n_in
    for size in hidden:
        layers += [nn.Linear(width, size), nn.ReLU()]
        width = size
    return nn.Sequential(*layers, nn.Linear(width, n_out))


def frozen_copy(net: nn.Module) -> nn.Module:
    return copy.deepcopy(net).requires_grad_(False)


def polyak(net: nn.Module, target: nn.Module, tau: float) -> None:
    with torch.no_grad():
        torch._foreach_lerp_(list(target.parameters()), list(net.parameters()), tau)


def backward_step(loss: torch.Tensor, optimizer: torch.optim.Optimizer, optimize: bool) -> None:
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    if optimize:
        optimizer.step()


class PlainLearner:
    """What the plain updates share: s ⊙ g from the raw keys (the env's goal conditioner's
    own function, as ours computes it in every forward), γ, τ, the sizes."""

    def __init__(self, env, config: AlgoConfig) -> None:
        conditioner = env.goal_conditioner()
        self.condition, self.input_keys = conditioner.module, list(conditioner.in_keys)
        self.obs_dim = env.observation_spec[env.observation_key].shape[-1]
        self.gamma, self.tau, self.hidden = config.gamma, config.tau, list(config.hidden_sizes)

    def inputs(self, batch: dict, prefix: str = "") -> torch.Tensor:
        return self.condition(*(batch[prefix + key] for key in self.input_keys))

    def target(self, batch: dict, next_value: torch.Tensor) -> torch.Tensor:
        return batch["reward"] + self.gamma * (1 - batch["terminated"]) * next_value


class PlainDQN(PlainLearner):
    """Double DQN, MSE, a Polyak step per update: ours' DQNLoss + SoftUpdate."""

    def __init__(self, env, config: AlgoConfig) -> None:
        super().__init__(env, config)
        n_actions = env.full_action_spec_unbatched["action"].n
        self.q = mlp(self.obs_dim, n_actions, self.hidden)
        self.q_target = frozen_copy(self.q)
        self.optimizer = adam(self.q.parameters(), config.lr)

    def step(self, batch: dict, optimize: bool = True) -> None:
        obs, next_obs = self.inputs(batch), self.inputs(batch, "next_")
        with torch.no_grad():
            best = self.q(next_obs).argmax(-1, keepdim=True)
            target = self.target(batch, self.q_target(next_obs).gather(-1, best))
        q = self.q(obs).gather(-1, batch["action"].unsqueeze(-1))
        backward_step(F.mse_loss(q, target), self.optimizer, optimize)
        if optimize:
            polyak(self.q, self.q_target, self.tau)


class PlainActorCritic(PlainLearner):
    """Q critics on (s ⊙ g, a), their targets and optimiser, and the actor's sizes."""

    def __init__(self, env, config: AlgoConfig, critics: int, actor_outputs: int) -> None:
        super().__init__(env, config)
        _, self.act_dim = obs_action_dims(env)
        space = env.full_action_spec_unbatched["action"].space
        self.scale, self.shift = (space.high - space.low) / 2, (space.high + space.low) / 2
        n_in = self.obs_dim + self.act_dim
        self.actor = mlp(self.obs_dim, actor_outputs * self.act_dim, self.hidden)
        self.critics = nn.ModuleList(mlp(n_in, 1, self.hidden) for _ in range(critics))
        self.critics_target = frozen_copy(self.critics)
        self.critic_optimizer = adam(self.critics.parameters(), config.lr)

    def min_q(self, critics: nn.ModuleList, obs: torch.Tensor, action: torch.Tensor):
        x = torch.cat([obs, action], -1)
        return reduce(torch.minimum, (critic(x) for critic in critics))

    def critic_loss(self, obs: torch.Tensor, batch: dict, target: torch.Tensor) -> torch.Tensor:
        x = torch.cat([obs, batch["action"]], -1)
        return sum(F.mse_loss(critic(x), target) for critic in self.critics)


class PlainTD3(PlainActorCritic):
    """TD3 (twin critics, target smoothing, actor and targets every ``delay`` updates) or,
    with one critic, no smoothing and no delay, DDPG; a tanh actor into the bounds."""

    def __init__(self, env, config, critics=2, delay=None, smoothing=(0.2, 0.5)) -> None:
        super().__init__(env, config, critics, actor_outputs=1)
        self.actor_target = frozen_copy(self.actor)
        learner = config.ddpg if critics == 1 else config.td3  # DDPG's settings, or TD3's
        self.actor_optimizer = adam(self.actor.parameters(), learner.actor_lr)
        self.delay = config.td3.policy_delay if delay is None else delay
        self.smoothing, self.updates = smoothing, 0

    def act(self, actor: nn.Module, obs: torch.Tensor) -> torch.Tensor:
        return self.scale * torch.tanh(actor(obs)) + self.shift

    def step(self, batch: dict, optimize: bool = True) -> None:
        obs, next_obs = self.inputs(batch), self.inputs(batch, "next_")
        with torch.no_grad():
            next_action = self.act(self.actor_target, next_obs)
            if self.smoothing is not None:
                sigma, clip = self.smoothing
                noise = (torch.randn_like(next_action) * sigma).clamp(-clip, clip)
                low, high = self.shift - self.scale, self.shift + self.scale
                next_action = (next_action + noise).clamp(low, high)
            target = self.target(batch, self.min_q(self.critics_target, next_obs, next_action))
        backward_step(self.critic_loss(obs, batch, target), self.critic_optimizer, optimize)
        self.updates += 1
        if self.updates % self.delay:
            return
        q = self.critics[0](torch.cat([obs, self.act(self.actor, obs)], -1))
        backward_step(-q.mean(), self.actor_optimizer, optimize)
        if optimize:
            polyak(self.actor, self.actor_target, self.tau)
            polyak(self.critics, self.critics_target, self.tau)


PlainDDPG = partial(PlainTD3, critics=1, delay=1, smoothing=None)

#: NormalParamExtractor's scale: softplus(x + b) + 0.01, 1 at x = 0 (biased_softplus_1.0).
SCALE_MIN = 0.01
SCALE_BIAS = math.log(math.expm1(1.0 - SCALE_MIN))


class PlainSAC(PlainActorCritic):
    """SAC v2: twin critics, a tanh-Gaussian actor, α learned towards −dim(a); the actor and
    α share one backward and one optimiser (the actor at ``actor_lr``, α at ``lr``)."""

    def __init__(self, env, config: AlgoConfig) -> None:
        super().__init__(env, config, critics=2, actor_outputs=2)
        self.log_alpha = torch.zeros((), requires_grad=True)
        self.target_entropy = -float(self.act_dim)
        groups = [{"params": self.actor.parameters(), "lr": config.sac.actor_lr}]
        self.actor_optimizer = adam(groups + [{"params": [self.log_alpha]}], config.lr)

    def sample(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """A reparametrised action in the bounds and its log-density (TanhNormal's maths)."""
        loc, raw_scale = self.actor(obs).chunk(2, -1)
        scale = F.softplus(raw_scale + SCALE_BIAS) + SCALE_MIN
        noise = torch.randn_like(loc)
        u = loc + scale * noise
        log_normal = -0.5 * noise.pow(2) - scale.log() - 0.5 * math.log(2 * math.pi)
        log_tanh = 2 * (math.log(2) - u - F.softplus(-2 * u))  # log(1 − tanh(u)²)
        log_prob = (log_normal - log_tanh - self.scale.log()).sum(-1, keepdim=True)
        return self.scale * torch.tanh(u) + self.shift, log_prob

    def step(self, batch: dict, optimize: bool = True) -> None:
        obs, next_obs = self.inputs(batch), self.inputs(batch, "next_")
        alpha = self.log_alpha.detach().exp()
        with torch.no_grad():
            next_action, next_log_prob = self.sample(next_obs)
            next_q = self.min_q(self.critics_target, next_obs, next_action)
            target = self.target(batch, next_q - alpha * next_log_prob)
        backward_step(self.critic_loss(obs, batch, target), self.critic_optimizer, optimize)
        action, log_prob = self.sample(obs)
        actor_loss = (alpha * log_prob - self.min_q(self.critics, obs, action)).mean()
        alpha_loss = -(self.log_alpha * (log_prob.detach() + self.target_entropy)).mean()
        backward_step(actor_loss + alpha_loss, self.actor_optimizer, optimize)
        if optimize:
            polyak(self.critics, self.critics_target, self.tau)


PLAIN = {"dqn": PlainDQN, "ddpg": PlainDDPG, "td3": PlainTD3, "sac": PlainSAC}
