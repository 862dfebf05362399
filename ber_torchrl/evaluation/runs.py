"""Find and read finished run directories (config.yaml, metrics.csv, summary.json): the one
loader of ``evaluate``, ``archive`` and ``report``, which refuse a damaged run in one line
(:class:`RunError`) before they write anything."""

from __future__ import annotations

import csv
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf

from ber_torchrl.checkpoint import CHECKPOINT_NAME, POLICY_NAME
from ber_torchrl.config import SNAKE_TASKS, Config, ConfigError
from ber_torchrl.episodes import SUCCESSES_COLUMN, parse_successes
from ber_torchrl.saved_config import load_run_config, load_saved


class RunError(ValueError):
    """A directory that is not a finished run of the right task; the message says why."""


@dataclass
class Run:
    path: Path
    config: DictConfig
    metrics: dict[str, np.ndarray]
    summary: dict
    #: each training episode's success, in episode order; None for a run recorded before
    #: the loop kept them (metrics.csv without ``episode_successes`` in every row)
    episode_successes: np.ndarray | None = None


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


def load_run(path: Path) -> Run:
    """One finished run; raises RunError naming the file that is missing or unreadable."""
    for name in ("config.yaml", "metrics.csv", "summary.json"):
        if not (path / name).is_file():
            raise RunError(f"{path}: no {name} (not a finished run directory)")
    config = read_config(path)
    summary, rows = _read_outputs(path, config)
    try:
        rows = rows[: summary["epochs"]]  # later rows: a resume under way
        cells = [row.pop(SUCCESSES_COLUMN, None) or "" for row in rows]
        metrics = {key: np.array([_number(row[key]) for row in rows]) for key in rows[0]}
        successes = None
        if all(cells):
            successes = np.array([s for cell in cells for s in parse_successes(cell)])
    except (ValueError, IndexError) as error:
        raise RunError(f"{path}: unreadable metrics.csv ({error})") from None
    return Run(path, config, metrics, summary, successes)


#: JSON number (one type: a float may be written as an integer), integer, integer or null.
NUMBER, INTEGER, INTEGER_OR_NULL = (float, int), (int,), (int, type(None))
_EXPECTED = {NUMBER: "a number", INTEGER: "an integer", INTEGER_OR_NULL: "an integer or null"}
#: The fields of summary.json as ``training.train`` writes them, and their types; a
#: ``*_to_90`` is null when the run never reached 90 %. The ``eval_`` fields are the greedy
#: test's (``evaluation.protocol.greedy_test``), written when config.yaml's ``eval_episodes``
#: > 0; an env adds its own figures beside them (the snake's ``eval_distance``...), numbers too.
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
    return _read_outputs(run_dir, config)[0]


def _read_outputs(run_dir: Path, config: DictConfig | None) -> tuple[dict, list[dict] | None]:
    """:func:`read_summary`'s summary and the metrics.csv rows it checked (None: no such
    file), so that a loader reads metrics.csv once."""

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
        config = read_config(run_dir)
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
    if not (run_dir / "metrics.csv").is_file():
        return summary, None
    try:
        with (run_dir / "metrics.csv").open() as f:
            rows = list(csv.DictReader(f))
    except (ValueError, csv.Error) as error:
        raise RunError(f"{run_dir / 'metrics.csv'}: unreadable ({error})") from None
    if len(rows) < epochs:
        raise RunError(
            f"{run_dir / 'metrics.csv'}: {len(rows)} rows but summary.json says {epochs} "
            "epochs; the run's outputs disagree — rerun or remove it"
        )
    return summary, rows


def read_config(run_dir: Path) -> DictConfig:
    """A run's config.yaml, untyped; a one-line RunError naming it if it is damaged."""
    try:
        return load_saved(run_dir / "config.yaml")
    except ConfigError as error:
        raise RunError(str(error)) from None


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


def load_config(run_dir: Path, snake_only: bool = True) -> Config:
    """The typed Config of a run (see :func:`ber_torchrl.saved_config.load_run_config`) on
    the CPU, whatever device trained it, so that an evaluation gives the same figures on
    every machine; with ``snake_only``, of a snake run alone, as Table I's tools test."""
    task_name = OmegaConf.select(read_config(run_dir), "task.name")
    if snake_only and task_name not in SNAKE_TASKS:
        tasks = ", ".join(SNAKE_TASKS)
        raise RunError(f"{run_dir}: task {task_name!r} is not a snake task ({tasks})")
    try:
        return load_run_config(run_dir, device="cpu")
    except ConfigError as error:
        raise RunError(f"{run_dir}/config.yaml: {error}") from None


def check_run_dir(path: Path) -> None:
    """Raise RunError unless ``path`` holds a finished run: config, a summary that passes
    :func:`read_summary` and trained networks (the checkpoint, or the archived policy alone)."""
    if not path.is_dir():
        raise RunError(f"{path}: not a directory")
    for name, why in (
        ("config.yaml", "not a run directory"),
        ("summary.json", "the run has not finished"),
    ):
        if not (path / name).is_file():
            raise RunError(f"{path}: no {name} ({why})")
    if not any((path / name).is_file() for name in (POLICY_NAME, CHECKPOINT_NAME)):
        raise RunError(f"{path}: no {POLICY_NAME} or {CHECKPOINT_NAME} (no trained networks)")
    read_summary(path)
