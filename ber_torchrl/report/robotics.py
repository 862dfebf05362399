"""The robotics study (``report robotics``, ``docs/results/robotics/``): this project's
learners and Stable-Baselines3's DDPG + HER (``benchmarks/sb3_goal_her.py``) on gymnasium
goal tasks, run for the same number of forward episodes each.

Every run becomes one :class:`Learning`: each forward training episode's success in order,
and the env steps taken by the end of it. Our runs take ``task.num_envs`` episodes side by
side in an epoch, so their episodes share the epoch's step count, and that count holds
BER's backward trials too: they are env steps a real robot would take. The curves and the
steps to 90 % are read against those steps, so BER pays for its trials there.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from omegaconf import OmegaConf  # noqa: E402

from ber_torchrl.episodes import EPISODE_WINDOW, SUCCESS_LEVEL, first_episode_reaching  # noqa: E402
from ber_torchrl.evaluation.runs import RunError, finished_run_dirs, load_run, note  # noqa: E402
from ber_torchrl.evaluation.seed_statistics import (  # noqa: E402
    BOOT_SEED,
    N_BOOT,
    iqm,
    sample_sd,
    stratified_bootstrap,
)
from ber_torchrl.evaluation.tables import write_csv, write_markdown  # noqa: E402
from ber_torchrl.report.aggregates import BOOTSTRAP, improvement_rows, plot_profiles  # noqa: E402
from ber_torchrl.report.figures import BAND, STYLES, draw_curve, draw_level  # noqa: E402
from ber_torchrl.report.runs import moving_average  # noqa: E402

SB3 = "sb3_her"
#: The learners in table order (others after them).
LEARNERS = ("ddpg", "her", "ber", "ber_her", SB3)
#: Each arm and the base it is compared with: a BER against the learner it extends, our HER
#: against SB3's.
BASES = {"ber": "ddpg", "ber_her": "her", "ber_her_handoff": "her", "her": SB3}
GRID = 100  # points of each curve
#: The profiles' colours: the curves'.
PROFILE_COLORS = {learner: color for learner, (color, _) in STYLES.items()}


@dataclass
class Learning:
    """One run: the task, the learner, the seed, each forward episode's success in order and
    the env steps by its end, the wall time and the greedy test success."""

    task: str
    learner: str
    seed: int
    successes: np.ndarray
    steps: np.ndarray
    wall_s: float
    test_success: float


def ours(path: Path) -> Learning | None:
    """A run of ``train.py`` on a gymnasium goal task (None for any other task)."""
    run = load_run(path)
    if OmegaConf.select(run.config, "task.env.env_id") is None:
        return None
    if run.episode_successes is None:
        raise RunError(f"{path}: metrics.csv holds no episode_successes")
    per_epoch = len(run.episode_successes) // len(run.metrics["epoch"])
    return Learning(
        task=run.config.task.name,
        learner=run.config.algo.name,
        seed=int(run.config.seed),
        successes=run.episode_successes,
        steps=np.repeat(run.metrics["env_steps"], per_epoch),
        wall_s=float(run.summary["wall_s"]),
        test_success=float(run.summary.get("eval_success", np.nan)),
    )


def sb3(path: Path) -> Learning:
    """A run of ``benchmarks/sb3_goal_her.py`` (``episodes.csv`` and ``summary.json``)."""
    summary = json.loads((path / "summary.json").read_text())
    with open(path / "episodes.csv", newline="") as file:
        rows = list(csv.DictReader(file))
    return Learning(
        task=summary["task"],
        learner=SB3,
        seed=int(summary["seed"]),
        successes=np.array([float(r["success"]) for r in rows]),
        steps=np.array([int(r["env_steps"]) for r in rows]),
        wall_s=float(summary["wall_s"]),
        test_success=float(summary["eval_success"]),
    )


def find_learnings(paths: list[Path]) -> list[Learning]:
    """Every finished run at or below ``paths``: ours (config.yaml) and SB3's (episodes.csv)."""
    for path in paths:
        if not path.is_dir():
            raise RunError(f"{path}: no such directory")
    with_config = [path for path in paths if next(path.rglob("config.yaml"), None)]
    found = [ours(path) for path in finished_run_dirs(with_config)] if with_config else []
    found = [learning for learning in found if learning is not None]
    for path in paths:
        for csv_file in sorted(path.rglob("episodes.csv")):
            if (csv_file.parent / "summary.json").is_file():
                found.append(sb3(csv_file.parent))
            else:
                note(f"{csv_file.parent}: not finished, left out")
    if not found:
        raise RunError(f"no finished goal-task runs under {', '.join(map(str, paths))}")
    return found


