"""The snake study's training tables (``report snake``): per training task and algorithm
(``snake_training``), run by run (``snake_runs``), and BER against each algorithm over seeds
(``snake_comparisons.md``).

Episodes to 90 % are given twice. Over each run's own window (``window_episodes``: the
paper's 50 episodes, or 56 for a run recorded before the loop kept each episode's success),
as mean ± sample SD over the seeds that reached it. And over the paper's 50 episodes for
every run: exactly where the run recorded its episodes, else bounded by
:func:`~ber_torchrl.report.runs.reach_bounds`; a figure of bounded runs is the range
"low to high" of the figure at the earliest and at the latest episodes (each statistic used
here grows with every value, so the range holds the exact figure; an interval's range runs
from the low end at the earliest to the high end at the latest). A level never reached
counts as ``np.inf``: ranked last, cut off by the IQM while few.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ber_torchrl.episodes import SUCCESS_LEVEL
from ber_torchrl.evaluation.runs import Run
from ber_torchrl.evaluation.seed_statistics import (
    BOOT_SEED,
    N_BOOT,
    iqm,
    mann_whitney,
    probability_of_improvement,
    sample_sd,
    stratified_bootstrap,
)
from ber_torchrl.evaluation.tables import write_csv, write_markdown
from ber_torchrl.report.runs import (
    COLLAPSE_AFTER,
    COLLAPSE_BELOW,
    collapses,
    episodes_to_reach,
    lowest_after_success,
    reach_bounds,
    run_window,
    success_curve,
    window_episodes,
)

#: The metrics.csv columns whose last window's mean the table gives (the success column's is
#: its moving success at the end).
FINAL_COLUMNS = ("return", "success", "distance", "deflection")
BOOTSTRAP = (
    f"stratified bootstrap over seeds ({N_BOOT:,} resamples, generator seed {BOOT_SEED}, "
    "percentile 95 % interval; a group of 3 seeds has only 10 distinct resamples)"
)


def _bounds(runs: list[Run], level: float) -> tuple[np.ndarray, np.ndarray]:
    """Per run the earliest and the latest first episode at ``level`` in the 50-episode window
    (equal where exact); ``np.inf`` where it is not reached."""
    pairs = [reach_bounds(run, level) for run in runs]
    return tuple(np.array([np.inf if p[k] is None else p[k] for p in pairs]) for k in (0, 1))


def _number(value: float) -> str:
    """An episode count ('never': not reached)."""
    return "never" if value == np.inf else f"{value:.0f}"


def _signed(value: float) -> str:
    """A difference of episode counts; ±∞ where only one of the two reaches the level."""
    return ("∞" if value > 0 else "-∞") if np.isinf(value) else f"{value:+.0f}"


def _range(low: float, high: float) -> str:
    """'low to high' of a figure computed at the earliest and at the latest episodes."""
    low_text, high_text = _number(low), _number(high)
    return low_text if low_text == high_text else f"{low_text} to {high_text}"


def _mean_over_reached(episodes: list[int | None]) -> str:
    """'mean ± sample SD (k/n)' over the seeds that reached the level; '–' if none did."""
    reached = [e for e in episodes if e is not None]
    share = f"({len(reached)}/{len(episodes)})"
    if not reached:
        return f"– {share}"
    if len(reached) == 1:
        return f"{reached[0]:.0f} {share}"
    return f"{np.mean(reached):.0f} ± {sample_sd(reached):.0f} {share}"


def _difference(a: np.ndarray, b: np.ndarray, axis: int) -> np.ndarray:
    """IQM(a) − IQM(b); 0 where neither reaches the level (inf − inf)."""
    with np.errstate(invalid="ignore"):
        difference = iqm(a, axis) - iqm(b, axis)
    return np.nan_to_num(difference, nan=0.0, posinf=np.inf, neginf=-np.inf)


def training_rows(groups: dict[tuple, list[Run]]) -> list[dict]:
    """Per (task, algo): the last window's mean of each curve and the greedy test figures of
    ``summary.json``, mean over seeds; episodes to 50 and 90 % over each run's window, and
    over the paper's 50 episodes the mean over the seeds that reached them, to 90 % also the
    IQM over all seeds and its bootstrap interval; and the collapses."""
    rows = []
    for (task, algo), runs in groups.items():
        row = {
            "task": task,
            "algo": algo,
            "seeds": len(runs),
            "epochs": int(min(len(run.metrics["epoch"]) for run in runs)),
            "window_episodes": "/".join(sorted({str(window_episodes(run)) for run in runs})),
        }
        for column in FINAL_COLUMNS:
            row[f"final_{column}_mean50"] = np.mean(
                [
                    success_curve(run)[-1]
                    if column == "success"
                    else run.metrics[column][-run_window(run) :].mean()
                    for run in runs
                ]
            )
        for key in ("eval_success", "eval_return", "eval_velocity"):
            row[key] = np.mean([run.summary.get(key, np.nan) for run in runs])
        reached = [run.summary.get("epochs_to_90") for run in runs]
        row["reached_90"] = f"{sum(r is not None for r in reached)}/{len(runs)}"
        for level in (0.5, SUCCESS_LEVEL):
            row[f"episodes_to_{level * 100:.0f}"] = _mean_over_reached(
                [episodes_to_reach(run, level) for run in runs]
            )
        for level in (0.5, SUCCESS_LEVEL):
            lows, highs = _bounds(runs, level)
            hit = np.isfinite(lows)
            mean = _range(lows[hit].mean(), highs[hit].mean()) if hit.any() else "–"
            row[f"to_{level * 100:.0f}_in_50_mean"] = f"{mean} ({hit.sum()}/{len(runs)})"
        row["to_90_in_50_iqm"] = _range(iqm(lows), iqm(highs))
        row["to_90_in_50_iqm_95ci"] = _interval(lows, highs)
        falls = [len(collapses(run)) for run in runs]
        row["collapses"] = f"{sum(falls)} ({sum(f > 0 for f in falls)}/{len(runs)} runs)"
        row["wall_s_mean"] = np.mean([run.summary["wall_s"] for run in runs])
        rows.append({k: f"{v:.4g}" if isinstance(v, float) else v for k, v in row.items()})
    return rows


def _interval(lows: np.ndarray, highs: np.ndarray) -> str:
    """The bootstrap interval of the IQM: its low end at the earliest episodes, its high end
    at the latest (the resamples are the same, the generator's seed being fixed)."""
    if len(lows) < 2:
        return ""
    low, high = stratified_bootstrap([lows], iqm)[0], stratified_bootstrap([highs], iqm)[1]
    return f"[{_number(low)}, {_number(high)}]"


def run_rows(groups: dict[tuple, list[Run]]) -> list[dict]:
    """One row per run: its window, episodes to 50 and 90 % over it and over the paper's 50
    episodes (exact, or 'earliest to latest'), the greedy test success, the lowest moving
    success after 0.5 and the collapses."""
    rows = []
    for (task, algo), runs in groups.items():
        for run in sorted(runs, key=lambda run: int(run.config.seed)):
            row = {"task": task, "algo": algo, "seed": int(run.config.seed)}
            row["window_episodes"] = window_episodes(run)
            for level in (0.5, SUCCESS_LEVEL):
                reached = episodes_to_reach(run, level)
                row[f"episodes_to_{level * 100:.0f}"] = "never" if reached is None else reached
            for level in (0.5, SUCCESS_LEVEL):
                low, high = reach_bounds(run, level)
                row[f"to_{level * 100:.0f}_in_50"] = _range(
                    np.inf if low is None else low, np.inf if high is None else high
                )
            row["eval_success"] = run.summary.get("eval_success", "")
            lowest = lowest_after_success(run)
            row["lowest_after_50"] = "never at 0.5" if lowest is None else round(lowest, 4)
            row["collapses"] = "; ".join(map(str, collapses(run))) or "none"
            rows.append(row)
    return rows


def comparison_rows(
    groups: dict[tuple, list[Run]], reference: str = "ber", level: float = SUCCESS_LEVEL
) -> list[dict]:
    """Per task, ``reference`` against each other algorithm with 2 seeds or more, on episodes
    to ``level`` over the paper's 50 episodes: each one's median and IQM over seeds, the IQM's
    difference with its stratified bootstrap interval, Mann-Whitney's exact test, and P(first),
    the probability of improvement of the reference (a run of it reaches ``level`` in fewer
    episodes than a run of the other, a tie counting 1/2) with its interval."""
    rows = []
    for (task, algo), runs in groups.items():
        first = groups.get((task, reference))
        if algo == reference or first is None or min(len(first), len(runs)) < 2:
            continue
        (low1, high1), (low2, high2) = _bounds(first, level), _bounds(runs, level)
        # the extremes: the reference at its earliest against the other at its latest, and back
        slow = stratified_bootstrap([low1, high2], _difference)[0]
        fast = stratified_bootstrap([high1, low2], _difference)[1]
        (u_low, p_one), (u_high, p_two) = mann_whitney(low1, high2), mann_whitney(high1, low2)
        # P(reference first) at the extremes: the reference early (best), then late (worst)
        best = probability_of_improvement([-low1], [-high2])
        worst = probability_of_improvement([-high1], [-low2])
        rows.append(
            {
                "task": task,
                "episodes to": f"{level * 100:g} %",
                "comparison": f"{reference} vs {algo}",
                "seeds": f"{len(first)} vs {len(runs)}",
                "median": f"{_range(np.median(low1), np.median(high1))} vs "
                f"{_range(np.median(low2), np.median(high2))}",
                "IQM": f"{_range(iqm(low1), iqm(high1))} vs {_range(iqm(low2), iqm(high2))}",
                "IQM difference": " to ".join(
                    dict.fromkeys(
                        _signed(d)
                        for d in (_difference(low1, high2, 0), _difference(high1, low2, 0))
                    )
                ),
                "its 95 % interval": f"[{_signed(slow)}, {_signed(fast)}]",
                "Mann-Whitney U": " / ".join(sorted({f"{u_low:g}", f"{u_high:g}"})),
                "p (exact, two-sided)": " / ".join(sorted({f"{p_one:.3f}", f"{p_two:.3f}"})),
                "P(first)": " to ".join(dict.fromkeys(f"{p:.2f}" for p, _ in (worst, best))),
                "P's 95 % interval": f"[{worst[1][0]:.2f}, {best[1][1]:.2f}]",
            }
        )
    return rows


def _pairs(groups: dict[tuple, list[Run]]) -> list[tuple[str, str]]:
    """Each pair of algorithms once, a BER first (the paper's ``ber`` before its variants)."""
    algos = list(dict.fromkeys(algo for _, algo in groups))
    bers = sorted((a for a in algos if a.startswith("ber")), key=lambda a: (a != "ber", a))
    pairs: list[tuple[str, str]] = []
    for reference in bers:
        for other in algos:
            if other != reference and (other, reference) not in pairs:
                pairs.append((reference, other))
    return pairs


def write_training_tables(groups: dict[tuple, list[Run]], out: Path) -> list[Path]:
    """``snake_training.md`` / ``.csv``, ``snake_runs.md`` / ``.csv`` and
    ``snake_comparisons.md`` into ``out``."""
    rows, runs = training_rows(groups), run_rows(groups)
    collapse = (
        f"a collapse: the moving training success falls below {COLLAPSE_BELOW:g} after "
        f"reaching {COLLAPSE_AFTER:g} (over the run's window_episodes)"
    )
    legend = (
        "Training, per task and algorithm (mean over seeds unless said). episodes_to_50 and "
        "episodes_to_90: the first episode whose moving training success over the run's "
        "window_episodes reaches 50 or 90 %, mean ± sample SD (ddof = 1) over the seeds that "
        "reached it (k/n); window_episodes is 50, the paper's window, or 56 (7 epochs of 8) "
        "for runs recorded before the loop kept each episode's success. to_*_in_50_*: the "
        "same over exactly 50 episodes for every run; a range 'low to high' is its value at the "
        "earliest and latest episodes that the per-epoch fractions allow (snake_runs.md): "
        "the mean over the seeds that reached 50 or 90 % (k/n), and for 90 % the "
        "interquartile mean over all seeds "
        f"(never reached ranked last) and its 95 % interval by {BOOTSTRAP}. collapses: how "
        f"many, in how many runs; {collapse}.\n\n"
    )
    written = [
        write_markdown(out / "snake_training.md", rows, legend),
        write_csv(out / "snake_training.csv", rows),
        write_markdown(
            out / "snake_runs.md",
            runs,
            "Training, run by run: the first episode at 50 and 90 % moving training success "
            "over the run's window_episodes, and over exactly 50 episodes (to_*_in_50; "
            "'earliest to latest' where the run kept only each epoch's success fraction), the "
            "greedy test success of summary.json, the lowest moving success after it first "
            f"reached 0.5 (lowest_after_50), and the collapses ({collapse}: the peak "
            "before, the episode it fell below, the lowest, the episode back).\n\n",
        ),
        write_csv(out / "snake_runs.csv", runs),
    ]
    comparisons = [
        row
        for level in (0.5, SUCCESS_LEVEL)
        for reference, other in _pairs(groups)
        for row in comparison_rows(
            {key: runs for key, runs in groups.items() if key[1] in (reference, other)},
            reference,
            level,
        )
    ]
    if comparisons:
        path = out / "snake_comparisons.md"
        write_markdown(
            path,
            comparisons,
            "Each BER (algo ber, ber_distil, …) against each other algorithm over seeds, once "
            "a pair: episodes to 50 and to 90 % training success over exactly 50 episodes "
            "(never reached ranked last), the median and interquartile "
            f"mean of each, the IQM's difference and its 95 % interval by {BOOTSTRAP}, each "
            "algorithm's seeds resampled within it, and Mann-Whitney's exact two-sided test "
            "(every split of the pooled ranks, midranks for ties). P(first): the probability "
            "of improvement (Agarwal et al. 2021), the chance that a run of the BER reaches "
            "the level in fewer episodes than a run of the other, a tie counting 1/2 (two "
            "runs that never reach it tie), and its 95 % interval by the same bootstrap. A "
            "range 'low to high' spans the earliest and latest episodes the per-epoch "
            "fractions allow; the U and p of Mann-Whitney are given at the two extremes (the "
            "reference early and the other late, and back), one value where they agree, P(first) "
            "as the range from the reference late to it early, and its interval from the low end "
            "of the one to the high end of the other.\n\n",
        )
        written.append(path)
    return written
