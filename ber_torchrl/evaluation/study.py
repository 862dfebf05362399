"""A study's Table I: every finished snake run given, and the planner per training task,
through the test protocol on the same targets, into the files of ``python -m
ber_torchrl.evaluate`` (``table1_<task>.md`` / ``.csv``, ``per_run.csv``, ``per_target.csv``,
``success_by_angle_<task>.*``, ``statistics_<task>.md``); and the same tables again from a
``per_target.csv`` alone (:func:`rebuild_tables`), without testing anything."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import torch
from omegaconf import OmegaConf

from ber_torchrl.checkpoint import snapshot_path
from ber_torchrl.config import Config
from ber_torchrl.evaluation.controllers import PlannerController, load_controller
from ber_torchrl.evaluation.protocol import draw_test_targets, evaluate_controller
from ber_torchrl.evaluation.runs import RunError, check_run_dir, finished_run_dirs, load_config
from ber_torchrl.evaluation.table_one import (
    Tested,
    angle_rows,
    run_rows,
    statistics_text,
    table_one,
    table_rows,
)
from ber_torchrl.evaluation.tables import write_csv, write_markdown

#: per_target.csv's columns that say which controller and target a row is; the rest are figures.
IDENTITY_COLUMNS = ("run", "task", "algo", "seed", "epochs", "max_steps", "target", "x", "y")
#: Task keys that shape training only; the test episodes do not depend on them.
TRAINING_ONLY_KEYS = ("num_envs", "physics", "target")


def _test_settings(config: Config) -> dict:
    settings = OmegaConf.to_container(OmegaConf.structured(config.task))
    return {key: value for key, value in settings.items() if key not in TRAINING_ONLY_KEYS}


def _one_robot_per_task(configs: list[Config]) -> dict[str, Config]:
    """The config that the planner of each training task acts under; the runs of a task must
    share the settings of its test episodes (robot, dt, episode cap, reward), else their
    columns would not be comparable."""
    per_task: dict[str, Config] = {}
    for config in configs:
        first = per_task.setdefault(config.task.name, config)
        if _test_settings(first) != _test_settings(config):
            raise RunError(
                f"runs of task {config.task.name} differ in their task settings (robot, "
                "episode cap, reward): evaluate them in separate calls"
            )
    return per_task


def evaluate_runs(
    paths: list[Path],
    out: Path,
    targets: int = 50,
    seed: int = 0,
    planner: bool = True,
    snapshot: int | None = None,
) -> list[Path]:
    """Run the test protocol on every run at or below ``paths`` (and the planner, per training
    task); write the tables into ``out``. With ``snapshot``, each run is tested with its
    networks from before that epoch (``snapshots/``) instead of its final ones."""
    run_dirs = finished_run_dirs(paths)
    for run_dir in run_dirs:  # every error before any work
        check_run_dir(run_dir)
        if snapshot is not None and not snapshot_path(run_dir, snapshot).is_file():
            raise RunError(f"{run_dir}: no {snapshot_path(run_dir, snapshot).name} in snapshots/")
    per_task = _one_robot_per_task([load_config(run_dir) for run_dir in run_dirs])
    goals = draw_test_targets(targets, seed)
    results = []
    for run_dir in run_dirs:
        weights = None if snapshot is None else snapshot_path(run_dir, snapshot)
        results.append(evaluate_controller(load_controller(run_dir, weights), goals))
    if planner:
        results += [evaluate_controller(PlannerController(c), goals) for c in per_task.values()]

    out.mkdir(parents=True, exist_ok=True)
    before = f"The controllers as they were before epoch {snapshot} (snapshots).\n\n"
    notes = dict.fromkeys(per_task, "" if snapshot is None else before)
    for result in results:
        task = result.controller.config.task.name
        notes[task] += result.controller.note(result.seconds_per_episode)
    per_run, per_target = run_rows(results, goals)
    written = [
        write_csv(out / "per_run.csv", per_run),
        write_csv(out / "per_target.csv", per_target),
    ]
    tested = [Tested.of(result) for result in results]
    return write_tables(tested, goals, out, f"(seed {seed})", notes) + written


def write_tables(
    results: list[Tested], goals: torch.Tensor, out: Path, drawn: str, notes: dict | None = None
) -> list[Path]:
    """Per training task Table I, the success by angle and the statistics into ``out``;
    ``drawn`` says how the targets were drawn, ``notes`` what each task's preamble adds."""
    written = []
    for task, columns in table_one(results).items():
        preamble = (
            f"Table I (training task {task}): {len(goals)} test targets from the whole half "
            f"ring {drawn}, one greedy trial each; mean ± sample SD (ddof = 1) over seeds "
            f"(seeds: the last row).\n\n{(notes or {}).get(task, '')}"
        )
        md = write_markdown(out / f"table1_{task}.md", table_rows(columns, False), preamble)
        written += [md, write_csv(out / f"table1_{task}.csv", table_rows(columns, True))]
    for task in sorted({result.task for result in results}):
        task_results = [r for r in results if r.task == task]
        rows = angle_rows(task_results, goals)
        preamble = f"Test success (%) by the target's angle α (training task {task}).\n\n"
        written.append(write_markdown(out / f"success_by_angle_{task}.md", rows, preamble))
        written.append(write_csv(out / f"success_by_angle_{task}.csv", rows))
        path = out / f"statistics_{task}.md"
        path.write_text(statistics_text(task, task_results))
        written.append(path)
    return written


