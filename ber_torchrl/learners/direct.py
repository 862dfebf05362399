"""TorchRL's DQN, DDPG, TD3 and SAC losses computed on the batch's tensors, bit for bit.

For networks this small, the losses' ``forward`` spends more time cloning and re-keying
TensorDicts and swapping parameter sets into the networks than on the arithmetic
(docs/benchmarks.md, "Roofline"). These forwards take the loss module's own networks and
parameter sets (online, target, detached) and TorchRL's own pieces of maths
(``td0_return_estimate``, ``distance_loss``, the loss's reduction, the action selection of
``QValueModule``; the private ones through ``_torchrl_internals``), and call them in the
loss's order on the tensors they read, so the terms equal the loss module's exactly
(``tests/learners/test_direct.py``). They leave out what our training does not read: the
``td_error`` priority written into the batch and the loss's logged metadata.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn.functional as F
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictSequential
from tensordict.utils import NestedKey
from torch import nn
from torchrl.modules import QValueModule, TanhModule, TanhNormal
from torchrl.objectives import DDPGLoss, DQNLoss, LossModule, SACLoss, TD3Loss
from torchrl.objectives.sac import compute_rsample_log_prob
from torchrl.objectives.utils import distance_loss
from torchrl.objectives.value import TD0Estimator
from torchrl.objectives.value.functional import td0_return_estimate

from ber_torchrl import _torchrl_internals as internals

Terms = dict[str, torch.Tensor]


class Layers:
    """An MLP of ``Linear`` and ``ReLU`` layers run with a parameter set given per call,
    as ``to_module`` swaps one in, but without the swap. ``network`` holds the MLP; the
    loss's parameter sets are keyed by the MLP's path in it."""

    def __init__(self, mlp: nn.Sequential, network: nn.Module) -> None:
        if internals.reshapes_output(mlp):
            raise ValueError("Layers needs an MLP with one output dimension")
        self.ops: list = []
        for layer in mlp:
            if isinstance(layer, nn.Linear) and layer.bias is not None:
                self.ops.append(F.linear)
            elif type(layer) is nn.ReLU and not layer.inplace:
                self.ops.append(torch.relu)
            else:
                raise ValueError(f"Layers runs Linear and ReLU layers only, got {layer}")
        path = next(name for name, module in network.named_modules() if module is mlp)
        self.keys = [tuple(f"{path}.{name}".split(".")) for name, _ in mlp.named_parameters()]

    def params_in(self, params: TensorDictBase) -> list[torch.Tensor]:
        """This MLP's tensors in ``params``, one of the loss's parameter sets of ``network``."""
        return [params.get(key) for key in self.keys]

    def __call__(self, params: Sequence[torch.Tensor], *inputs: torch.Tensor) -> torch.Tensor:
        return self._run(F.linear, params, *inputs)

    def stacked(self, params: Sequence[torch.Tensor], *inputs: torch.Tensor) -> torch.Tensor:
        """The MLP of each parameter set stacked on the tensors' first dimension, ``[n, B,
        out]``: what ``torch.vmap`` over the sets computes, bit for bit (its batching rule
        turns each ``linear`` into a batched matmul and a bias add), without vmap's dispatch,
        which costs more than the matmuls at these sizes."""
        n = params[0].shape[0]
        inputs = tuple(x.expand(n, *x.shape) for x in inputs)  # as the losses expand them
        return self._run(_stacked_linear, params, *inputs)

    def _run(self, linear, params: Sequence[torch.Tensor], *inputs: torch.Tensor):
        x = torch.cat(inputs, -1) if len(inputs) > 1 else inputs[0]  # as torchrl's MLP
        i = 0
        for op in self.ops:
            if op is F.linear:
                x = linear(x, params[i], params[i + 1])
                i += 2
            else:
                x = op(x)
        return x


def _stacked_linear(x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor) -> torch.Tensor:
    """x W_iᵀ + b_i of each set i: ``[n, B, in]``, ``[n, out, in]``, ``[n, out]`` → ``[n, B,
    out]``."""
    return torch.matmul(x, weight.transpose(-1, -2)) + bias.unsqueeze(-2)


def _detached(params: Sequence[torch.Tensor]) -> list[torch.Tensor]:
    return [p.detach() for p in params]


def _conditioner(sequence: TensorDictSequential) -> tuple:
    """The goal conditioner ⊙ that heads each of our networks: its function and inputs."""
    head = sequence.module[0]
    if not isinstance(head, TensorDictModule) or len(head.out_keys) != 1:
        raise ValueError(f"expected the goal conditioner first, got {head}")
    return head.module, list(head.in_keys)


def _next(key: NestedKey) -> tuple:
    return ("next", *key) if isinstance(key, tuple) else ("next", key)


def _squash(module: TanhModule, x: torch.Tensor) -> torch.Tensor:
    """``TanhModule.forward`` of one entry, its operations in its order (it applies the
    affine map whenever ``non_trivial`` is a non-empty dict, as torchrl 0.15 does)."""
    key = module.out_keys[0]
    key = key if isinstance(key, str) else "_".join(key)
    x = x.tanh()
    if module.clamp:
        eps = torch.finfo(x.dtype).resolution
        x = x.clamp(-1 + eps, 1 - eps)
    if module.non_trivial:
        low, high = getattr(module, f"{key}_low"), getattr(module, f"{key}_high")
        x = low + (high - low) * (x + 1) / 2
    return x


class _Direct:
    """What the forwards share: the inputs s ⊙ g and s' ⊙ g, TD(0) targets, reduction."""

    def __init__(self, loss: LossModule, head: TensorDictSequential) -> None:
        estimator = loss.value_estimator
        if type(estimator) is not TD0Estimator or estimator.average_rewards:
            raise ValueError(f"a direct forward needs a plain TD(0) estimator, got {estimator}")
        self.loss = loss
        self.condition, self.inputs = _conditioner(head)
        self._built = False

    @property
    def in_keys(self) -> list[NestedKey]:
        """The batch entries the forward reads (a replay may sample only these)."""
        loss, keys = self.loss, self.loss.value_estimator.tensor_keys
        stepped = [keys.reward, keys.done, keys.terminated]
        return [
            *self.inputs,
            *map(_next, [*self.inputs, *stepped]),
            self.action_key,
            keys.steps_to_next_obs,
            loss.tensor_keys.priority_weight,
            *internals.loss_mask_keys(loss),
        ]

    def observations(self, batch: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
        now = self.condition(*(batch.get(key) for key in self.inputs))
        later = self.condition(*(batch.get(_next(key)) for key in self.inputs))
        return now, later

    def td0_target(self, batch: TensorDictBase, next_value: torch.Tensor) -> torch.Tensor:
        """``TD0Estimator.value_estimate`` with the next value given, squeezed."""
        estimator = self.loss.value_estimator
        keys = estimator.tensor_keys
        if batch.get(keys.steps_to_next_obs, None) is not None:
            raise ValueError("a direct forward takes one-step transitions only")
        reward = batch.get(("next", keys.reward))
        if estimator.gamma.device != reward.device:
            estimator.gamma = estimator.gamma.to(reward.device)
        done = batch.get(("next", keys.done))
        terminated = batch.get(("next", keys.terminated), default=done)
        target = td0_return_estimate(
            gamma=estimator.gamma, next_state_value=next_value, reward=reward, terminated=terminated
        )
        return target.squeeze(-1)

    def reduce(self, loss: torch.Tensor, batch: TensorDictBase) -> torch.Tensor:
        return internals.reduce_loss(self.loss, loss, batch)

    def __call__(self, batch: TensorDictBase, actor: bool = True) -> Terms:
        """The loss's terms; without ``actor``, the actor's term may be left out (an update
        that will not step the actor: TD3's delayed policy update)."""
        if not self._built:  # at the first update, after the learner has found its device
            self.build()
            self._built = True
        return self.terms(batch, actor)

    def build(self) -> None:
        """Look up the loss's parameter sets."""

    def terms(self, batch: TensorDictBase, actor: bool = True) -> Terms:
        raise NotImplementedError


class DirectDQN(_Direct):
    """``DQNLoss.forward`` (double DQN) of a Q-network ⊙ → MLP → ``QValueModule``."""

    def __init__(self, loss: DQNLoss) -> None:
        if not loss.double_dqn:
            raise ValueError("DirectDQN follows double DQN only")
        super().__init__(loss, loss.value_network)
        q_actor = loss.value_network.module[1]
        net, select = q_actor.module
        if not isinstance(select, QValueModule):
            raise ValueError(f"expected a QValueModule after the Q-network, got {select}")
        self.q, self.action_key = Layers(net.module, loss.value_network), loss.tensor_keys.action
        self.greedy = select.action_func_mapping[select.action_space]

    def build(self) -> None:
        self.q_online = self.q.params_in(self.loss.value_network_params)
        self.q_target = self.q.params_in(self.loss.target_value_network_params)

    def terms(self, batch: TensorDictBase, actor: bool = True) -> Terms:
        loss, q = self.loss, self.q
        obs, next_obs = self.observations(batch)
        action = batch.get(self.action_key)
        pred = internals.select_action_value(loss.action_space, action, q(self.q_online, obs))
        with torch.no_grad():  # the loss's next-state passes: online (.data) and target
            next_action = self.greedy(q(self.q_online, next_obs))
            next_q = q(self.q_target, next_obs)
            next_value = internals.select_action_value(
                loss.action_space, next_action, next_q, keepdim=True
            )
        target = self.td0_target(batch, next_value)
        return {"loss": self.reduce(distance_loss(pred, target, loss.loss_function), batch)}


class _DirectActorCritic(_Direct):
    """An actor ⊙ → MLP → ``TanhModule`` and critics ⊙ → MLP(·, a), as our factories build."""

    def __init__(self, loss: LossModule, critic: TensorDictSequential) -> None:
        super().__init__(loss, loss.actor_network)
        _, net, squash = loss.actor_network.module
        _, value = critic.module
        if not isinstance(squash, TanhModule):
            raise ValueError(f"expected the actor to end in a TanhModule, got {squash}")
        self.actor, self.squash = Layers(net.module, loss.actor_network), squash
        self.critic, self.action_key = Layers(value.module, critic), value.in_keys[1]

    def build(self) -> None:
        loss, critic = (
            self.loss,
            "value_network" if isinstance(self.loss, DDPGLoss) else "qvalue_network",
        )
        self.actor_online = self.actor.params_in(loss.actor_network_params)
        self.actor_target = self.actor.params_in(loss.target_actor_network_params)
        self.critic_online = self.critic.params_in(getattr(loss, f"{critic}_params"))
        self.critic_target = self.critic.params_in(getattr(loss, f"target_{critic}_params"))

    def policy(self, params: Sequence[torch.Tensor], obs: torch.Tensor) -> torch.Tensor:
        return _squash(self.squash, self.actor(params, obs))


class DirectDDPG(_DirectActorCritic):
    """``DDPGLoss.forward``."""

    def __init__(self, loss: DDPGLoss) -> None:
        if not (loss.delay_actor and loss.delay_value):
            raise ValueError("DirectDDPG needs target actor and target critic")
        super().__init__(loss, loss.value_network)

    def terms(self, batch: TensorDictBase, actor: bool = True) -> Terms:
        loss, critic = self.loss, self.critic
        obs, next_obs = self.observations(batch)
        # loss_value: Q(s, a) against r + γ (1 − terminated) Q'(s', μ'(s'))
        pred = critic(self.critic_online, obs, batch.get(self.action_key)).squeeze(-1)
        with torch.no_grad():
            next_action = self.policy(self.actor_target, next_obs)
            next_value = critic(self.critic_target, next_obs, next_action)
        target = self.td0_target(batch, next_value)
        loss_value = self.reduce(distance_loss(pred, target, loss.loss_function), batch)
        if not actor:
            return {"loss_value": loss_value}
        # loss_actor: −Q(s, μ(s)) through a detached critic
        action = self.policy(self.actor_online, obs)
        q = critic(_detached(self.critic_online), obs, action)
        return {"loss_actor": self.reduce(-q.squeeze(-1), batch), "loss_value": loss_value}


class DirectTD3(_DirectActorCritic):
    """``TD3Loss.forward``: its critics run as one batched pass over their stacked
    parameters (``Layers.stacked``), as the loss's ``torch.vmap`` runs them."""

    def __init__(self, loss: TD3Loss) -> None:
        if loss.deactivate_vmap:
            raise ValueError("DirectTD3 follows TD3Loss's vmap over the critics")
        super().__init__(loss, loss.qvalue_network)

    def ensemble(self, params, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Q_i(s, a) of every critic i whose parameters ``params`` stacks, ``[n, B]``."""
        return self.critic.stacked(params, obs, action).squeeze(-1)

    def terms(self, batch: TensorDictBase, actor: bool = True) -> Terms:
        loss = self.loss
        obs, next_obs = self.observations(batch)
        terms = {}
        if actor:  # loss_actor: −Q_1(s, μ(s)) through detached critics (draws nothing)
            action = self.policy(self.actor_online, obs)
            q = self.ensemble(_detached(self.critic_online), obs, action)
            terms["loss_actor"] = self.reduce(-q[0], batch)
        # loss_qvalue: each Q_i(s, a) against r + γ (1 − terminated) min_i Q'_i(s', ã')
        taken = batch.get(self.action_key)
        noise = (torch.randn_like(taken) * loss.policy_noise).clamp(
            -loss.noise_clip, loss.noise_clip
        )
        with torch.no_grad():  # target-policy smoothing
            next_action = self.policy(self.actor_target, next_obs)
            next_action = (next_action + noise).clamp(loss.min_action, loss.max_action)
            next_q = self.ensemble(self.critic_target, next_obs, next_action).min(0)[0]
        pred = self.ensemble(self.critic_online, obs, taken)
        target = self.td0_target(batch, next_q.unsqueeze(-1))
        loss_q = distance_loss(pred, target.expand_as(pred), loss.loss_function).sum(0)
        return terms | {"loss_qvalue": self.reduce(loss_q, batch)}


class DirectSAC(_Direct):
    """``SACLoss.forward`` (v2: twin critics, no value network): a tanh-Gaussian actor
    ⊙ → MLP → ``NormalParamExtractor`` → ``TanhNormal``, its critics as one batched pass
    over their stacked parameters, as the loss's ``torch.vmap`` runs them; the same random
    draws in the same order (the next action, then the action)."""

    def __init__(self, loss: SACLoss) -> None:
        if internals.sac_version(loss) != 2 or loss.skip_done_states or loss.deactivate_vmap:
            raise ValueError("DirectSAC follows SAC v2 without skipped done states")
        head, self.distribution = loss.actor_network.module
        if not issubclass(self.distribution.distribution_class, TanhNormal):
            raise ValueError(f"DirectSAC needs a TanhNormal actor, got {self.distribution}")
        super().__init__(loss, head)
        mlp, self.extractor = head.module[1].module
        self.actor = Layers(mlp, loss.actor_network)
        _, value = loss.qvalue_network.module
        self.critic, self.action_key = Layers(value.module, loss.qvalue_network), value.in_keys[1]
        self.critics = self.critic.stacked  # as the loss's vmap over the stacked critics
        self._dist: TanhNormal | None = None

    def build(self) -> None:
        loss = self.loss
        self.actor_online = self.actor.params_in(loss.actor_network_params)
        self.critic_online = self.critic.params_in(loss.qvalue_network_params)
        self.critic_target = self.critic.params_in(loss.target_qvalue_network_params)

    def sample(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """A reparametrised action of π(·|s) and its log-probability."""
        loc, scale = self.extractor(self.actor(self.actor_online, obs))
        if self._dist is None:
            module = self.distribution
            self._dist = module.distribution_class(loc, scale, **module.distribution_kwargs)
        else:  # TanhNormal's own reuse: a new (loc, scale), its bounds not checked again
            self._dist.update(loc, scale)
        return compute_rsample_log_prob(self._dist)

    def terms(self, batch: TensorDictBase, actor: bool = True) -> Terms:
        # every term, ``actor`` or not: the α loss needs the actor's sample, and the sample's
        # draws follow the next action's
        loss = self.loss
        alpha = internals.sac_alpha(loss)
        obs, next_obs = self.observations(batch)
        # loss_qvalue: each Q_i(s, a) against r + γ (1 − terminated) V'(s'), with
        # V'(s') = min_i Q'_i(s', a') − α log π(a'|s'), a' ~ π(·|s')
        with torch.no_grad():
            next_action, next_log_prob = self.sample(next_obs)
            next_q = self.critics(self.critic_target, next_obs, next_action)
            if next_q.shape[-next_log_prob.ndim :] != next_log_prob.shape:
                next_log_prob = next_log_prob.unsqueeze(-1)
            next_value = (next_q - alpha * next_log_prob).min(0)[0]
            target = self.td0_target(batch, next_value)
        pred = self.critics(self.critic_online, obs, batch.get(self.action_key)).squeeze(-1)
        loss_q = distance_loss(pred, target.expand_as(pred), loss.loss_function).sum(0)
        # loss_actor: α log π(a|s) − min_i Q_i(s, a) through detached critics, a ~ π(·|s)
        action, log_prob = self.sample(obs)
        q = self.critics(_detached(self.critic_online), obs, action).min(0)[0].squeeze(-1)
        return {
            "loss_actor": self.reduce(alpha * log_prob - q, batch),
            "loss_qvalue": self.reduce(loss_q, batch),
            "loss_alpha": self.reduce(internals.sac_alpha_loss(loss, log_prob.detach()), batch),
        }
