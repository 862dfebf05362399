"""Trials (episodes) of Algorithm 1, lines 6-10: one per env in the batch, from a chosen
start or not, and their figures. An epoch's trials are ``algorithm.epoch_trials``."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import EnvBase
from torchrl.envs.utils import step_mdp

from ber_torchrl.envs.partial_steps import STEP_KEY
from ber_torchrl.envs.protocols import EpisodeMetrics
from ber_torchrl.replay.transitions import MASK_KEY


def run_trial(
    env: EnvBase,
    policy: TensorDictModuleBase,
    start: TensorDictBase | None = None,
    rows: torch.Tensor | None = None,
) -> TensorDictBase:
    """Run one episode in each env of the batch, or in each of ``rows`` ([*B] bool), side
    by side; return it as ``[*batch, T]``, T the longest of those episodes.

    TorchRL's rollout (``break_when_all_done``, no auto-reset) written out, because that one
    steps every row first and resets a row that starts done. A row that has ended, or is not
    among ``rows``, is left out of each step (TorchRL's partial steps, ``envs.partial_steps``:
    an env that honours them spends nothing on it) and padded with its last step.
    ``MASK_KEY`` marks the steps of each row's episode, none of a row left out. The policy
    acts on every row, so that each row's exploration noise is the one it gets in the full
    batch. ``start`` (reset input with a given start and goal) is how backward trials begin.
    The trial runs for at most ``env.max_steps`` (``envs.protocols.Trainable``).
    """
    tensordict = env.reset(start)
    running = torch.ones(env.batch_size, dtype=torch.bool, device=tensordict.device)
    if rows is not None:
        running &= rows.reshape(env.batch_size).to(tensordict.device)
    steps: list[TensorDictBase] = []
    stepped: list[torch.Tensor] = []
    for _ in range(env.max_steps):
        tensordict.update(policy(tensordict))
        if not running.all():
            tensordict.set(STEP_KEY, running)
        tensordict = env.step(tensordict)
        tensordict.pop(STEP_KEY, None)
        steps.append(tensordict.copy())
        stepped.append(running)
        running = running & ~tensordict["next", "done"].reshape(env.batch_size)
        if not running.any():
            break
        tensordict = step_mdp(tensordict, exclude_action=False)
    trajectory = torch.stack(steps, len(env.batch_size)).refine_names(..., "time")
    mask = torch.stack(stepped, -1)
    # each row's steps after its last repeat it (TorchRL pads step by step, at more cost)
    last = (mask.sum(-1, keepdim=True) - 1).clamp(min=0)
    time = torch.arange(mask.shape[-1], device=mask.device)
    trajectory = torch.gather(trajectory, trajectory.ndim - 1, time.minimum(last).expand_as(mask))
    trajectory.set(MASK_KEY, mask)
    return trajectory


def trial_stats(trajectory: TensorDictBase, env: EnvBase | None = None) -> dict[str, torch.Tensor]:
    """Per-episode return, success (reached the goal) and length, over the batch, plus the
    env's own figures of merit when it has them (``EpisodeMetrics``: the snake's distance...)."""
    mask = trajectory[MASK_KEY]
    reward = trajectory["next", "reward"].squeeze(-1)
    terminated = trajectory["next", "terminated"].squeeze(-1)
    stats = {
        "return": (reward * mask).sum(-1),
        "success": (terminated & mask).any(-1).float(),
        "length": mask.sum(-1),
    }
    if isinstance(env, EpisodeMetrics):
        stats.update(env.episode_metrics(trajectory, mask))
    return stats
