"""The snake study (paper Sec. III-C): Figs. 6-9 and the final training figures.

- ``fig6_fixed_target.png`` / ``fig8_random_target.png``: return, success rate, average
  distance and average deflection against episodes (the paper's 50-episode moving average,
  56 episodes for runs recorded before per-episode successes; mean over seeds and the 95 %
  bootstrap interval of that mean), one line per algorithm, against episodes on a log axis;
- ``fig7_<task>_seed<s>.png``: the maximum Q-value over COM positions around the target at
  each snapshot (labelled by the episodes before it) and at the end, BER against DDPG with
  the same seed, and in numbers
  (``.csv``: each panel's peak, its distance from the target, the value at the target);
- ``fig9_<task>.png``: the COM paths of each algorithm's median controller to three targets,
  with x and y against time;
- ``snake_training.md`` / ``.csv``, ``snake_runs.*``, ``snake_comparisons.md``: the final
  training figures, the episodes to a moving training success of 50 % and 90 % and the
  collapses, per (task, algo), run by run, and BER against each algorithm over seeds
  (``report/training_table.py``);
- ``report.rrd``: every PNG as an ``rr.Image`` under ``figures/<name>``.

Over ~300 lines: one function per figure above, each short, and the figures share their
run grouping and styling.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import rerun as rr  # noqa: E402
import torch  # noqa: E402
from tensordict import TensorDict  # noqa: E402

from ber_torchrl.checkpoint import snapshot_epochs, snapshot_path  # noqa: E402
from ber_torchrl.config import SNAKE_TASKS  # noqa: E402
from ber_torchrl.envs.snake import TASK_DEFAULTS  # noqa: E402
from ber_torchrl.envs.snake_state import make_state  # noqa: E402
from ber_torchrl.episodes import paper_episode  # noqa: E402
from ber_torchrl.evaluation.controllers import (  # noqa: E402
    Controller,
    TrainedController,
    load_controller,
    load_weights,
)
from ber_torchrl.evaluation.protocol import controller_trial  # noqa: E402
from ber_torchrl.evaluation.runs import Run, find_runs, note  # noqa: E402
from ber_torchrl.evaluation.tables import write_csv  # noqa: E402
from ber_torchrl.learners.actor_critic import q_critics  # noqa: E402
from ber_torchrl.replay.transitions import MASK_KEY  # noqa: E402
from ber_torchrl.report.figures import BAND, draw_curve, draw_level, line_style  # noqa: E402
from ber_torchrl.report.runs import (  # noqa: E402
    episodes_per_epoch,
    group_runs,
    run_window,
    seed_curves,
    window_episodes,
)
from ber_torchrl.report.training_table import write_training_tables  # noqa: E402

CURVES = (  # (metrics.csv column, panel title), Figs. 6 and 8 (A)-(D)
    ("return", "return"),
    ("success", "success rate"),
    ("distance", "average distance (m/m)"),
    ("deflection", "average deflection (rad)"),
)
FIGURE_OF_TASK = {"fixed_target": 6, "random_target": 8}
#: Fig. 9's targets (m).
PATH_TARGETS = ((-0.8, 0.1), (0.0, 0.5), (0.8, 0.1))
#: Fig. 7: the target the Q-map is drawn around, and the half-width of the COM grid (m).
QMAP_TARGET = tuple(TASK_DEFAULTS.target)
QMAP_HALF_WIDTH = 1.0


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# -- Figs. 6 and 8: learning curves ---------------------------------------------------


def _windows(groups: dict[tuple, list[Run]], task: str) -> str:
    """The success window of the task's runs: "50 episodes", or "50/56 episodes" where some
    were recorded before per-episode successes (56: 7 epochs of 8)."""
    sizes = {window_episodes(run) for (t, _), runs in groups.items() if t == task for run in runs}
    return "/".join(map(str, sorted(sizes))) + " episodes"


def _last_episode(task: str, groups: dict[tuple, list[Run]]) -> int:
    """The last episode of the task's longest run."""
    return max(
        paper_episode(len(run.metrics["epoch"]), episodes_per_epoch(run))
        for (t, _), runs in groups.items()
        if t == task
        for run in runs
    )


