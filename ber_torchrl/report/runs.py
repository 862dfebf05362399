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

from ber_torchrl.episodes import paper_episode, window_epochs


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
    config = OmegaConf.load(path / "config.yaml")
    summary = read_summary(path, config)
    try:
        with (path / "metrics.csv").open() as f:
            rows = list(csv.DictReader(f))[: summary["epochs"]]  # later rows: a resume under way
        metrics = {key: np.array([_number(row[key]) for row in rows]) for key in rows[0]}
    except (ValueError, IndexError) as error:
        raise RunError(f"{path}: unreadable metrics.csv ({error})") from None
    return Run(path, config, metrics, summary)


#: JSON number (one type: a float may be written as an integer), integer, integer or null.
NUMBER, INTEGER, INTEGER_OR_NULL = (float, int), (int,), (int, type(None))
_EXPECTED = {NUMBER: "a number", INTEGER: "an integer", INTEGER_OR_NULL: "an integer or null"}
#: The fields of summary.json as ``training.train`` writes them, and their types; a
#: ``*_to_90`` is null when the run never reached 90 %. The ``eval_`` fields are the greedy
#: test's (``training.greedy_test``), written when config.yaml's ``eval_episodes`` > 0; an env
#: adds its own figures beside them (the snake's ``eval_distance``...), numbers too.
SUMMARY_FIELDS: dict[str, tuple[type, ...]] = {
    "epochs": INTEGER,
    "env_steps": INTEGER,
    "wall_s": NUMBER,
    "final_success_mean50": NUMBER,
    "epochs_to_90": INTEGER_OR_NULL,
    "episodes_to_90": INTEGER_OR_NULL,
    "env_steps_to_90": INTEGER_OR_NULL,
    "eval_return": NUMBER,
    "eval_success": NUMBER,
    "eval_length": NUMBER,
}
EVAL_PREFIX = "eval_"


def read_summary(run_dir: Path, config: DictConfig | None = None) -> dict:
    """The summary.json of a finished run, checked against ``SUMMARY_FIELDS`` and the run's
    ``config`` (its config.yaml, read when not given). Raises a one-line RunError naming the
    file and the field unless it is a JSON object holding each field with its type, and its
    ``epochs`` agrees with config.yaml, and metrics.csv (where there is one) has a row for each
    epoch. Rows after them are an extension of the run under way, or killed before its first
    checkpoint, which a resume drops; readers use the first ``epochs`` rows."""

    def damaged(what: str) -> RunError:
        path = run_dir / "summary.json"
        return RunError(f"{path}: {what}; the run's summary is damaged — rerun or remove it")

    try:
        summary = json.loads((run_dir / "summary.json").read_text())
    except ValueError as error:  # also a file that is not UTF-8
        raise damaged(f"not valid JSON ({error})") from None
    if not isinstance(summary, dict):
        raise damaged(f"holds {_described(summary)}, not an object of fields")
    if config is None:
        config = OmegaConf.load(run_dir / "config.yaml")
    tested = (OmegaConf.select(config, "eval_episodes", default=0) or 0) > 0
    env_figures = {key: NUMBER for key in summary if key.startswith(EVAL_PREFIX)}
    for field, types in {**SUMMARY_FIELDS, **env_figures}.items():
        if field not in summary:
            if tested or not field.startswith(EVAL_PREFIX):
                raise damaged(f"{field} is missing")
            continue
        value = summary[field]
        if isinstance(value, bool) or not isinstance(value, types):
            raise damaged(f"{field} is {_described(value)}, not {_EXPECTED[types]}")
    epochs = OmegaConf.select(config, "epochs")
    if summary["epochs"] != epochs:
        raise damaged(f"epochs is {summary['epochs']} but config.yaml says {epochs}")
    if (run_dir / "metrics.csv").is_file():
        try:
            with (run_dir / "metrics.csv").open() as f:
                rows = sum(1 for _ in csv.DictReader(f))
        except (ValueError, csv.Error) as error:
            raise RunError(f"{run_dir / 'metrics.csv'}: unreadable ({error})") from None
        if rows < epochs:
            raise RunError(
                f"{run_dir / 'metrics.csv'}: {rows} rows but summary.json says {epochs} epochs; "
                "the run's outputs disagree — rerun or remove it"
            )
    return summary


def _described(value) -> str:
    """A JSON value in a message: a scalar as written (cut short), else its kind."""
    if isinstance(value, list | dict):
        return "a list" if isinstance(value, list) else "an object"
    text = json.dumps(value)
    text = text if len(text) <= 40 else text[:37] + "..."
    return f"{text} (a string)" if isinstance(value, str) else text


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
    return None if epoch is None else paper_episode(epoch + 1, episodes_per_epoch(run))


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
