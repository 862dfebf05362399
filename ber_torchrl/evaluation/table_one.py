"""Table I and the tables beside it, as rows, from the protocol's results (or, through
:class:`Tested`, from the ``per_target.csv`` they were written to).

Table I: per algorithm the average velocity ΔL_0 / t_ep, average distance (mean ΔL_t / ΔL_0),
average deflection (mean Δθ_r) and success rate, each the per-run mean over targets, then
mean ± sample SD (ddof = 1) over seeds. Beside it: success by the target's angle, the figures
run by run and target by target, and the statistics (``evaluation.statistics``).
"""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass

import numpy as np
import torch

from ber_torchrl.evaluation.controllers import PLANNER
from ber_torchrl.evaluation.protocol import Result
from ber_torchrl.evaluation.seed_statistics import BOOT_SEED, N_BOOT, sample_sd
from ber_torchrl.evaluation.statistics import (
    CONTROLLER_CAVEAT,
    interval_rows,
    paired_rows,
    seed_difference_rows,
    seed_rows,
)
from ber_torchrl.evaluation.tables import markdown_table

#: Table I's rows: (label, per-episode statistic, scale).
METRICS = (
    ("average velocity (m/s)", "velocity", 1.0),
    ("average distance (m/m)", "distance", 1.0),
    ("average deflection (rad)", "deflection", 1.0),
    ("success rate (%)", "success", 100.0),
)
#: The paper's column order; other algorithms follow alphabetically, then the planner.
ALGO_ORDER = ("ppo", "her", "ddpg", "ber")
#: Bins of the target angle α = atan2(y, x) ∈ [0, π] (degrees) for the success-by-angle table.
ANGLE_BINS = (0, 30, 60, 90, 120, 150, 180)


@dataclass(frozen=True)
class Tested:
    """What the tables need of one controller's test: its training task, algorithm, seed
    ("" for the planner) and figures per target."""

    task: str
    algo: str
    seed: object
    figures: dict[str, np.ndarray]

    @classmethod
    def of(cls, result: Result) -> Tested:
        controller = result.controller
        return cls(controller.config.task.name, controller.algo, controller.seed, result.figures)


def ordered(algos: Collection[str]) -> list[str]:
    """``algos`` in the tables' column order."""
    known = [a for a in ALGO_ORDER if a in algos]
    others = sorted(a for a in algos if a not in (*ALGO_ORDER, PLANNER))
    return known + others + ([PLANNER] if PLANNER in algos else [])


def table_one(results: list[Tested]) -> dict[str, dict]:
    """Per training task and algorithm, each Table I metric as (mean, sample SD) over seeds
    of the per-run mean over targets (SD NaN for one seed), and ``"seeds"``: {task: {algo:
    {key: (mean, sd)}}}."""
    tables: dict[str, dict] = {}
    for result in results:
        column = tables.setdefault(result.task, {}).setdefault(result.algo, {})
        for _, key, scale in METRICS:
            column.setdefault(key, []).append(scale * float(result.figures[key].mean()))
    for task, columns in tables.items():
        tables[task] = {
            algo: {
                "seeds": len(columns[algo]["success"]),
                **{k: (np.mean(v), sample_sd(v)) for k, v in columns[algo].items()},
            }
            for algo in ordered(columns)
        }
    return dict(sorted(tables.items()))


def table_rows(columns: dict, numeric: bool) -> list[dict]:
    """Table I as rows (one per metric, one column per algorithm): 'mean ± sample SD' strings
    (the mean alone for one seed), or with ``numeric`` a ``<algo>_mean`` and ``<algo>_sd``
    column each (the SD empty for one seed)."""
    rows = []
    for label, key, _ in METRICS:
        row: dict = {"metric": label}
        for algo, column in columns.items():
            mean, sd = column[key]
            known = not np.isnan(sd)
            if numeric:
                row[f"{algo}_mean"], row[f"{algo}_sd"] = f"{mean:.6g}", f"{sd:.6g}" if known else ""
            else:
                row[algo] = f"{mean:.4f} ± {sd:.4f}" if known else f"{mean:.4f}"
        rows.append(row)
    seeds = {algo: column["seeds"] for algo, column in columns.items()}
    if numeric:
        seeds = {
            f"{a}_{s}": n if s == "mean" else "" for a, n in seeds.items() for s in ("mean", "sd")
        }
    rows.append({"metric": "seeds", **seeds})
    return rows