def moving_success(learning: Learning) -> np.ndarray:
    """The moving success over the last 50 episodes (fewer at the start), per episode."""
    return moving_average(learning.successes, EPISODE_WINDOW)


def on_grid(learning: Learning, grid: np.ndarray) -> np.ndarray:
    """The moving success at each env step of ``grid``: that of the last episode ended by
    then (0 before the first)."""
    ended = np.searchsorted(learning.steps, grid, side="right")
    return np.where(ended > 0, moving_success(learning)[np.maximum(ended - 1, 0)], 0.0)


def reached(learning: Learning) -> tuple[float, float]:
    """The first episode whose last 50 reach 90 % success, and the env steps by its end;
    ``np.inf`` for both where none does."""
    episode = first_episode_reaching(learning.successes, SUCCESS_LEVEL)
    if episode is None:
        return np.inf, np.inf
    return float(episode), float(learning.steps[episode - 1])


def _interval(values: np.ndarray, statistic) -> str:
    low, high = stratified_bootstrap([values], statistic)
    return f"[{_short(low)}, {_short(high)}]"


def _short(value: float) -> str:
    return "never" if np.isinf(value) else f"{value:.3g}" if abs(value) < 1000 else f"{value:.0f}"


def table_rows(groups: dict[tuple[str, str], list[Learning]]) -> list[dict]:
    """Per task and learner: the figures over seeds (each interval over seeds)."""
    rows = []
    for (task, learner), runs in groups.items():
        episodes, steps = (np.array(v) for v in zip(*(reached(run) for run in runs), strict=True))
        tests = np.array([run.test_success for run in runs])
        walls = np.array([run.wall_s for run in runs])
        rows.append(
            {
                "task": task,
                "learner": learner,
                "seeds": len(runs),
                "episodes": int(min(len(run.successes) for run in runs)),
                "env_steps_mean": f"{np.mean([run.steps[-1] for run in runs]):.0f}",
                "test_success_mean": f"{tests.mean():.2f}",
                "test_success_95ci": _interval(tests, np.mean),
                "final_success_mean50": f"{np.mean([moving_success(r)[-1] for r in runs]):.2f}",
                "reached_90": f"{int(np.isfinite(steps).sum())}/{len(runs)}",
                "env_steps_to_90_iqm": _short(float(iqm(steps))),
                "env_steps_to_90_95ci": _interval(steps, iqm),
                "episodes_to_90_iqm": _short(float(iqm(episodes))),
                "wall_s_mean": f"{walls.mean():.0f}",
                "wall_s_sd": f"{sample_sd(walls):.0f}" if len(walls) > 1 else "",
            }
        )
    return rows


PREAMBLE = (
    "Per task and learner, over seeds. test_success: the greedy policy's success on the "
    "run's test episodes, mean and its 95 % interval; final_success_mean50: the moving "
    "training success over the last 50 episodes at the end; reached_90: the seeds whose "
    "moving success over the last 50 episodes reached 90 %; env_steps_to_90: the env steps "
    "(BER's backward trials included) by the end of the first such episode, interquartile "
    "mean over all seeds (never reached ranked last) and its 95 % interval; "
    "episodes_to_90: the same in forward episodes; wall_s: wall time per run, mean and "
    f"sample SD (ddof = 1). Intervals: percentile bootstrap over seeds ({N_BOOT:,} "
    f"resamples, generator seed {BOOT_SEED}).\n\n"
)


def learner_grid(runs: list[Learning]) -> np.ndarray:
    """The env steps a learner's curve is drawn at: 0 to the end of its longest run."""
    return np.linspace(0, max(run.steps[-1] for run in runs), GRID)


