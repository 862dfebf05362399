"""A study's Table I: every finished snake run given, and the planner per training task,
through the test protocol on the same targets, into the files of ``python -m
ber_torchrl.evaluate`` (``table1_<task>.md`` / ``.csv``, ``per_run.csv``, ``per_target.csv``,
``success_by_angle_<task>.*``, ``statistics_<task>.md``)."""

from __future__ import annotations

from pathlib import Path

from omegaconf import OmegaConf

from ber_torchrl.checkpoint import snapshot_path
from ber_torchrl.config import Config
from ber_torchrl.evaluation.controllers import PlannerController, load_controller
from ber_torchrl.evaluation.protocol import draw_test_targets, evaluate_controller
from ber_torchrl.evaluation.runs import RunError, check_run_dir, finished_run_dirs, load_config
from ber_torchrl.evaluation.table_one import (
    angle_rows,
    run_rows,
    statistics_text,
    table_one,
    table_rows,
)
from ber_torchrl.evaluation.tables import write_csv, write_markdown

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
    written = []
    for task, columns in table_one(results).items():
        preamble = (
            f"Table I (training task {task}): {targets} test targets from the whole half ring "
            f"(seed {seed}), one greedy trial each; mean ± std over seeds.\n\n"
        )
        if snapshot is not None:
            preamble += f"The controllers as they were before epoch {snapshot} (snapshots).\n\n"
        for result in results:
            if result.controller.config.task.name == task:
                preamble += result.controller.note(result.seconds_per_episode)
        md = write_markdown(out / f"table1_{task}.md", table_rows(columns, False), preamble)
        written += [md, write_csv(out / f"table1_{task}.csv", table_rows(columns, True))]
    per_run, per_target = run_rows(results, goals)
    written.append(write_csv(out / "per_run.csv", per_run))
    written.append(write_csv(out / "per_target.csv", per_target))
    for task in sorted({result.controller.config.task.name for result in results}):
        task_results = [r for r in results if r.controller.config.task.name == task]
        rows = angle_rows(task_results, goals)
        preamble = f"Test success (%) by the target's angle α (training task {task}).\n\n"
        written.append(write_markdown(out / f"success_by_angle_{task}.md", rows, preamble))
        written.append(write_csv(out / f"success_by_angle_{task}.csv", rows))
        path = out / f"statistics_{task}.md"
        path.write_text(statistics_text(task, task_results))
        written.append(path)
    return written