def run_rows(results: list[Result], goals: torch.Tensor) -> tuple[list[dict], list[dict]]:
    """The figures run by run (the mean over targets) and target by target."""
    per_run, per_target = [], []
    for result in results:
        controller, figures = result.controller, result.figures
        ident = {
            "run": controller.name,
            "task": controller.config.task.name,
            "algo": controller.algo,
            "seed": controller.seed,
            "epochs": controller.epochs,
            "max_steps": controller.config.task.max_steps,
        }
        means = {k: f"{v.mean():.6g}" for k, v in figures.items()}
        per_run.append({**ident, "targets": len(goals), **means})
        for index, goal in enumerate(goals.tolist()):
            per_target.append(
                {
                    **ident,
                    "target": index,
                    "x": f"{goal[0]:.4f}",
                    "y": f"{goal[1]:.4f}",
                    **{k: f"{v[index]:.6g}" for k, v in figures.items()},
                }
            )
    return per_run, per_target


def angle_rows(results: list[Tested], goals: torch.Tensor) -> list[dict]:
    """Success (%) per α bin (rows) and algorithm (columns, pooled over seeds): which
    directions a controller reaches (a robot that cannot turn succeeds only near 0 and 180°)."""
    alpha = np.degrees(np.arctan2(goals[:, 1].numpy(), goals[:, 0].numpy()))
    bins = np.digitize(alpha, ANGLE_BINS[1:-1])
    pooled: dict[str, list[np.ndarray]] = {}
    for result in results:
        pooled.setdefault(result.algo, []).append(result.figures["success"])
    rows = []
    for k, (low, high) in enumerate(zip(ANGLE_BINS[:-1], ANGLE_BINS[1:], strict=True)):
        row: dict = {"alpha (deg)": f"{low}-{high}", "targets": int((bins == k).sum())}
        for algo in ordered(pooled):
            success = np.stack(pooled[algo])[:, bins == k]
            row[algo] = f"{100 * success.mean():.0f}" if success.size else ""
        rows.append(row)
    return rows


def statistics_text(task: str, results: list[Tested]) -> str:
    """``statistics_<task>.md``: test success over seeds with its bootstrap interval, and
    BER's difference from each baseline over seeds (the algorithms); then each success rate
    with Wilson's interval over the pooled episodes, and BER against each baseline on the
    same (seed, target) pairs (these controllers), with :data:`CONTROLLER_CAVEAT`."""
    outcomes: dict[str, dict] = {}
    for result in results:
        outcomes.setdefault(result.algo, {})[result.seed] = result.figures
    outcomes = {algo: outcomes[algo] for algo in ordered(outcomes)}
    bootstrap = (
        f"stratified bootstrap over seeds ({N_BOOT:,} resamples, generator seed {BOOT_SEED}, "
        "percentile interval; with 3 seeds a group has only 10 distinct resamples)"
    )
    text = (
        f"Test success on training task {task}, seed by seed: the mean, the sample SD "
        f"(ddof = 1) and the interquartile mean over seeds, and a 95 % interval of the mean "
        f"by {bootstrap}.\n\n{markdown_table(seed_rows(outcomes))}"
    )
    differences = seed_difference_rows(outcomes, "ber")
    if differences:
        text += (
            "\nBER against each baseline over seeds: the difference of mean test success and "
            f"the ratio of mean velocity, with 95 % intervals by the same {bootstrap}, each "
            f"algorithm's seeds resampled within it.\n\n{markdown_table(differences)}"
        )
    text += (
        "\nThe success rates over all test episodes, pooled over targets and seeds, with "
        "Wilson's 95 % interval. It takes the (seed, target) pairs as independent episodes, so "
        "it is an interval for these controllers on these targets, not for the algorithm: "
        f"for that, the interval over seeds above.\n\n{markdown_table(interval_rows(outcomes))}"
    )
    pairs = paired_rows(outcomes, "ber")
    if pairs:
        text += (
            "\nBER against each baseline on the same (seed, target) pairs: success by "
            "McNemar's exact test, average velocity by a paired sign-flip permutation test "
            f"(20,000 rounds, seed 0); p is two-sided. {CONTROLLER_CAVEAT}\n\n"
            f"{markdown_table(pairs)}"
        )
    return text