def plot_curves(task: str, groups: dict[tuple, list[Run]], out: Path) -> Path:
    """Figs. 6 and 8: each panel against episodes on a log axis, to the longest run's end;
    each algorithm's mean over the episodes all its seeds ran, and its band."""
    fig, axes = plt.subplots(1, len(CURVES), figsize=(4 * len(CURVES), 3.6))
    for (run_task, algo), runs in groups.items():
        if run_task != task:
            continue
        for ax, (column, _) in zip(axes, CURVES, strict=True):
            curves = seed_curves(runs, column, run_window(runs[0]))
            episodes = paper_episode(np.arange(curves.shape[1]) + 1, episodes_per_epoch(runs[0]))
            draw_curve(ax, episodes, curves, algo, f"{algo} ({len(runs)} seeds)")
    for ax, (_, title) in zip(axes, CURVES, strict=True):
        ax.set(title=title, xlabel="episode (log scale)", xscale="log")
        ax.margins(x=0)
        ax.set_xlim(right=_last_episode(task, groups))
    draw_level(axes[1])
    axes[1].set_ylim(-0.02, 1.02)
    axes[0].legend(fontsize=8)
    number = FIGURE_OF_TASK[task]
    fig.suptitle(
        f"Fig. {number}, {task}: moving average over {_windows(groups, task)}, "
        f"mean over seeds; dotted: 90 % success\n{BAND}"
    )
    return _save(fig, out / f"fig{number}_{task}.png")


# -- Fig. 7: maximum Q-value maps -------------------------------------------------------


def candidate_actions(action_grid: int) -> torch.Tensor:
    """The actions Fig. 7 maximises over: an ``action_grid`` × ``action_grid`` grid of the
    biases (b_{a,1}, b_{a,2}) / b_m over [−1, 1]², each with both wave directions c = ±1."""
    biases = torch.linspace(-1.0, 1.0, action_grid)
    b1, b2, c = torch.meshgrid(biases, biases, torch.tensor([-1.0, 1.0]), indexing="ij")
    return torch.stack([b1, b2, c], dim=-1).reshape(-1, 3)


@torch.no_grad()
def q_max_map(
    controller: TrainedController, xs: np.ndarray, ys: np.ndarray, action_grid: int, chunk: int = 64
) -> np.ndarray:
    """max_a Q(s ⊙ g, a) [len(ys), len(xs)] for the COM at each grid point, heading 0, at rest,
    zero history, target ``QMAP_TARGET``. The max runs over :func:`candidate_actions` and the
    actor's own action at that state; twin critics (TD3, SAC) give their minimum."""
    env, critics = controller.env, q_critics(controller.learner.loss)
    grid_x, grid_y = np.meshgrid(xs, ys)
    com = torch.tensor(np.stack([grid_x.ravel(), grid_y.ravel()], -1), dtype=torch.float32)
    state = make_state(com)  # at rest, heading 0
    positions = TensorDict(
        {
            env.state_key: state,
            env.history_key: torch.zeros(len(com), 4),
            env.goal_key: torch.tensor(QMAP_TARGET).expand(len(com), 2),
        },
        batch_size=[len(com)],
    )
    actor_action = controller.learner.policy(positions.clone())["action"]
    grid_actions = candidate_actions(action_grid)
    best = []
    for start in range(0, len(com), chunk):
        part = positions[start : start + chunk]
        actions = torch.cat(
            [grid_actions.expand(len(part), -1, -1), actor_action[start : start + chunk, None]], 1
        )
        batch = part.unsqueeze(1).expand(len(part), actions.shape[1]).clone()
        batch["action"] = actions
        values = []
        for network, params in critics:
            with params.to_module(network):
                values.append(network(batch.clone())["state_action_value"].squeeze(-1))
        best.append(torch.stack(values).min(0).values.max(-1).values)
    return torch.cat(best).reshape(grid_y.shape).numpy()


def _weights(run: Run) -> list[tuple[str, Path]]:
    """The snapshots (epoch order) and the final checkpoint, labelled by the episodes run
    before them (the snapshot of epoch k is taken before it, after k·num_envs episodes)."""
    per_epoch = episodes_per_epoch(run)
    labelled = [
        (f"episode {paper_episode(epoch, per_epoch)}", snapshot_path(run.path, epoch))
        for epoch in snapshot_epochs(run.path)
    ]
    final = paper_episode(int(run.config.epochs), per_epoch)
    return labelled + [(f"episode {final} (final)", run.path / "checkpoint.pt")]


