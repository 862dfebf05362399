"""Trials (episodes) of Algorithm 1, lines 6-21: one per env in the batch, from a chosen
start or not; an epoch's forward trial and the backward trials its replay asks for."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from ber_torchrl.envs.protocols import EpisodeMetrics
from ber_torchrl.episodes import SUCCESSES_COLUMN, success_string

if TYPE_CHECKING:
    from ber_torchrl.replay.base import Replay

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
    The trial runs for at most ``env.max_steps`` (``envs.protocols.Trainable``).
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


def valid_transitions(trajectory: TensorDictBase) -> TensorDictBase:
    """The real transitions of a trial, flattened to ``[N]`` (what R_f stores)."""
    return trajectory[trajectory[MASK_KEY]].exclude("collector")


def epoch_trials(
    env: EnvBase,
    policy: TensorDictModuleBase,
    replay: Replay,
    check: Callable[[TensorDictBase], None] = lambda trial: None,
) -> tuple[TensorDictBase, dict[str, float | str]]:
    """One epoch's trials, stored in ``replay``; returns the forward trial and its figures
    (means over the batch, and each episode's success in episode order: ``SUCCESSES_COLUMN``).

    The forward trial from fresh starts and goals (lines 6-13), then, for the episodes
    ``replay.backward_trial_rows()`` names, a backward trial from the goal back to the start
    (line 19, ``env.backward_start``). The batch runs side by side; the rows not asked for
    are masked out, so the replay stores none of them. ``check`` sees each trial before the
    replay does (the loop's test for non-finite numbers).
    """
    with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
        trajectory = run_trial(env, policy)
        check(trajectory)
        replay.extend(trajectory)
        stats = trial_stats(trajectory, env)
        figures: dict[str, float | str] = {"env_steps": int(stats["length"].sum())}
        figures.update(replay.epoch_figures())
        rows = replay.backward_trial_rows()
        if rows is not None:
            figures.update(backward_trials=0, backward_success=float("nan"))
        if rows is not None and rows.any():
            backward = run_trial(env, policy, env.backward_start(trajectory[..., 0]))
            backward[MASK_KEY] &= rows.reshape(*rows.shape, 1).to(backward.device)
            check(backward)
            replay.extend(backward)
            backward_stats = trial_stats(backward)
            figures["env_steps"] += int(backward_stats["length"].sum())
            figures["backward_trials"] = int(rows.sum())
            figures["backward_success"] = backward_stats["success"][rows].mean().item()
    figures.update(
        {key: value.float().mean().item() for key, value in stats.items() if key != "length"}
    )
    # row b of the batch is the epoch's episode b + 1: the paper's window needs their order
    figures[SUCCESSES_COLUMN] = success_string(stats["success"].flatten().tolist())
    return trajectory, figures
