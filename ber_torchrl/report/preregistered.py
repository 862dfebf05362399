"""The pre-registered study (``report preregistered``): its endpoints and its six tests, as
``docs/results/preregistered/PLAN.md`` fixed them before the first run.

A run's arm is the name of its directory's parent (``runs/<task>/<arm>/seed<N>``), since
arms such as ``ber_her_rf`` share their ``algo.name``. Env steps hold every backward trial.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ber_torchrl.episodes import EPISODE_WINDOW, first_episode_reaching
from ber_torchrl.evaluation.paired_tests import holm, wilcoxon_signed_rank
from ber_torchrl.evaluation.runs import RunError, finished_run_dirs, load_run
from ber_torchrl.evaluation.seed_statistics import (
    iqm,
    probability_of_improvement,
    stratified_bootstrap,
)
from ber_torchrl.evaluation.tables import write_csv, write_markdown
from ber_torchrl.report import robotics
from ber_torchrl.report.runs import moving_average

#: PLAN.md's confirmatory family: (name, task, X, Y, endpoint).
HYPOTHESES = (
    ("H1", "fetch_reach", "ber_her_rf", "her", "steps_to_90"),
    ("H2", "fetch_reach", "ber_her", "her", "steps_to_90"),
    ("H3", "point_maze_open", "ber_her_r", "her", "auc"),
    ("H4", "point_maze_open", "ber_her", "her", "auc"),
    ("H5", "random_target", "ber", "ddpg", "auc"),
    ("H6", "random_target", "ber_handoff", "ddpg", "auc"),
)
ALPHA = 0.05
#: The collapse line of docs/results/snake/collapse.md: below 0.2 after first reaching 0.5.
COLLAPSE_FROM, COLLAPSE_BELOW = 0.5, 0.2


@dataclass
class Endpoints:
    """One run's endpoints (PLAN.md, "Endpoints"); ``np.inf`` steps: the level never reached."""

    task: str
    arm: str
    seed: int
    steps_to_50: float
    steps_to_90: float
    test_steps: np.ndarray  # env steps at each greedy test (empty: no periodic test)
    test_success: np.ndarray
    final_steps: float
    collapsed: bool
    final_test: float
    wall_s: float


def _steps_to(successes: np.ndarray, steps: np.ndarray, level: float) -> float:
    episode = first_episode_reaching(successes, level)
    return np.inf if episode is None else float(steps[episode - 1])


def collapsed(successes: np.ndarray) -> bool:
    """The moving success over the last 50 episodes first reaches 0.5, then falls below 0.2."""
    moving = moving_average(successes, EPISODE_WINDOW)
    reached = np.flatnonzero(moving >= COLLAPSE_FROM)
    return bool(len(reached) and (moving[reached[0] :] < COLLAPSE_BELOW).any())


def _endpoints(task, arm, seed, successes, steps, tests, final_test, wall_s) -> Endpoints:
    test_steps, test_success = tests
    return Endpoints(
        task=task,
        arm=arm,
        seed=seed,
        steps_to_50=_steps_to(successes, steps, 0.5),
        steps_to_90=_steps_to(successes, steps, 0.9),
        test_steps=test_steps,
        test_success=test_success,
        final_steps=float(steps[-1]),
        collapsed=collapsed(successes),
        final_test=final_test,
        wall_s=wall_s,
    )


def ours(path: Path) -> Endpoints:
    """A run of ``train.py`` with ``eval_every`` (its ``test_success`` column)."""
    run = load_run(path)
    if run.episode_successes is None:
        raise RunError(f"{path}: metrics.csv holds no episode_successes")
    env_steps = run.metrics["env_steps"]
    per_epoch = len(run.episode_successes) // len(env_steps)
    tested = run.metrics.get("test_success", np.full(len(env_steps), np.nan))
    done = ~np.isnan(tested)
    return _endpoints(
        run.config.task.name,
        path.parent.name,
        int(run.config.seed),
        run.episode_successes,
        np.repeat(env_steps, per_epoch),
        (env_steps[done].astype(float), tested[done]),
        float(run.summary.get("eval_success", np.nan)),
        float(run.summary["wall_s"]),
    )


def sb3(path: Path) -> Endpoints:
    """A run of ``benchmarks/sb3_goal_her.py``: no periodic test, so no AUC."""
    run = robotics.sb3(path)
    no_test = (np.array([]), np.array([]))
    return _endpoints(
        run.task,
        path.parent.name,
        run.seed,
        run.successes,
        run.steps,
        no_test,
        run.test_success,
        run.wall_s,
    )


def find_endpoints(paths: list[Path]) -> list[Endpoints]:
    """Every finished run at or below ``paths``, ours and SB3's."""
    for path in paths:
        if not path.is_dir():
            raise RunError(f"{path}: no such directory")
    with_config = [path for path in paths if next(path.rglob("config.yaml"), None)]
    found = [ours(run_dir) for run_dir in finished_run_dirs(with_config)] if with_config else []
    for path in paths:
        done = (f.parent for f in sorted(path.rglob("episodes.csv")))
        found += [sb3(run_dir) for run_dir in done if (run_dir / "summary.json").is_file()]
    if not found:
        raise RunError(f"no finished runs under {', '.join(map(str, paths))}")
    return found


def auc(run: Endpoints, width: float) -> float:
    """The area under the greedy test-success curve over env steps [0, ``width``], over
    ``width``: linear between tests, constant before the first and after the last (so the
    trapezoids on the tests inside the range, and its ends, are exact)."""
    if not len(run.test_steps):
        return np.nan
    inside = run.test_steps[(run.test_steps > 0) & (run.test_steps < width)]
    x = np.concatenate([[0.0], inside, [width]])
    y = np.interp(x, run.test_steps, run.test_success)
    return float(((y[1:] + y[:-1]) / 2 * np.diff(x)).sum() / width)


