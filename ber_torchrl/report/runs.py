"""Load run directories (config.yaml, metrics.csv, summary.json) and group them by setting."""

from __future__ import annotations

import csv
import json
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf


@dataclass
class Run:
    path: Path
    config: DictConfig
    metrics: dict[str, np.ndarray]
    summary: dict


def load_run(path: Path) -> Run:
    """One finished run; raises naming the file that is missing."""
    for name in ("config.yaml", "metrics.csv", "summary.json"):
        if not (path / name).is_file():
            raise FileNotFoundError(f"{path}: no {name} (not a finished run directory)")
    with (path / "metrics.csv").open() as f:
        rows = list(csv.DictReader(f))
    metrics = {key: np.array([float(row[key]) for row in rows]) for key in rows[0]}
    summary = json.loads((path / "summary.json").read_text())
    return Run(path, OmegaConf.load(path / "config.yaml"), metrics, summary)


def find_runs(paths: list[Path]) -> list[Run]:
    """Every run directory at or below the given paths (sweep folders included)."""
    found = []
    for path in paths:
        candidates = [path] if (path / "summary.json").is_file() else path.rglob("summary.json")
        found += [load_run(c if c.is_dir() else c.parent) for c in candidates]
    if not found:
        raise FileNotFoundError(f"no finished runs under {', '.join(map(str, paths))}")
    return found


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


def write_markdown(path: Path, rows: list[dict], preamble: str = "") -> Path:
    header = list(rows[0])
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(row[key]) for key in header) + " |" for row in rows]
    path.write_text(preamble + "\n".join(lines) + "\n")
    return path
