"""python -m ber_torchrl.evaluate <snake run or sweep dirs> --out DIR: the paper's Table I.

Soft snake runs only (the bit flip's figures come from ``python -m ber_torchrl.report``).

The test protocol of Sec. III-C: N targets drawn once from the whole half ring (from
``--seed``, the same for every controller), one batched greedy trial per trained controller,
then per algorithm the average velocity ΔL_0 / t_ep, average distance (mean ΔL_t / ΔL_0),
average deflection (mean Δθ_r) and success rate, averaged over targets and seeds (± std over
seeds). Writes ``table1_<task>.md`` / ``.csv`` per training task, ``per_run.csv``,
``per_target.csv``, success by target angle and ``statistics_<task>.md`` (95 % intervals of the
success rates; BER against each baseline on the same targets, ``report.statistics``).
Beside the learners, each table has a ``planner`` column: the ceiling of the task,
:class:`ber_torchrl.planner.GreedyPlanner` with the simulator as its model, on the same
targets and robot (``--no-planner`` leaves it out). ``--help`` says all this for users
(``DESCRIPTION``).
"""

# Over ~300 lines: the command line, the protocol and its tables are one tool.

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from pathlib import Path

DESCRIPTION = """\
Test trained soft-snake controllers by the paper's protocol (Sec. III-C) and
write its Table I.

Reads finished snake runs: run directories (config.yaml, summary.json, and
checkpoint.pt or an archived policy.pt), or folders holding them such as a
sweep's output, where runs not finished yet are left out with a note. Every
controller gets one greedy episode to each of the same test targets, drawn once
from the whole half ring (--targets, --seed); so does the planner, a greedy
search through the simulator that marks the task's ceiling (--no-planner leaves
it out). Bit-flip runs are reported by python -m ber_torchrl.report instead.

Writes into --out, per training task: table1_<task>.md and .csv (average
velocity, distance, deflection and success rate per algorithm, mean ± std over
seeds), success_by_angle_<task>.md and .csv, and statistics_<task>.md (95 %
intervals of the success rates, BER against each baseline); and per_run.csv and
per_target.csv over all runs. A run whose summary.json is damaged, or a named
run that has not finished, stops the command with a one-line error (exit status
2) before anything is written."""

EXAMPLES = """\
examples:
  python -m ber_torchrl.evaluate runs/paper_budget --out evaluation
  python -m ber_torchrl.evaluate docs/results/snake/paper_budget/runs \\
      --out evaluation --targets 50 --seed 0"""


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m ber_torchrl.evaluate",
        description=DESCRIPTION,
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("runs", nargs="+", type=Path, help="snake run or sweep directories")
    parser.add_argument(
        "--out", type=Path, default=Path("evaluation"), help="output directory (default evaluation)"
    )
    parser.add_argument("--targets", type=int, default=50, help="test targets (default 50)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the test targets (default 0)")
    parser.add_argument(
        "--no-planner", action="store_true", help="leave out the planner (the task's ceiling)"
    )
    parser.add_argument(
        "--snapshot",
        type=int,
        metavar="EPOCH",
        help="test the networks each run had before EPOCH (snapshots/), not its final ones",
    )
    return parser


if __name__ == "__main__":
    _parser().parse_args()  # --help and bad arguments are answered before torch loads

import numpy as np
import torch
from omegaconf import OmegaConf
from tensordict import TensorDict, TensorDictBase
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from ber_torchrl.checkpoint import CHECKPOINT_NAME, POLICY_NAME, snapshot_path
from ber_torchrl.config import SNAKE_TASKS, Config, ConfigError, SnakeTaskConfig
from ber_torchrl.envs.factory import make_env
from ber_torchrl.learners import Learner, make_learner
from ber_torchrl.planner import GreedyPlanner
from ber_torchrl.report.runs import (
    RunError,
    finished_run_dirs,
    markdown_table,
    read_summary,
    write_csv,
    write_markdown,
)
from ber_torchrl.report.statistics import interval_rows, paired_rows
from ber_torchrl.saved_config import load_run_config
from ber_torchrl.trials import run_trial, trial_stats