def _scores(runs: list[Endpoints], endpoint: str, width: float) -> np.ndarray:
    """Each run's score on ``endpoint``, higher better: −steps (−inf never), or the AUC."""
    if endpoint == "auc":
        return np.array([auc(r, width) for r in runs])
    return -np.array([getattr(r, endpoint) for r in runs])


def _interval(values: np.ndarray, digits: int = 0) -> str:
    """The IQM and its 95 % stratified bootstrap interval (``inf``: unreached runs)."""
    low, high = stratified_bootstrap([values], iqm)
    return f"{iqm(values):.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"


#: The tests table's columns, in order.
TEST_COLUMNS = (
    "hypothesis",
    "task",
    "comparison",
    "endpoint",
    "pairs",
    "iqm_x",
    "iqm_y",
    "improvement",
    "w_plus",
    "p",
    "holm_p",
    "verdict",
)


def hypothesis_rows(runs: list[Endpoints]) -> list[dict]:
    """One row per hypothesis: the pairs, the IQMs, the probability of improvement, W⁺ and
    p, Holm's adjusted p and the verdict (PLAN.md's rule); "pending" without pairs."""
    by = {(r.task, r.arm, r.seed): r for r in runs}
    rows, p_values = [], []
    for name, task, x, y, endpoint in HYPOTHESES:
        seeds = sorted(s for (t, a, s) in by if t == task and a == x and (t, y, s) in by)
        pairs = [(by[task, x, s], by[task, y, s]) for s in seeds]
        row = dict.fromkeys(TEST_COLUMNS, "")
        row.update(hypothesis=name, task=task, comparison=f"{x} vs {y}")
        row.update(endpoint=endpoint, pairs=len(pairs), verdict="pending (no pairs yet)")
        if not pairs:
            rows.append(row)
            p_values.append(np.nan)
            continue
        width = min(r.final_steps for pair in pairs for r in pair)
        first = _scores([p[0] for p in pairs], endpoint, width)
        second = _scores([p[1] for p in pairs], endpoint, width)
        sign, digits = (1, 3) if endpoint == "auc" else (-1, 0)  # in the endpoint's units
        poi, (low, high) = probability_of_improvement([first], [second])
        w_plus, p = wilcoxon_signed_rank(first, second)
        row.update(
            iqm_x=_interval(sign * first, digits),
            iqm_y=_interval(sign * second, digits),
            improvement=f"{poi:.2f} [{low:.2f}, {high:.2f}]",
            w_plus=w_plus,
            p=p,
            _low=low,
            _high=high,
        )
        rows.append(row)
        p_values.append(p)
    tested = [i for i, p in enumerate(p_values) if not np.isnan(p)]
    for i, adjusted in zip(tested, holm([p_values[i] for i in tested]), strict=True):
        row = rows[i]
        row["holm_p"] = f"{adjusted:.4f}"
        row["p"] = f"{row['p']:.4f}"
        low, high = row.pop("_low"), row.pop("_high")
        if adjusted < ALPHA and low > 0.5:
            row["verdict"] = "supported"
        elif adjusted < ALPHA and high < 0.5:
            row["verdict"] = "contradicted"
        else:
            row["verdict"] = "not resolved"
    return rows


def arm_rows(runs: list[Endpoints]) -> list[dict]:
    """Per task and arm, the descriptive endpoints and the hours the runs took."""
    groups: dict[tuple[str, str], list[Endpoints]] = {}
    for r in sorted(runs, key=lambda r: (r.task, r.arm, r.seed)):
        groups.setdefault((r.task, r.arm), []).append(r)
    rows = []
    for (task, arm), group in groups.items():
        to_90 = np.array([r.steps_to_90 for r in group])
        rows.append(
            {
                "task": task,
                "arm": arm,
                "seeds": len(group),
                "steps_to_50_iqm": _interval(np.array([r.steps_to_50 for r in group])),
                "steps_to_90_iqm": _interval(to_90),
                "reached_90": f"{int(np.isfinite(to_90).sum())}/{len(group)}",
                "collapsed": f"{sum(r.collapsed for r in group)}/{len(group)}",
                "final_test_mean": f"{np.mean([r.final_test for r in group]):.2f}",
                "hours": f"{sum(r.wall_s for r in group) / 3600:.2f}",
            }
        )
    return rows


PREAMBLE = """\
The pre-registered study's tests (docs/results/preregistered/PLAN.md): per hypothesis the
pairs by seed, each arm's IQM of the endpoint with its 95 % stratified bootstrap interval
(10,000 resamples, generator seed 0), the probability that X beats Y (a tie counting 1/2)
with its interval, Wilcoxon's exact signed-rank W⁺ and two-sided p, Holm's adjusted p over
the hypotheses tested so far, and the verdict by the plan's rule. Steps are env steps with
the backward trials; AUC is the normalised area under the greedy test-success curve.

"""


def report_preregistered(paths: list[Path], out: Path) -> list[Path]:
    """``preregistered_tests.md``/``.csv`` and ``preregistered_arms.md``/``.csv``."""
    runs = find_endpoints(paths)
    out.mkdir(parents=True, exist_ok=True)
    tests, arms = hypothesis_rows(runs), arm_rows(runs)
    return [
        write_markdown(out / "preregistered_tests.md", tests, PREAMBLE),
        write_csv(out / "preregistered_tests.csv", tests),
        write_markdown(out / "preregistered_arms.md", arms),
        write_csv(out / "preregistered_arms.csv", arms),
    ]
