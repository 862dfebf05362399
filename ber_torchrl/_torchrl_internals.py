"""The one module that reads private names of TorchRL and tensordict: the fast path's.

None of these is an API; each was read from torchrl 0.15.0 and tensordict 0.15.7, and an
upgrade may rename or drop any of them. ``algo.fast=false`` trains without this module
(``replay.sample()``, the loss module's ``forward``, ``SoftUpdate``), which is the way round
until it is mended. ``tests/test_torchrl_internals.py`` checks that no other module of the
package uses a private name of either library. The private modules are imported where they
are used, so that the package still imports, and ``fast=false`` still runs, without them.

A draw from the storage (:func:`storage_draw`, ``replay.base.draw``):

* ``ReplayBuffer._sample``, ``._sample_unit``, ``._prefetch``, ``._collate_fn`` and
  ``storages.utils._collate_id``, ``Sampler._set_sample_names``, ``._writer``: the steps of
  ``sample`` beyond the sampler and the storage, which must do nothing for a draw to equal it;
* ``ReplayBuffer._sampler``, ``._storage``: read as ``sample`` reads them;
* ``TensorStorage._storage``: the stored TensorDict, indexed once.

HER's relabelling of such a draw (:func:`her_relabel`, ``replay.her``):

* ``HERReplayBuffer._validate_storage_keys``, ``._get_episode_ends``,
  ``._get_episode_range``, ``._sample_goal_indices``, ``._next_key``: the steps of its
  ``_sample`` after the plain draw, called in its order, so that the goals are its draws.

The direct loss forwards (``learners.direct``):

* ``objectives.utils._select_action_value``: Q(s, a) of the taken action, as ``DQNLoss``;
* ``LossModule._loss_mask_keys``: the batch entries a loss masks by;
* ``LossModule._maybe_get_priority_weight``, ``._reduce_loss``: the loss's weights and reduction;
* ``SACLoss._version``, ``._alpha``, ``._alpha_loss``: which SAC, α, and α's loss term;
* ``MLP._reshape_out``: whether an MLP reshapes its output (a direct forward does not).

``ForeachSoftUpdate`` (``learners.base``): ``TargetNetUpdater._sources`` and ``._targets``,
the parameters it steps.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase, is_tensor_collection
from tensordict.utils import NestedKey
from torch import nn
from torchrl.data import HERReplayBuffer, ReplayBuffer, TensorDictReplayBuffer, TensorStorage
from torchrl.data.replay_buffers.samplers import Sampler
from torchrl.objectives import LossModule, SACLoss, TargetNetUpdater

# -- a draw from the storage --------------------------------------------------------


def plain_sample(replay: ReplayBuffer, relabels: bool = False) -> bool:
    """Whether ``replay.sample`` is the sampler's indices and one index of a 1-D TensorDict
    storage, and nothing more: no ``_sample`` of its own, sample unit, prefetching,
    generation tracking, collation or sample names. ``relabels``: a HER buffer whose
    ``sample`` is that, then its relabelling (:func:`her_relabel`). Its transform is the
    caller's to check."""
    from torchrl.data.replay_buffers.storages.utils import _collate_id

    kind, storage = type(replay), replay._storage
    own = HERReplayBuffer if relabels else TensorDictReplayBuffer
    return (
        (relabels or kind.sample is TensorDictReplayBuffer.sample)
        and kind._sample is own._sample
        and replay._sample_unit is None
        and not replay._prefetch
        and not replay._writer.tracks_generations
        and replay._collate_fn is _collate_id
        and type(replay._sampler)._set_sample_names is Sampler._set_sample_names
        and isinstance(storage, TensorStorage)
        and is_tensor_collection(storage._storage)
        and storage._storage.ndim == 1
    )