def plot_q_maps(
    task: str, seed: int, runs: dict[str, Run], out: Path, grid: int, action_grid: int
) -> Path | None:
    """Fig. 7: one row per algorithm (BER, DDPG), one column per snapshot epoch and the end;
    None (with a note) when a run's critic is not a Q(s, a)."""
    half = QMAP_HALF_WIDTH
    xs = np.linspace(QMAP_TARGET[0] - half, QMAP_TARGET[0] + half, grid)
    ys = np.linspace(QMAP_TARGET[1] - half, QMAP_TARGET[1] + half, grid)
    rows = {}
    for algo, run in runs.items():
        controller = load_controller(run.path)
        if q_critics(controller.learner.loss) is None:
            note(f"Fig. 7 ({task}): {algo}'s critic is not a Q(s, a); skipped")
            return None
        columns = []
        for label, path in _weights(run):
            load_weights(controller, path)
            columns.append((label, q_max_map(controller, xs, ys, action_grid)))
        rows[algo] = columns
    width = max(len(columns) for columns in rows.values())
    fig, axes = plt.subplots(len(rows), width, figsize=(3.2 * width, 3 * len(rows)), squeeze=False)
    for ax in axes.ravel():
        ax.set_visible(False)
    extent = (xs[0], xs[-1], ys[0], ys[-1])
    for row, (algo, columns) in enumerate(rows.items()):
        for col, (label, values) in enumerate(columns):
            ax = axes[row, col]
            ax.set_visible(True)
            image = ax.imshow(values, origin="lower", extent=extent, cmap="viridis")
            fig.colorbar(image, ax=ax, fraction=0.046)
            ax.plot(0.0, 0.0, "wo", markersize=4)  # the start
            ax.plot(*QMAP_TARGET, "r*", markersize=9)
            ax.set_title(f"{algo}: {label}", fontsize=9)
            ax.set_xlabel("x (m)")
            ax.set_ylabel("y (m)")
    fig.suptitle(
        f"Fig. 7, {task}, seed {seed}: max over actions of Q at COM positions "
        f"(heading 0, zero history, target {QMAP_TARGET})"
    )
    write_csv(out / f"fig7_{task}_seed{seed}.csv", q_map_rows(rows, xs, ys))
    return _save(fig, out / f"fig7_{task}_seed{seed}.png")


def q_map_rows(rows: dict[str, list], xs: np.ndarray, ys: np.ndarray) -> list[dict]:
    """Fig. 7 in numbers: per panel the largest max-Q, where it lies (distance from the
    target) and the max-Q at the grid point nearest the target."""
    near = (np.abs(ys - QMAP_TARGET[1]).argmin(), np.abs(xs - QMAP_TARGET[0]).argmin())
    table = []
    for algo, columns in rows.items():
        for label, values in columns:
            peak = np.unravel_index(values.argmax(), values.shape)
            offset = np.hypot(xs[peak[1]] - QMAP_TARGET[0], ys[peak[0]] - QMAP_TARGET[1])
            table.append(
                {
                    "algo": algo,
                    "weights": label,
                    "max_q": float(values.max()),
                    "max_q_distance_to_target_m": float(offset),
                    "max_q_at_target": float(values[near]),
                }
            )
    return table


def q_map_figures(groups, out: Path, grid: int, action_grid: int) -> list[Path]:
    """Fig. 7 per task, for the smallest seed that BER and DDPG share; notes what is skipped."""
    written = []
    for task in sorted({task for task, _ in groups}):
        by_algo = {}
        for algo in ("ber", "ddpg"):
            runs = groups.get((task, algo), [])
            usable = [run for run in runs if (run.path / "snapshots").is_dir()]
            if len(usable) < len(runs):
                note(f"Fig. 7 ({task}): {len(runs) - len(usable)} {algo} run(s) without snapshots")
            by_algo[algo] = {int(run.config.seed): run for run in usable}
        for algo in sorted({algo for t, algo in groups if t == task} - {"ber", "ddpg"}):
            note(f"Fig. 7 ({task}): {algo} is not drawn (only BER against DDPG)")
        shared = sorted(set(by_algo["ber"]) & set(by_algo["ddpg"]))
        if not shared:
            note(f"Fig. 7 ({task}): no seed with both a BER and a DDPG run with snapshots")
            continue
        seed = shared[0]
        pair = {algo: by_algo[algo][seed] for algo in ("ber", "ddpg")}
        path = plot_q_maps(task, seed, pair, out, grid, action_grid)
        written += [path] if path else []
    return written