def _plot(groups: dict[tuple[str, str], list[Learning]], out: Path) -> list[Path]:
    """Per task, the moving success against env steps: each learner to the end of its longest
    run (a shorter run's last value carried on past its end), mean over seeds and its band."""
    written = []
    for task in sorted({task for task, _ in groups}):
        fig, ax = plt.subplots(figsize=(8, 4.5))
        for (t, learner), runs in groups.items():
            if t != task:
                continue
            grid = learner_grid(runs)
            curves = np.stack([on_grid(run, grid) for run in runs])
            draw_curve(ax, grid, curves, learner, f"{learner} ({len(runs)} seeds)")
        draw_level(ax)
        ax.set(xlabel="env steps (backward trials included)", title=f"{task}\n{BAND}")
        ax.set(ylabel="training success (last 50 episodes)")
        ax.title.set_fontsize(9)
        ax.set_xlim(0, None)
        ax.set_ylim(-0.02, 1.02)
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        fig.tight_layout()
        path = out / f"robotics_{task}.png"
        fig.savefig(path, dpi=120)
        plt.close(fig)
        written.append(path)
    return written


IMPROVEMENT = (
    "Each arm over its base, over seeds: P(X > Y), the chance that a run of X beats a run of "
    "Y (a tie counting 1/2; Agarwal et al. 2021's probability of improvement), per task and "
    "averaged over the tasks both ran, and its 95 % interval by "
    f"{BOOTSTRAP}. test success: the greedy test's; env steps to 90 %: the fewer win, "
    "backward trials included, a run that never reached 90 % losing to one that did and "
    "tying with another that did not. robotics_profiles.png gives the fraction of runs "
    "whose test success is above each threshold; the optimality gap of the test success "
    "(γ = 1) is 1 − its mean, robotics_table.md's test_success_mean.\n\n"
)


def write_aggregates(groups: dict[tuple[str, str], list[Learning]], out: Path) -> list[Path]:
    """``robotics_profiles.png``, and ``robotics_improvement.md``/``.csv`` where an arm and
    its base both ran."""
    tests = {key: np.array([run.test_success for run in runs]) for key, runs in groups.items()}
    steps = {key: -np.array([reached(run)[1] for run in runs]) for key, runs in groups.items()}
    thresholds = np.linspace(0.0, 1.0, 101)
    written = [
        plot_profiles(
            tests, PROFILE_COLORS, out / "robotics_profiles.png", "test success", thresholds
        )
    ]
    rows = improvement_rows({"test success": tests, "env steps to 90 %": steps}, BASES)
    if rows:
        written += [
            write_markdown(out / "robotics_improvement.md", rows, IMPROVEMENT),
            write_csv(out / "robotics_improvement.csv", rows),
        ]
    return written


def _table_order(learning: Learning) -> tuple:
    """By task, then learner as in :data:`LEARNERS` (others after them), then seed."""
    order = list(LEARNERS)
    rank = order.index(learning.learner) if learning.learner in order else len(order)
    return learning.task, rank, learning.learner, learning.seed


def report_robotics(paths: list[Path], out: Path) -> list[Path]:
    """``robotics_table.md``/``.csv``, ``robotics_runs.csv``, a curve per task, and the
    aggregates (:func:`write_aggregates`)."""
    learnings = find_learnings(paths)
    groups: dict[tuple[str, str], list[Learning]] = {}
    for learning in sorted(learnings, key=_table_order):
        groups.setdefault((learning.task, learning.learner), []).append(learning)
    out.mkdir(parents=True, exist_ok=True)
    rows = table_rows(groups)
    per_run = [
        {
            "task": r.task,
            "learner": r.learner,
            "seed": r.seed,
            "episodes": len(r.successes),
            "env_steps": int(r.steps[-1]),
            "episodes_to_90": _short(reached(r)[0]),
            "env_steps_to_90": _short(reached(r)[1]),
            "final_success_mean50": f"{moving_success(r)[-1]:.2f}",
            "test_success": f"{r.test_success:.2f}",
            "wall_s": f"{r.wall_s:.0f}",
        }
        for runs in groups.values()
        for r in runs
    ]
    return [
        write_markdown(out / "robotics_table.md", rows, PREAMBLE),
        write_csv(out / "robotics_table.csv", rows),
        write_csv(out / "robotics_runs.csv", per_run),
        *_plot(groups, out),
        *write_aggregates(groups, out),
    ]
