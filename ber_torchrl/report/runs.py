"""Runs grouped by setting, and their training curves over the paper's 50-episode window.

Finding and reading the runs is ``ber_torchrl.evaluation.runs``'s.
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np
from omegaconf import OmegaConf

from ber_torchrl.episodes import (
    EPISODE_WINDOW,
    first_episode_reaching,
    paper_episode,
    window_epochs,
)
from ber_torchrl.evaluation.runs import Run


def group_runs(runs: list[Run], keys: tuple[str, ...]) -> dict[tuple, list[Run]]:
    """Runs grouped by the values of dotted config keys, e.g. ('task.n_bits', 'algo.name')."""
    groups: dict[tuple, list[Run]] = defaultdict(list)
    for run in runs:
        groups[tuple(OmegaConf.select(run.config, key) for key in keys)].append(run)
    return dict(sorted(groups.items(), key=lambda item: tuple(map(_sort_key, item[0]))))


def _sort_key(value) -> tuple:
    """Numbers before strings, numbers by value (12 after 4)."""
    return (0, value, "") if isinstance(value, int | float) else (1, 0, str(value))


def moving_average(values: np.ndarray, window: int) -> np.ndarray:
    """Trailing mean over the last ``window`` epochs (shorter at the start)."""
    cumulative = np.cumsum(np.insert(values, 0, 0.0))
    index = np.arange(1, len(values) + 1)
    start = np.maximum(index - window, 0)
    return (cumulative[index] - cumulative[start]) / (index - start)


def epochs_to_reach(values: np.ndarray, level: float, window: int) -> int | None:
    """First epoch whose trailing full-window mean reaches ``level`` (None: never)."""
    averaged = moving_average(values, window)
    hits = np.nonzero(averaged[window - 1 :] >= level)[0]
    return int(hits[0]) + window - 1 if len(hits) else None


def episodes_per_epoch(run: Run) -> int:
    return int(OmegaConf.select(run.config, "task.num_envs", default=1))


def run_window(run: Run) -> int:
    """The paper's 50-episode window of training success, in this run's epochs (the
    smoothing of the per-epoch curves; the success window itself is :func:`window_episodes`)."""
    return window_epochs(episodes_per_epoch(run))


def window_episodes(run: Run) -> int:
    """The episodes in this run's window of training success: the paper's 50, or for a run
    recorded before per-episode successes, the ⌈50 / B⌉ whole epochs' (56 for B = 8)."""
    if run.episode_successes is not None:
        return EPISODE_WINDOW
    return run_window(run) * episodes_per_epoch(run)


def success_curve(run: Run) -> np.ndarray:
    """The moving training success at the end of each epoch, over :func:`window_episodes`."""
    if run.episode_successes is None:
        return moving_average(run.metrics["success"], run_window(run))
    per_episode = moving_average(run.episode_successes, EPISODE_WINDOW)
    ends = paper_episode(np.arange(1, len(run.metrics["success"]) + 1), episodes_per_epoch(run))
    return per_episode[ends - 1]


def episodes_to_reach(run: Run, level: float) -> int | None:
    """Episodes until the moving training success over the last 50 episodes first reaches
    ``level`` (None: never); over :func:`window_episodes` for a run recorded before."""
    if run.episode_successes is not None:
        return first_episode_reaching(run.episode_successes, level)
    epoch = epochs_to_reach(run.metrics["success"], level, run_window(run))
    return None if epoch is None else paper_episode(epoch + 1, episodes_per_epoch(run))


def seed_curve(runs: list[Run], column: str, window: int) -> tuple[np.ndarray, np.ndarray]:
    """Mean and std over seeds of the moving-averaged column (truncated to the shortest); the
    success column's moving average is each run's :func:`success_curve`."""
    length = min(len(run.metrics[column]) for run in runs)
    if column == "success":
        curves = np.stack([success_curve(run)[:length] for run in runs])
    else:
        curves = np.stack([moving_average(run.metrics[column][:length], window) for run in runs])
    return curves.mean(0), curves.std(0)
