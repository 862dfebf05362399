"""The paper's epoch is one episode: how the loop's epochs count the paper's episodes, the
paper's 50-episode window of training success, and the level that window is to reach.

An epoch of this loop runs ``task.num_envs`` = B episodes side by side, so its epoch e (from
1) holds the paper's episodes (e − 1)·B + 1 … e·B, row b of its batch being episode
(e − 1)·B + b + 1. The loop, BER's schedules, the snake's curriculum and the reports all
count with :func:`paper_episode`. The window (Figs. 2, 6 and 8) is the last 50 episodes
exactly, whatever B: the loop records each episode's success in that order (metrics.csv's
:data:`SUCCESSES_COLUMN`). Runs recorded before it kept only each epoch's fraction, and
their window is the ⌈50 / B⌉ epochs that hold the last 50 episodes (:func:`window_epochs`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

EPISODE_WINDOW = 50
#: metrics.csv's column of each episode's success in an epoch (:func:`success_string`).
SUCCESSES_COLUMN = "episode_successes"
#: The moving success that "episodes to 90 %" waits for (Table I, Figs. 2, 6 and 8).
SUCCESS_LEVEL = 0.9


def paper_episode(epoch, num_envs: int):
    """The paper's episodes run by the end of the loop's epoch ``epoch`` (counted from 1;
    0 before the first), for an int or an array of epochs."""
    return epoch * num_envs


def window_epochs(num_envs: int) -> int:
    """The epochs of ``num_envs`` episodes each that hold the last ``EPISODE_WINDOW`` episodes
    (the window of runs recorded before per-episode successes: ⌈50 / B⌉·B episodes)."""
    return math.ceil(EPISODE_WINDOW / num_envs)


def extend_window(
    window: list[float], successes: Sequence[float], episodes_before: int, reached: int | None
) -> tuple[list[float], int | None]:
    """The window after the episodes ``successes`` (in episode order; ``episodes_before`` ran
    before them), and the first episode (from 1) at which the full window's mean reached
    :data:`SUCCESS_LEVEL`: ``reached`` if it had already."""
    for k, success in enumerate(successes, start=1):
        window = [*window, float(success)][-EPISODE_WINDOW:]
        full = len(window) == EPISODE_WINDOW
        if reached is None and full and sum(window) / EPISODE_WINDOW >= SUCCESS_LEVEL:
            reached = episodes_before + k
    return window, reached


def first_episode_reaching(successes: np.ndarray, level: float) -> int | None:
    """The first episode (from 1) whose window of the last ``EPISODE_WINDOW`` episodes of
    ``successes`` (one per episode, in order) has a mean >= ``level``; None: none has."""
    if len(successes) < EPISODE_WINDOW:
        return None
    cumulative = np.cumsum(np.insert(np.asarray(successes, dtype=float), 0, 0.0))
    means = (cumulative[EPISODE_WINDOW:] - cumulative[:-EPISODE_WINDOW]) / EPISODE_WINDOW
    hits = np.flatnonzero(means >= level)
    return int(hits[0]) + EPISODE_WINDOW if len(hits) else None


def success_string(successes: Sequence[float]) -> str:
    """An epoch's episode successes as metrics.csv stores them: "1" or "0" per episode."""
    return "".join("1" if success else "0" for success in successes)


def parse_successes(cell: str) -> list[float]:
    """The episode successes of a metrics.csv cell written by :func:`success_string`."""
    if set(cell) - {"0", "1"}:
        raise ValueError(f"episode_successes must be 0s and 1s, got {cell!r}")
    return [float(c) for c in cell]