# -- Fig. 9: COM paths of the median controllers ----------------------------------------------


def median_run(runs: list[Run]) -> Run:
    """The median seed by greedy test success, then test return (the lower median)."""
    ranked = sorted(
        runs,
        key=lambda run: (run.summary.get("eval_success", 0), run.summary.get("eval_return", 0)),
    )
    return ranked[(len(ranked) - 1) // 2]


def com_paths(controller: Controller, targets: torch.Tensor) -> list[np.ndarray]:
    """Per target, the COM [steps + 1, 2] of a greedy trial from the start to its end."""
    env, trajectory = controller_trial(controller, targets)
    paths = []
    for row in range(len(targets)):
        episode = trajectory[row][trajectory[row][MASK_KEY]]
        path = torch.cat(
            [episode[env.achieved_goal_key][:1], episode["next", env.achieved_goal_key]]
        )
        paths.append(path.cpu().numpy())
    return paths


def plot_paths(task: str, groups, out: Path) -> Path:
    """Fig. 9: top row COM paths in the plane, then x(t) and y(t), one column per target."""
    targets = torch.tensor(PATH_TARGETS)
    fig, axes = plt.subplots(3, len(PATH_TARGETS), figsize=(4 * len(PATH_TARGETS), 9))
    for (run_task, algo), runs in groups.items():
        if run_task != task:
            continue
        run = median_run(runs)
        controller = load_controller(run.path)
        period = controller.env.params.period
        for col, path in enumerate(com_paths(controller, targets)):
            time = np.arange(len(path)) * period
            label, style = f"{algo} (seed {run.config.seed})", line_style(algo)
            axes[0, col].plot(path[:, 0], path[:, 1], label=label, **style)
            axes[1, col].plot(time, path[:, 0], label=label, **style)
            axes[2, col].plot(time, path[:, 1], label=label, **style)
    for col, (x, y) in enumerate(PATH_TARGETS):
        axes[0, col].plot(0.0, 0.0, "ko", markersize=4)
        axes[0, col].plot(x, y, "r*", markersize=10)
        axes[0, col].set_aspect("equal", adjustable="datalim")
        axes[0, col].set_title(f"target ({x}, {y}) m")
        axes[0, col].set_xlabel("x (m)")
        axes[0, col].set_ylabel("y (m)")
        for row, (value, name) in ((1, (x, "x (m)")), (2, (y, "y (m)"))):
            axes[row, col].axhline(value, color="r", linestyle=":", linewidth=1)
            axes[row, col].set_xlabel("time (s)")
            axes[row, col].set_ylabel(name)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(f"Fig. 9, {task}: COM of the median controller per algorithm")
    return _save(fig, out / f"fig9_{task}.png")


# -- Rerun ------------------------------------------------------------------------------------


def log_images(pngs: list[Path], path: Path) -> Path:
    """Every PNG as an ``rr.Image`` at ``figures/<name>`` of a recording saved to ``path``."""
    recording = rr.RecordingStream("ber_torchrl_report", recording_id=f"snake-{path.parent.name}")
    recording.save(str(path))
    for png in pngs:
        pixels = (plt.imread(png)[..., :3] * 255).astype(np.uint8)
        recording.log(f"figures/{png.stem}", rr.Image(pixels), static=True)
    recording.flush()
    recording.disconnect()
    return path


def report_snake(paths: list[Path], out: Path, grid: int = 31, action_grid: int = 9) -> list[Path]:
    """Figs. 6-9 (PNG, and in ``report.rrd``) and the training table of the snake runs found
    at or below ``paths``; ``grid`` × ``grid`` COM positions and ``action_grid``² × 2 actions
    per Q-map."""
    groups = group_runs(find_runs(paths, SNAKE_TASKS), ("task.name", "algo.name"))
    out.mkdir(parents=True, exist_ok=True)
    tasks = sorted({task for task, _ in groups})
    pngs = [plot_curves(task, groups, out) for task in tasks]
    pngs += q_map_figures(groups, out, grid, action_grid)
    pngs += [plot_paths(task, groups, out) for task in tasks]
    tables = write_training_tables(groups, out)
    return [*pngs, *tables, log_images(pngs, out / "report.rrd")]