#: Table I's rows: (label, per-episode statistic, scale).
METRICS = (
    ("average velocity (m/s)", "velocity", 1.0),
    ("average distance (m/m)", "distance", 1.0),
    ("average deflection (rad)", "deflection", 1.0),
    ("success rate (%)", "success", 100.0),
)
#: The paper's column order; other algorithms follow alphabetically, then the planner.
ALGO_ORDER = ("ppo", "her", "ddpg", "ber")
PLANNER = "planner"


@dataclass
class Controller:
    """A trained controller: its run directory, typed config, a one-env copy of its env (for
    keys and parameters) and learner (weights loaded)."""

    path: Path
    config: Config
    env: EnvBase
    learner: Learner

    @property
    def algo(self) -> str:
        return self.config.algo.name


def load_config(run_dir: Path) -> Config:
    """The typed Config of a snake run (see :func:`ber_torchrl.saved_config.load_run_config`)."""
    task_name = OmegaConf.select(OmegaConf.load(run_dir / "config.yaml"), "task.name")
    if task_name not in SNAKE_TASKS:
        tasks = ", ".join(SNAKE_TASKS)
        raise RunError(f"{run_dir}: task {task_name!r} is not a snake task ({tasks})")
    try:
        return load_run_config(run_dir)
    except ConfigError as error:
        raise RunError(f"{run_dir}/config.yaml: {error}") from None


def check_run_dir(path: Path) -> None:
    """Raise RunError unless ``path`` holds a finished run: config, a summary that passes
    :func:`ber_torchrl.report.runs.read_summary` and trained networks (the checkpoint, or the
    archived policy alone)."""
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


def load_controller(run_dir: Path, weights: Path | None = None) -> Controller:
    """Rebuild a finished run's learner with the networks of ``weights`` (a checkpoint or
    snapshot) or, by default, its final policy: ``policy.pt`` where the run was archived,
    else the networks of ``checkpoint.pt``."""
    run_dir = Path(run_dir)
    check_run_dir(run_dir)
    config = load_config(run_dir)
    env = make_env(config.task, 1, seed=config.seed, device=config.device, evaluation=True)
    learner = make_learner(env, config.algo, config.epochs)
    controller = Controller(run_dir, config, env, learner)
    if weights is not None:
        load_weights(controller, weights)
    elif (run_dir / POLICY_NAME).is_file():
        state = torch.load(run_dir / POLICY_NAME, weights_only=True)
        controller.learner.policy.load_state_dict(state)
    else:
        load_weights(controller, run_dir / CHECKPOINT_NAME)
    return controller


def load_weights(controller: Controller, path: Path) -> None:
    """Load the networks of a checkpoint or snapshot (its ``"loss"`` state) into ``controller``."""
    state = torch.load(path, weights_only=False)
    controller.learner.loss.load_state_dict(state["loss"])


def draw_test_targets(count: int, seed: int) -> torch.Tensor:
    """``count`` targets [count, 2] from the whole half ring, drawn from ``seed``."""
    task = SnakeTaskConfig(name="random_target")
    env = make_env(task, count, seed=seed, evaluation=True)
    return env.reset()[env.goal_key]


@dataclass
class PlannerColumn:
    """The planner's entry in the tables: it acts on the robot and task of ``config``."""

    config: Config
    actions: int  # candidates searched per period
    seconds_per_episode: float
    path: Path = Path(PLANNER)
    algo: str = PLANNER


def greedy_trial(config: Config, policy, targets: torch.Tensor) -> tuple[EnvBase, TensorDictBase]:
    """One greedy episode per target, batched, from the paper's start (trials.run_trial), in
    a test env of ``config``'s task. Returns the env and the ``[targets, T]`` trajectory."""
    env = _test_env(config, len(targets))
    return env, _run_to_targets(env, policy, targets)


def _test_env(config: Config, count: int) -> EnvBase:
    return make_env(config.task, count, seed=0, device=config.device, evaluation=True)


def _run_to_targets(env: EnvBase, policy, targets: torch.Tensor) -> TensorDictBase:
    start = TensorDict({env.goal_key: targets.to(env.device)}, batch_size=env.batch_size)
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        return run_trial(env, policy, start)


def _per_target(env: EnvBase, trajectory: TensorDictBase) -> dict[str, np.ndarray]:
    stats = trial_stats(trajectory, env)
    return {key: value.float().cpu().numpy() for key, value in stats.items()}


