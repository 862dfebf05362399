"""Runs grouped by setting, their training curves over the paper's 50-episode window, when
they reach a level of it (exactly, or bounded for runs that kept only each epoch's fraction)
and when they collapse.

Finding and reading the runs is ``ber_torchrl.evaluation.runs``'s.
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass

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


def known_successes(run: Run) -> np.ndarray | None:
    """Each training episode's success in episode order: as the run recorded them, or for a
    run of one episode per epoch its per-epoch successes; None where a run recorded before
    per-episode successes ran several episodes an epoch (only their fraction is known)."""
    if run.episode_successes is not None:
        return run.episode_successes
    return run.metrics["success"] if episodes_per_epoch(run) == 1 else None


def window_episodes(run: Run) -> int:
    """The episodes in this run's window of training success: the paper's 50, or for a run
    recorded before per-episode successes, the ⌈50 / B⌉ whole epochs' (56 for B = 8)."""
    if known_successes(run) is not None:
        return EPISODE_WINDOW
    return run_window(run) * episodes_per_epoch(run)


def success_curve(run: Run) -> np.ndarray:
    """The moving training success at the end of each epoch, over :func:`window_episodes`."""
    successes = known_successes(run)
    if successes is None:
        return moving_average(run.metrics["success"], run_window(run))
    per_episode = moving_average(successes, EPISODE_WINDOW)
    ends = paper_episode(np.arange(1, len(run.metrics["success"]) + 1), episodes_per_epoch(run))
    return per_episode[ends - 1]


def episodes_to_reach(run: Run, level: float) -> int | None:
    """Episodes until the moving training success over the last 50 episodes first reaches
    ``level`` (None: never); over :func:`window_episodes` for a run recorded before."""
    successes = known_successes(run)
    if successes is not None:
        return first_episode_reaching(successes, level)
    epoch = epochs_to_reach(run.metrics["success"], level, run_window(run))
    return None if epoch is None else paper_episode(epoch + 1, episodes_per_epoch(run))


def reach_bounds(run: Run, level: float) -> tuple[int | None, int | None]:
    """The first episode whose window of the last 50 reaches ``level``, as (earliest, latest)
    over every order of the episodes inside each epoch: both that episode for a run that
    recorded its episodes in order. An epoch's fraction fixes how many of its B episodes
    succeeded (k), not which: a window holding c of them counts between max(0, k − (B − c))
    and min(k, c). Some order reaches the level at the first window whose most does, and none
    before it (earliest); every order has reached it by the first window whose least does
    (latest). None: no order reaches it, or not every order does."""
    if known_successes(run) is not None:
        exact = episodes_to_reach(run, level)
        return exact, exact
    per_epoch = episodes_per_epoch(run)
    wins = np.rint(run.metrics["success"] * per_epoch).astype(int)
    need = math.ceil(level * EPISODE_WINDOW - 1e-9)
    bounds: list[int | None] = [None, None]
    for end in range(EPISODE_WINDOW, len(wins) * per_epoch + 1):
        start = end - EPISODE_WINDOW  # the window holds episodes start + 1 … end
        most = least = 0
        for epoch in range(start // per_epoch, (end - 1) // per_epoch + 1):
            held = min(end, (epoch + 1) * per_epoch) - max(start, epoch * per_epoch)
            most += min(wins[epoch], held)
            least += max(0, wins[epoch] - (per_epoch - held))
        if bounds[0] is None and most >= need:
            bounds[0] = end
        if least >= need:
            bounds[1] = end
            break
    return bounds[0], bounds[1]


#: A collapse: the moving training success falls below ``COLLAPSE_BELOW`` after it reached
#: ``COLLAPSE_AFTER`` (issue 22); the next one counts once it has reached that again.
COLLAPSE_AFTER, COLLAPSE_BELOW = 0.5, 0.2


@dataclass(frozen=True)
class Collapse:
    """One collapse of a run's moving training success (episodes at the ends of epochs)."""

    peak: float  # the highest moving success before the fall
    fell: int  # the first episode with the moving success below COLLAPSE_BELOW
    low: float  # the lowest it went
    recovered: int | None  # the first episode back at COLLAPSE_AFTER (None: never)

    def __str__(self) -> str:
        fall = f"{self.peak:.2f} → below {COLLAPSE_BELOW:g} at {self.fell} (low {self.low:.2f})"
        if self.recovered is None:
            return f"{fall}, not back"
        return f"{fall}, back at {COLLAPSE_AFTER:g} by {self.recovered}"


def collapses(run: Run) -> list[Collapse]:
    """The collapses of the run's :func:`success_curve`, in order."""
    curve = success_curve(run)
    ends = paper_episode(np.arange(1, len(curve) + 1), episodes_per_epoch(run))
    found: list[Collapse] = []
    peak = fell = None  # the peak since the curve reached COLLAPSE_AFTER; the fall under way
    low = math.inf
    for episode, value in zip(ends.tolist(), curve.tolist(), strict=True):
        if fell is not None:  # down: wait for the recovery
            low = min(low, value)
            if value >= COLLAPSE_AFTER:
                found.append(Collapse(peak, fell, low, episode))
                peak, fell = value, None
        elif peak is not None and value < COLLAPSE_BELOW:
            fell, low = episode, value
        elif peak is not None or value >= COLLAPSE_AFTER:
            peak = max(peak or 0.0, value)
    if fell is not None:
        found.append(Collapse(peak, fell, low, None))
    return found


def lowest_after_success(run: Run) -> float | None:
    """The lowest moving training success (at the ends of epochs, as :func:`collapses` reads
    it) from the first time it reached ``COLLAPSE_AFTER``; None: never reached. It shows how
    near a run that does not collapse came to it."""
    curve = success_curve(run)
    reached = np.flatnonzero(curve >= COLLAPSE_AFTER)
    return None if not len(reached) else float(curve[reached[0] :].min())


def seed_curves(runs: list[Run], column: str, window: int) -> np.ndarray:
    """The moving-averaged column of each run [seeds, epochs] (truncated to the shortest);
    the success column's moving average is each run's :func:`success_curve`."""
    length = min(len(run.metrics[column]) for run in runs)
    if column == "success":
        return np.stack([success_curve(run)[:length] for run in runs])
    return np.stack([moving_average(run.metrics[column][:length], window) for run in runs])


def seed_curve(runs: list[Run], column: str, window: int) -> tuple[np.ndarray, np.ndarray]:
    """Mean and sample SD (ddof = 1; 0 for one run) over seeds of :func:`seed_curves`."""
    curves = seed_curves(runs, column, window)
    spread = curves.std(0, ddof=1) if len(runs) > 1 else np.zeros(curves.shape[1])
    return curves.mean(0), spread
