"""Load run directories (config.yaml, metrics.csv, summary.json) and group them by setting."""

from __future__ import annotations

import csv
import json
import math
import sys
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf

from ber_torchrl.runlog.window import window_epochs


class RunError(ValueError):
    """A directory that is not a finished run of the right task; the message says why."""


@dataclass
class Run:
    path: Path
    config: DictConfig
    metrics: dict[str, np.ndarray]
    summary: dict


def note(message: str) -> None:
    """A line on stderr about what a report or evaluation left out."""
    print(f"note: {message}", file=sys.stderr)


def finished_run_dirs(paths: list[Path]) -> list[Path]:
    """The finished run directories at or below ``paths``. A path that is itself a run must
    have finished; in a sweep folder, the runs still going are left out with a note."""
    found: list[Path] = []
    for path in paths:
        if not path.is_dir():
            raise RunError(f"{path}: no such directory")
        if (path / "config.yaml").is_file():
            if not (path / "summary.json").is_file():
                raise RunError(f"{path}: no summary.json (the run has not finished)")
            found.append(path)
            continue
        runs = sorted(c.parent for c in path.rglob("config.yaml"))
        for run in runs:
            if (run / "summary.json").is_file():
                found.append(run)
            else:
                note(f"{run}: not finished, left out")
    if not found:
        raise RunError(f"no finished runs under {', '.join(map(str, paths))}")
    return found


def load_run(path: Path) -> Run:
    """One finished run; raises RunError naming the file that is missing or unreadable."""
    for name in ("config.yaml", "metrics.csv", "summary.json"):
        if not (path / name).is_file():
            raise RunError(f"{path}: no {name} (not a finished run directory)")
    try:
        summary = json.loads((path / "summary.json").read_text())
        with (path / "metrics.csv").open() as f:
            rows = list(csv.DictReader(f))
        metrics = {key: np.array([_number(row[key]) for row in rows]) for key in rows[0]}
    except (ValueError, IndexError) as error:
        raise RunError(f"{path}: unreadable summary.json or metrics.csv ({error})") from None
    return Run(path, OmegaConf.load(path / "config.yaml"), metrics, summary)


def _number(cell: str) -> float:
    """A metrics.csv cell; empty (no value that epoch, e.g. a loss in warm-up) is NaN."""
    return float(cell) if cell else math.nan


def find_runs(paths: list[Path], tasks: tuple[str, ...]) -> list[Run]:
    """The finished runs of ``tasks`` at or below ``paths``; other tasks' runs are left out
    with a note, and none at all is an error."""
    runs = [load_run(path) for path in finished_run_dirs(paths)]
    chosen = [run for run in runs if OmegaConf.select(run.config, "task.name") in tasks]
    if len(chosen) < len(runs):
        note(f"{len(runs) - len(chosen)} run(s) of tasks other than {', '.join(tasks)} left out")
    if not chosen:
        raise RunError(f"no finished {'/'.join(tasks)} runs under {', '.join(map(str, paths))}")
    return chosen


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
    """The paper's 50-episode window of training success, in this run's epochs."""
    return window_epochs(episodes_per_epoch(run))


def episodes_to_reach(run: Run, level: float) -> int | None:
    """Episodes until the moving training success over the last 50 episodes first reaches
    ``level`` (None: never)."""
    epoch = epochs_to_reach(run.metrics["success"], level, run_window(run))
    return None if epoch is None else (epoch + 1) * episodes_per_epoch(run)


def seed_curve(runs: list[Run], column: str, window: int) -> tuple[np.ndarray, np.ndarray]:
    """Mean and std over seeds of the moving-averaged column (truncated to the shortest)."""
    length = min(len(run.metrics[column]) for run in runs)
    curves = np.stack([moving_average(run.metrics[column][:length], window) for run in runs])
    return curves.mean(0), curves.std(0)


def write_csv(path: Path, rows: list[dict]) -> Path:
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return path


def markdown_table(rows: list[dict]) -> str:
    header = list(rows[0])
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(row[key]) for key in header) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def write_markdown(path: Path, rows: list[dict], preamble: str = "") -> Path:
    path.write_text(preamble + markdown_table(rows))
    return path
