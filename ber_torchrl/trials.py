"""Trials (episodes) of Algorithm 1: one per env in the batch, from a chosen start or not."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import EnvBase

MASK_KEY = ("collector", "mask")  # TorchRL's key for valid steps of a padded trajectory


def run_trial(
    env: EnvBase,
    policy: TensorDictModuleBase,
    start: TensorDictBase | None = None,
) -> TensorDictBase:
    """Run one episode in each env of the batch; return it as ``[*batch, T]``.

    Rows that finish early are padded with the steps after their end (the env resets them);
    ``MASK_KEY`` marks the steps that belong to each row's first episode.
    ``start`` (reset input with a given start and goal) is how backward trials begin.
    """
    first = env.reset(start)
    trajectory = env.rollout(
        env.max_steps,
        policy,
        auto_reset=False,
        tensordict=first,
        break_when_any_done=False,
        break_when_all_done=True,
    )
    done = trajectory["next", "done"].squeeze(-1).long()
    ended_before = done.cumsum(-1) - done  # episodes that ended before this step
    trajectory.set(MASK_KEY, ended_before == 0)
    return trajectory


def trial_stats(trajectory: TensorDictBase, env: EnvBase | None = None) -> dict[str, torch.Tensor]:
    """Per-episode return, success (reached the goal) and length, over the batch, plus the
    env's own figures of merit when it has ``episode_metrics`` (the snake's distance...)."""
    mask = trajectory[MASK_KEY]
    reward = trajectory["next", "reward"].squeeze(-1)
    terminated = trajectory["next", "terminated"].squeeze(-1)
    stats = {
        "return": (reward * mask).sum(-1),
        "success": (terminated & mask).any(-1).float(),
        "length": mask.sum(-1),
    }
    if hasattr(env, "episode_metrics"):
        stats.update(env.episode_metrics(trajectory, mask))
    return stats


def valid_transitions(trajectory: TensorDictBase) -> TensorDictBase:
    """The real transitions of a trial, flattened to ``[N]`` (what R_f stores)."""
    return trajectory[trajectory[MASK_KEY]].exclude("collector")