def read_per_target(path: Path) -> tuple[list[Tested], torch.Tensor]:
    """The tests a ``per_target.csv`` holds (its figures at their 6 significant digits) and
    its targets, which every controller in it shares."""
    with path.open() as f:
        rows = list(csv.DictReader(f))
    if not rows or not set(IDENTITY_COLUMNS) <= set(rows[0]):
        raise RunError(f"{path}: not a per_target.csv of python -m ber_torchrl.evaluate")
    by_run: dict[tuple[str, str], list[dict]] = {}
    for row in rows:  # the planner's name is the same in every task
        by_run.setdefault((row["task"], row["run"]), []).append(row)
    figures = [key for key in rows[0] if key not in IDENTITY_COLUMNS]
    tested, targets = [], set()
    for run_rows_ in by_run.values():
        first = run_rows_[0]
        targets.add(tuple((row["x"], row["y"]) for row in run_rows_))
        values = {k: np.array([float(row[k]) for row in run_rows_]) for k in figures}
        tested.append(Tested(first["task"], first["algo"], first["seed"], values))
    if len(targets) != 1:
        raise RunError(f"{path}: its controllers were not tested on the same targets")
    return tested, torch.tensor([[float(x), float(y)] for x, y in targets.pop()])


def rebuild_tables(paths: list[Path], out: Path, seed: int = 0) -> list[Path]:
    """Table I, the success by angle and the statistics again from the ``per_target.csv`` in
    each of ``paths`` (folders or the files), as ``evaluate`` writes them but without its
    notes (the planner's time, the snapshot): for a change of the statistics, or for a study
    whose runs are gone. The controllers of all the files must share their targets; the
    preamble names their ``seed`` where they are the ones it draws."""
    tested, goals = [], []
    for path in paths:
        path = path / "per_target.csv" if path.is_dir() else path
        if not path.is_file():
            raise RunError(f"{path}: no such file")
        found, targets = read_per_target(path)
        tested += found
        goals.append(targets)
    if any(g.shape != goals[0].shape or not torch.equal(g, goals[0]) for g in goals):
        raise RunError("the per_target.csv files were tested on different targets")
    drawn = "(those of per_target.csv)"
    if torch.allclose(goals[0], draw_test_targets(len(goals[0]), seed), atol=6e-5):
        drawn = f"(seed {seed})"  # per_target.csv rounds them to 4 decimals
    out.mkdir(parents=True, exist_ok=True)
    return write_tables(tested, goals[0], out, drawn)
