"""rliable's aggregates in a study's report (Agarwal et al. 2021, Sec. 4): each arm's
probability of improvement over its base, and performance profiles, per task and over the
tasks, with stratified bootstrap intervals (``evaluation/seed_statistics.py``).

A study gives its scores as ``{(task, learner): one score per run}``, a higher score better
(``-steps`` where fewer steps win).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import to_hex  # noqa: E402

from ber_torchrl.evaluation.seed_statistics import (  # noqa: E402
    BOOT_SEED,
    N_BOOT,
    performance_profile,
    probability_of_improvement,
)

Scores = dict[tuple[str, str], np.ndarray]
ALL_TASKS = "all tasks"
BOOTSTRAP = (
    f"stratified bootstrap ({N_BOOT:,} resamples, generator seed {BOOT_SEED}, percentile "
    "95 % interval; each task's runs of each learner resampled within themselves)"
)


def _tasks(scores: Scores, *learners: str) -> list[str]:
    """The tasks, in order, on which every one of ``learners`` has runs."""
    tasks = dict.fromkeys(task for task, _ in scores)
    return [task for task in tasks if all((task, learner) in scores for learner in learners)]


def _panels(scores: Scores, *learners: str) -> list[tuple[str, list[str]]]:
    """(label, tasks): each task alone, then all of them where there are several."""
    tasks = _tasks(scores, *learners)
    return [(task, [task]) for task in tasks] + ([(ALL_TASKS, tasks)] if len(tasks) > 1 else [])


def _interval(low: float, high: float) -> str:
    return f"[{low:.2f}, {high:.2f}]"


def improvement_rows(measures: dict[str, Scores], bases: dict[str, str]) -> list[dict]:
    """Per measure, each arm over its base (``bases``: arm → base) where both ran: per task
    and averaged over the tasks both ran, P(arm > base) and its 95 % interval."""
    rows = []
    for measure, scores in measures.items():
        for arm, base in bases.items():
            for label, tasks in _panels(scores, arm, base):
                arm_runs = [scores[task, arm] for task in tasks]
                base_runs = [scores[task, base] for task in tasks]
                estimate, interval = probability_of_improvement(arm_runs, base_runs)
                rows.append(
                    {
                        "measure": measure,
                        "task": label,
                        "comparison": f"{arm} over {base}",
                        "seeds": " + ".join(
                            f"{len(a)} vs {len(b)}"
                            for a, b in zip(arm_runs, base_runs, strict=True)
                        ),
                        "P(X > Y)": f"{estimate:.2f}",
                        "95 % interval": _interval(*interval),
                    }
                )
    return rows


def _distinct(learners: list[str], colors: dict[str, str]) -> dict[str, str]:
    """``colors``, and for each learner it lacks a colour of matplotlib's cycle no one has."""
    taken = {to_hex(color) for color in colors.values()}
    cycle = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    spare = iter(color for color in cycle if to_hex(color) not in taken)
    return {learner: colors.get(learner) or next(spare) for learner in learners}


def plot_profiles(
    scores: Scores, colors: dict[str, str], path: Path, score: str, thresholds: np.ndarray
) -> Path:
    """Performance profiles: per task and over all tasks, each learner's fraction of runs
    whose ``score`` is above τ, with its 95 % band (the same resamples for every τ)."""
    learners = list(dict.fromkeys(learner for _, learner in scores))
    colors = _distinct(learners, colors)
    panels = _panels(scores)
    fig, axes = plt.subplots(1, len(panels), figsize=(4.5 * len(panels), 4), squeeze=False)
    for ax, (label, tasks) in zip(axes[0], panels, strict=True):
        for learner in learners:
            if any((task, learner) not in scores for task in tasks):
                continue
            profile = performance_profile([scores[task, learner] for task in tasks], thresholds)
            fraction = np.array([estimate for estimate, _ in profile])
            low, high = np.array([interval for _, interval in profile]).T
            color = colors[learner]
            ax.plot(thresholds, fraction, drawstyle="steps-post", color=color, label=learner)
            ax.fill_between(thresholds, low, high, step="post", color=color, alpha=0.15, lw=0)
        ax.set(title=label, xlabel=f"τ ({score})", ylabel=f"fraction of runs with {score} > τ")
        ax.set_ylim(-0.02, 1.02)
    shown = {
        name: line
        for ax in axes[0]
        for line, name in zip(*ax.get_legend_handles_labels(), strict=True)
    }
    fig.legend(shown.values(), shown.keys(), loc="lower center", ncol=len(shown), fontsize=8)
    fig.suptitle("Performance profiles: 95 % bands by stratified bootstrap over runs", fontsize=10)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
