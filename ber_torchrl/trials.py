"""Trials (episodes) of Algorithm 1, lines 6-21: one per env in the batch, from a chosen
start or not; an epoch's forward trial and the backward trials its replay asks for."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp

from ber_torchrl.envs.partial_steps import STEP_KEY
from ber_torchrl.envs.protocols import EpisodeMetrics
from ber_torchrl.episodes import SUCCESSES_COLUMN, success_string

if TYPE_CHECKING:
    from ber_torchrl.replay.base import Replay

MASK_KEY = ("collector", "mask")  # TorchRL's key for valid steps of a padded trajectory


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


def valid_transitions(trajectory: TensorDictBase) -> TensorDictBase:
    """The real transitions of a trial, flattened to ``[N]`` (what R_f stores)."""
    return trajectory[trajectory[MASK_KEY]].exclude("collector")


def epoch_trials(
    env: EnvBase,
    policy: TensorDictModuleBase,
    replay: Replay,
    check: Callable[[TensorDictBase], None] = lambda trial: None,
    backward_rows: str = "drawn",
) -> tuple[TensorDictBase, dict[str, float | str]]:
    """One epoch's trials, stored in ``replay``; returns the forward trial and its figures
    (means over the batch, and each episode's success in episode order: ``SUCCESSES_COLUMN``).

    The forward trial from fresh starts and goals (lines 6-13), then, for the episodes
    ``replay.backward_trial_rows()`` names, a backward trial from the goal back to the start
    (line 19, ``env.backward_start``). ``backward_rows`` (``algo.ber.backward_rows``):
    ``drawn`` steps those rows alone (``run_trial``'s ``rows``); ``all`` steps the whole batch,
    as runs saved before the key did. The replay stores the drawn rows alone either way.
    ``check`` sees each trial before the replay does (the loop's test for non-finite numbers).
    """
    with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
        trajectory = run_trial(env, policy)
        check(trajectory)
        replay.extend(trajectory)
        stats = trial_stats(trajectory, env)
        figures: dict[str, float | str] = {"env_steps": int(stats["length"].sum())}
        figures.update(replay.epoch_figures())  # here for metrics.csv's column order
        rows = replay.backward_trial_rows()
        if rows is not None:
            figures.update(backward_trials=0, backward_success=float("nan"))
        if rows is not None and rows.any():
            start = env.backward_start(trajectory[..., 0])
            backward = run_trial(env, policy, start, rows if backward_rows == "drawn" else None)
            backward[MASK_KEY] &= rows.reshape(*rows.shape, 1).to(backward.device)
            check(backward)
            replay.extend(backward)
            backward_stats = trial_stats(backward)
            figures["env_steps"] += int(backward_stats["length"].sum())
            figures["backward_trials"] = int(rows.sum())
            figures["backward_success"] = backward_stats["success"][rows].mean().item()
        figures.update(replay.epoch_figures())  # again after both trials' writes (twins_dropped)
    figures.update(
        {key: value.float().mean().item() for key, value in stats.items() if key != "length"}
    )
    # row b of the batch is the epoch's episode b + 1: the paper's window needs their order
    figures[SUCCESSES_COLUMN] = success_string(stats["success"].flatten().tolist())
    return trajectory, figures