def storage_draw(
    replay: ReplayBuffer, batch_size: int, keys: list[NestedKey] | None
) -> TensorDictBase:
    """``replay.sample(batch_size)`` of a :func:`plain_sample` buffer, ``index`` included,
    with ``keys`` only (``None``: all): the same draws of its sampler."""
    index, _ = replay._sampler.sample(replay._storage, batch_size)
    stored = replay._storage._storage
    data = (stored if keys is None else stored.select(*keys, strict=False))[index]
    data.set("index", index)
    return data


def her_relabel(
    buffer: HERReplayBuffer, data: TensorDictBase, index: torch.Tensor | tuple
) -> TensorDictBase | None:
    """``HERReplayBuffer._sample``'s relabelling of ``data``, drawn plainly at ``index``, in
    place and with its draws: the goals and rewards of the first ``her_ratio`` rows, which it
    returns (``None``: none relabelled). Only the achieved goal of each goal's transition is
    read from storage, not the transition whole."""
    buffer._validate_storage_keys()
    episode_ends = buffer._get_episode_ends(buffer._storage)
    index = torch.as_tensor(index[0] if isinstance(index, tuple) else index)
    n_her = int(index.shape[0] * buffer.her_ratio)  # HER relabels the first n_her rows
    if len(episode_ends) == 0 or n_her == 0:
        return None
    rows = index[:n_her]
    starts, ends = buffer._get_episode_range(rows, episode_ends)
    sources = buffer._sample_goal_indices(rows, starts, ends, len(buffer._storage))
    goals = buffer._storage._storage.get(buffer.achieved_goal_key)[sources]
    relabelled = data[:n_her]
    next_goal = buffer._next_key(buffer.goal_key)
    with data.unlock_():
        relabelled.set_(buffer.goal_key, goals)
        if relabelled.get(next_goal, None) is not None:
            relabelled.set_(next_goal, goals)
        relabelled.set_(buffer.reward_key, buffer.reward_fn(relabelled))
    return relabelled


# -- the direct loss forwards -------------------------------------------------------


def select_action_value(
    action_space: str, action: torch.Tensor, values: torch.Tensor, keepdim: bool = False
) -> torch.Tensor:
    """The value of the taken ``action`` among ``values``, as ``DQNLoss`` selects it."""
    from torchrl.objectives.utils import _select_action_value

    return _select_action_value(action_space, action, values, keepdim=keepdim)


def loss_mask_keys(loss: LossModule) -> list[NestedKey]:
    """The batch entries by which ``loss`` masks its terms."""
    return list(loss._loss_mask_keys())


def reduce_loss(loss: LossModule, term: torch.Tensor, batch: TensorDictBase) -> torch.Tensor:
    """``term`` weighted by the batch's priority weights and reduced, as ``loss`` does."""
    weights = loss._maybe_get_priority_weight(batch)
    return loss._reduce_loss(term, tensordict=batch, weights=weights)


def sac_version(loss: SACLoss) -> int:
    """1: SAC with a state-value network; 2: without (twin critics alone)."""
    return loss._version


def sac_alpha(loss: SACLoss) -> torch.Tensor:
    """α, the entropy coefficient, detached as the loss reads it."""
    return loss._alpha


def sac_alpha_loss(loss: SACLoss, log_prob: torch.Tensor) -> torch.Tensor:
    """α's loss term for the actions' (detached) ``log_prob``."""
    return loss._alpha_loss(log_prob)


def reshapes_output(mlp: nn.Module) -> bool:
    """Whether a TorchRL ``MLP`` reshapes its output beyond one dimension."""
    return getattr(mlp, "_reshape_out", False)


# -- the target networks ------------------------------------------------------------


def target_pairs(updater: TargetNetUpdater) -> tuple[list[torch.Tensor], list[torch.Tensor]]:
    """The target tensors of ``updater`` and, in the same order, their sources."""
    keys = [k if isinstance(k, tuple) else (k,) for k in updater._sources.keys(True, True)]
    targets = [updater._targets.get(("target_" + key[0], *key[1:])) for key in keys]
    return targets, [updater._sources.get(key) for key in keys]
