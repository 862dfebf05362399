"""What the training loop needs from a learner, whatever its loss."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import EnvBase
from torchrl.modules import MLP
from torchrl.objectives import LossModule, SoftUpdate, TargetNetUpdater

from ber_torchrl._torchrl_internals import target_pairs

ACTOR = "loss_actor"  # the loss term of the actor in TorchRL's actor-critic losses


def make_mlp(
    in_features: int,
    out_features: int,
    hidden_sizes: Sequence[int],
    device: torch.device | str | None = None,
) -> MLP:
    """The networks' one shape: ReLU layers of ``hidden_sizes``, made on ``device`` (the
    env's: the learner lives where the env's tensors do)."""
    return MLP(
        in_features=in_features,
        out_features=out_features,
        num_cells=list(hidden_sizes),
        activation_class=torch.nn.ReLU,
        device=device,
    )


def obs_action_dims(env: EnvBase) -> tuple[int, int]:
    obs_dim = env.observation_spec[env.observation_key].shape[-1]
    return obs_dim, env.full_action_spec_unbatched["action"].shape[-1]


def action_space(env: EnvBase) -> str:
    """``"discrete"`` or ``"continuous"``, as the env's action spec says."""
    return env.full_action_spec_unbatched["action"].domain


def adam(params, lr: float) -> torch.optim.Adam:
    """Adam with its fused kernel: one loop over all parameters instead of a few ops per
    tensor, which is most of the optimiser's time for networks this small."""
    return torch.optim.Adam(params, lr=lr, fused=True)


class ForeachSoftUpdate(SoftUpdate):
    """``SoftUpdate`` as one ``torch._foreach_lerp_`` over all target tensors: the same
    θ' ← θ' + (1 − ε)(θ − θ') per tensor, without a TensorDict walk per step."""

    _pairs: tuple[list[torch.Tensor], list[torch.Tensor]] | None = None

    def step(self) -> None:
        if self._pairs is None:  # at the first step, after the learner has found its device
            self._pairs = target_pairs(self)
        targets, sources = self._pairs
        with torch.no_grad():
            torch._foreach_lerp_(targets, sources, 1 - self.eps)


def soft_update(loss: LossModule, tau: float, fast: bool = True) -> SoftUpdate:
    """Polyak steps ``tau`` of ``loss``'s target networks: ``ForeachSoftUpdate`` where
    ``fast`` (TorchRL's internals), else TorchRL's ``SoftUpdate``."""
    return (ForeachSoftUpdate if fast else SoftUpdate)(loss, tau=tau)


@dataclass
class Learner:
    """An off-policy algorithm 𝔸 of Algorithm 1: policies, loss, target nets, optimiser.

    ``policy`` acts greedily (evaluation); ``explore_policy`` adds exploration (training
    trials). Both start with the env's goal conditioner ⊙, so they read raw states and goals.
    """

    policy: TensorDictModuleBase
    explore_policy: TensorDictModuleBase
    loss: LossModule
    target_updater: TargetNetUpdater | None  # None for on-policy learners
    optimizer: torch.optim.Optimizer
    exploration: TensorDictModuleBase | None = None  # annealed once per epoch
    advantage: TensorDictModuleBase | None = None  # on-policy learners: GAE on new trials
    compile: bool = False  # run the loss forward through torch.compile (compiles at step 1)
    # the loss's terms without its TensorDict work (``learners.direct``); None: ``loss(batch)``
    direct: Callable[[TensorDictBase], dict] | None = None
    policy_delay: int = 1  # updates per actor and target step (TD3's delayed policy update)
    # the entries of the loss's and the exploration's state that are settings, not learnt
    # state (the last dotted part of the state key), which a branch takes from its own
    # config (``checkpoint.learner_settings``); each factory names its own
    settings: tuple[str, ...] = ("gamma",)
    updates: int = 0  # updates taken so far (the phase of the delay; checkpointed)
    _loss_terms: Callable | None = field(default=None, init=False, repr=False)

    @property
    def loss_keys(self) -> list[str]:
        """The loss terms ``update`` returns, known before the first update."""
        return [key for key in self.loss.out_keys if key.startswith("loss")]

    @property
    def in_keys(self) -> list | None:
        """The batch entries ``update`` reads, for a replay to sample only those (``None``:
        not known, sample all)."""
        return None if self.direct is None else self.direct.in_keys

    def _terms(self, batch: TensorDictBase, policy_step: bool) -> dict[str, torch.Tensor]:
        """The terms the update steps on: ``loss_actor`` only at a ``policy_step``."""
        if self.direct is None:
            losses = self.loss(batch)
        else:  # a direct forward leaves the actor's term out where it is not stepped
            losses = self.direct(batch, actor=policy_step)
        keys = (k for k in self.loss_keys if policy_step or k != ACTOR)
        return {key: losses[key] for key in keys}

    def update(self, batch: TensorDictBase) -> dict[str, torch.Tensor]:
        """One optimisation step on a minibatch; returns the detached loss terms it stepped.

        The actor and the target networks move only every ``policy_delay``-th update
        (Fujimoto et al. 2018): in between, ``loss_actor`` is neither in the backward pass
        (the actor's gradients stay None and the optimiser leaves it alone) nor returned,
        so its logged mean is over the policy updates; a direct forward does not compute it.
        """
        if self._loss_terms is None:
            # TensorDict dispatch dominates a small network's loss forward; compiling it
            # (backward and optimiser stay eager) removes most of that overhead.
            self._loss_terms = torch.compile(self._terms) if self.compile else self._terms
        policy_step = (self.updates + 1) % self.policy_delay == 0
        terms = self._loss_terms(batch, policy_step)
        self.updates += 1
        self.optimizer.zero_grad(set_to_none=True)
        sum(terms.values()).backward()
        self.optimizer.step()
        if self.target_updater is not None and policy_step:
            self.target_updater.step()
        return {key: term.detach() for key, term in terms.items()}

    def end_epoch(self) -> None:
        if self.exploration is not None:
            self.exploration.step()
