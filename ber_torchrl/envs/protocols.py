"""What the training loop, the checkpoint and the logger ask of an env, beside BER's contract
(``envs.reversible``).

Every env that ``train.py`` runs declares :class:`Trainable`'s members; the rest is optional,
and the loop and the logger look for it with ``isinstance``: :class:`Curriculum`,
:class:`EpisodeMetrics`, :class:`BodyView`; ``ber_torchrl.reversibility`` looks for
:class:`Restep`. An env class may also check its arguments before
any directory is made (:data:`CHECK_ARGUMENTS`).

How a run builds its env (``build.env_from_config``), so that an env of a user's own needs
nothing else: ``hydra.utils.instantiate(task.env, batch_size=[num_envs], device=device)``,
the task's other arguments plain values, then ``env.set_seed(seed)``; a :class:`Curriculum`
is also given ``total_epochs`` and ``evaluation``.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Protocol, runtime_checkable

import torch
from tensordict import TensorDictBase
from torchrl.envs import EnvBase


@runtime_checkable
class Trainable(Protocol):
    """What the loop and the checkpoint read on every env (:data:`TRAINABLE_MEMBERS`)."""

    max_steps: int  # the longest episode: a trial's rollout length
    # every random draw of the env (set in ``_set_seed``); checkpointed. A CPU generator on
    # any env device: the same draws on every device, and a checkpoint resumes on another.
    rng: torch.Generator


TRAINABLE_MEMBERS = tuple(Trainable.__annotations__)
#: The optional classmethod ``check_arguments(**arguments)`` of an env class: what building
#: the env would refuse, found cheaply first (a gymnasium id that is not registered); it
#: raises ``ValueError`` naming the key (``task.env.<argument>: …``).
CHECK_ARGUMENTS = "check_arguments"


def env_factory(target: str) -> Callable[..., EnvBase]:
    """What ``target`` (a dotted path such as ``mypkg.MyEnv``) names, imported: an ``EnvBase``
    class, or a callable that returns an env. ``ImportError`` or ``TypeError`` say why not,
    in one line."""
    module_name, _, name = target.rpartition(".")
    if not module_name:
        raise ImportError(f"cannot import {target!r}: not a dotted path such as mypkg.MyEnv")
    try:
        module = importlib.import_module(module_name)
    except Exception as error:  # the module's own import errors too: the user's code
        why = f"{type(error).__name__}: {str(error).splitlines()[0] if str(error) else ''}"
        raise ImportError(f"cannot import {target!r} ({why.rstrip(': ')})") from None
    factory = getattr(module, name, None)
    if factory is None:
        raise ImportError(f"cannot import {target!r} (module {module_name!r} has no {name!r})")
    if isinstance(factory, type) and not issubclass(factory, EnvBase):
        raise TypeError(f"{target} is a class but not a TorchRL EnvBase")
    if not callable(factory):
        raise TypeError(f"{target} is not a class or a callable")
    return factory


def missing_trainable_members(env: object) -> list[str]:
    """The members of :class:`Trainable` that a built ``env`` lacks (they are set on the
    instance, so a class cannot be checked for them)."""
    return [name for name in TRAINABLE_MEMBERS if getattr(env, name, None) is None]


@runtime_checkable
class Curriculum(Protocol):
    """A task that changes as training goes on (the snake's widening target sectors).

    Built with ``total_epochs`` (the run's epochs, which it spans) and ``evaluation`` (an env
    for test episodes, which draws from the whole task whatever the epoch).
    """

    def set_epoch(self, epoch: int) -> None:
        """Enter training epoch ``epoch`` (counted from 1)."""


@runtime_checkable
class EpisodeMetrics(Protocol):
    """An env with figures of merit of its own, logged beside return, success and length."""

    def episode_metrics(
        self, trajectory: TensorDictBase, mask: torch.Tensor
    ) -> dict[str, torch.Tensor]:
        """Per episode of a ``[*B, T]`` trajectory, ``[*B]`` each; ``mask`` marks the valid
        steps of each row."""


@runtime_checkable
class BodyView(Protocol):
    """An env with a body, drawn in the episode view of the run's recording."""

    def body_polyline(self, tensordict: TensorDictBase) -> torch.Tensor:
        """The body's shape as world-frame points, ``[*B, K, 2]``."""


@runtime_checkable
class Restep(Protocol):
    """An env that can take a stored transition's step again: the real outcome s_{b,t} of a
    twin's action at s_{t+1}, on which ``ber_torchrl.reversibility`` measures K (Eq. 2)."""

    def restep(self, transitions: TensorDictBase) -> torch.Tensor:
        """The raw state [N, S] that the env really reaches from each root of a flat [N] batch
        of transitions (its state, goal and history) under its ``action``."""

    def restep_spaces(self, state: torch.Tensor) -> dict[str, torch.Tensor]:
        """Named views [..., d] of a raw state, beside the goal space (where K is always
        measured), in which :meth:`restep`'s outcome is the real one; ``{}`` where the root can
        be set only in part (a body put at its achieved goal without its velocity)."""


class ResetRestep:
    """:class:`Restep` for a ``ReversibleEnv`` whose plain reset to given keys (the contract's
    reset of a backward trial) sets all that its step reads: the roots are reset into the
    env's own batch, a batch at a time, and stepped. The env is left where the last one ended.
    """

    def restep(self, transitions: TensorDictBase) -> torch.Tensor:
        keys = [self.state_key, self.goal_key]
        if self.history_length > 0:
            keys.append(self.history_key)
        size, outcomes = self.batch_size.numel(), []
        for chunk in transitions.split(size):
            rows = torch.arange(size, device=chunk.device) % chunk.shape[0]  # the last padded
            root = chunk[rows].reshape(self.batch_size)
            td = self.reset(root.select(*keys))
            td["action"] = root["action"]
            reached = self.step(td)["next", self.state_key]
            outcomes.append(reached.reshape(size, -1)[: chunk.shape[0]])
        return torch.cat(outcomes)

    def restep_spaces(self, state: torch.Tensor) -> dict[str, torch.Tensor]:
        return {}