def evaluate_controller(controller: Controller, targets: torch.Tensor) -> dict[str, np.ndarray]:
    """Per-target return, success, length, distance, deflection and velocity."""
    return _per_target(*greedy_trial(controller.config, controller.learner.policy, targets))


def evaluate_planner(config: Config, targets: torch.Tensor) -> tuple[PlannerColumn, dict]:
    """The planner on ``config``'s robot and task: its column and per-target figures."""
    env = _test_env(config, len(targets))
    planner = GreedyPlanner(env)  # the env it acts in is also its model
    started = time.perf_counter()
    trajectory = _run_to_targets(env, planner, targets)
    seconds = (time.perf_counter() - started) / len(targets)
    return PlannerColumn(config, len(planner.candidates), seconds), _per_target(env, trajectory)


def _ordered(algos) -> list[str]:
    known = [a for a in ALGO_ORDER if a in algos]
    others = sorted(a for a in algos if a not in (*ALGO_ORDER, PLANNER))
    return known + others + ([PLANNER] if PLANNER in algos else [])


def table_one(results: list[tuple[Controller, dict[str, np.ndarray]]]) -> dict[str, dict]:
    """Per training task and algorithm, each Table I metric as (mean, std) over seeds of the
    per-run mean over targets, and ``"seeds"``: {task: {algo: {key: (mean, std)}}}."""
    tables: dict[str, dict] = {}
    for controller, stats in results:
        column = tables.setdefault(controller.config.task.name, {}).setdefault(controller.algo, {})
        for _, key, scale in METRICS:
            column.setdefault(key, []).append(scale * float(stats[key].mean()))
    for task, columns in tables.items():
        tables[task] = {
            algo: {
                "seeds": len(columns[algo]["success"]),
                **{k: (np.mean(v), np.std(v)) for k, v in columns[algo].items()},
            }
            for algo in _ordered(columns)
        }
    return dict(sorted(tables.items()))


def table_rows(columns: dict, numeric: bool) -> list[dict]:
    """Table I as rows (one per metric, one column per algorithm): 'mean ± std' strings, or
    with ``numeric`` a ``<algo>_mean`` and ``<algo>_std`` column each."""
    rows = []
    for label, key, _ in METRICS:
        row: dict = {"metric": label}
        for algo, column in columns.items():
            mean, std = column[key]
            if numeric:
                row[f"{algo}_mean"], row[f"{algo}_std"] = f"{mean:.6g}", f"{std:.6g}"
            else:
                row[algo] = f"{mean:.4f} ± {std:.4f}"
        rows.append(row)
    seeds = {algo: column["seeds"] for algo, column in columns.items()}
    if numeric:
        seeds = {
            f"{a}_{s}": n if s == "mean" else "" for a, n in seeds.items() for s in ("mean", "std")
        }
    rows.append({"metric": "seeds", **seeds})
    return rows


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
    configs = [load_config(run_dir) for run_dir in run_dirs]
    per_task = _one_robot_per_task(configs)
    goals = draw_test_targets(targets, seed)
    results = []
    for run_dir in run_dirs:
        weights = None if snapshot is None else snapshot_path(run_dir, snapshot)
        controller = load_controller(run_dir, weights)
        results.append((controller, evaluate_controller(controller, goals)))
    if planner:
        results += [evaluate_planner(config, goals) for config in per_task.values()]

    out.mkdir(parents=True, exist_ok=True)
    written = []
    for task, columns in table_one(results).items():
        preamble = (
            f"Table I (training task {task}): {targets} test targets from the whole half ring "
            f"(seed {seed}), one greedy trial each; mean ± std over seeds.\n\n"
        )
        if snapshot is not None:
            preamble += f"The controllers as they were before epoch {snapshot} (snapshots).\n\n"
        for column, _ in results:
            if isinstance(column, PlannerColumn) and column.config.task.name == task:
                preamble += (
                    f"`{PLANNER}`: the ceiling, a greedy one-period search over {column.actions} "
                    f"actions through the simulator ({column.seconds_per_episode:.2f} s per "
                    "episode, batched over the targets).\n\n"
                )
        md = write_markdown(out / f"table1_{task}.md", table_rows(columns, False), preamble)
        written += [md, write_csv(out / f"table1_{task}.csv", table_rows(columns, True))]
    per_run, per_target = [], []
    for controller, stats in results:
        config = controller.config
        trained = not isinstance(controller, PlannerColumn)
        ident = {
            "run": str(controller.path),
            "task": config.task.name,
            "algo": controller.algo,
            "seed": config.seed if trained else "",
            "epochs": config.epochs if trained else "",
            "max_steps": config.task.max_steps,
        }
        per_run.append(
            {**ident, "targets": targets, **{k: f"{v.mean():.6g}" for k, v in stats.items()}}
        )
        for index, goal in enumerate(goals.tolist()):
            per_target.append(
                {
                    **ident,
                    "target": index,
                    "x": f"{goal[0]:.4f}",
                    "y": f"{goal[1]:.4f}",
                    **{k: f"{v[index]:.6g}" for k, v in stats.items()},
                }
            )
    written.append(write_csv(out / "per_run.csv", per_run))
    written.append(write_csv(out / "per_target.csv", per_target))
    for task in sorted({column.config.task.name for column, _ in results}):
        task_results = [(c, stats) for c, stats in results if c.config.task.name == task]
        rows = angle_rows(task_results, goals)
        preamble = f"Test success (%) by the target's angle α (training task {task}).\n\n"
        written.append(write_markdown(out / f"success_by_angle_{task}.md", rows, preamble))
        written.append(write_csv(out / f"success_by_angle_{task}.csv", rows))
        written += write_statistics(out, task, task_results)
    return written


def write_statistics(out: Path, task: str, results: list[tuple]) -> list[Path]:
    """``statistics_<task>.md``: each success rate's 95 % interval, then BER against each
    baseline on the same (seed, target) pairs (``report.statistics``)."""
    outcomes: dict[str, dict] = {}
    for column, stats in results:
        seed = "" if isinstance(column, PlannerColumn) else column.config.seed
        outcomes.setdefault(column.algo, {})[seed] = stats
    outcomes = {algo: outcomes[algo] for algo in _ordered(outcomes)}
    intervals, pairs = interval_rows(outcomes), paired_rows(outcomes, "ber")
    text = (
        f"Test success on training task {task}, pooled over targets and seeds, with Wilson's "
        f"95 % interval.\n\n{markdown_table(intervals)}"
    )
    if pairs:
        text += (
            "\nBER against each baseline on the same (seed, target) pairs: success by "
            "McNemar's exact test, average velocity by a paired sign-flip permutation test "
            f"(20,000 rounds, seed 0); p is two-sided.\n\n{markdown_table(pairs)}"
        )
    path = out / f"statistics_{task}.md"
    path.write_text(text)
    return [path]


#: Bins of the target angle α = atan2(y, x) ∈ [0, π] (degrees) for the success-by-angle table.
ANGLE_BINS = (0, 30, 60, 90, 120, 150, 180)


def angle_rows(results: list[tuple], goals: torch.Tensor) -> list[dict]:
    """Success (%) per α bin (rows) and algorithm (columns, pooled over seeds): which
    directions a controller reaches (a robot that cannot turn succeeds only near 0 and 180°)."""
    alpha = np.degrees(np.arctan2(goals[:, 1].numpy(), goals[:, 0].numpy()))
    bins = np.digitize(alpha, ANGLE_BINS[1:-1])
    pooled: dict[str, list[np.ndarray]] = {}
    for column, stats in results:
        pooled.setdefault(column.algo, []).append(stats["success"])
    rows = []
    for k, (low, high) in enumerate(zip(ANGLE_BINS[:-1], ANGLE_BINS[1:], strict=True)):
        row: dict = {"alpha (deg)": f"{low}-{high}", "targets": int((bins == k).sum())}
        for algo in _ordered(pooled):
            success = np.stack(pooled[algo])[:, bins == k]
            row[algo] = f"{100 * success.mean():.0f}" if success.size else ""
        rows.append(row)
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if args.targets < 1:
        parser.error(f"--targets must be >= 1, got {args.targets}")
    try:
        written = evaluate_runs(
            args.runs,
            args.out,
            args.targets,
            args.seed,
            planner=not args.no_planner,
            snapshot=args.snapshot,
        )
    except RunError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print("\n".join(str(path) for path in written))
    return 0


if __name__ == "__main__":
    sys.exit(main())
