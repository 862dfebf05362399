"""The collapse study's branch table (``docs/results/snake/collapse.md``).

Each row is one counterfactual branch of a collapsing run (``train.py branch=… branch_epoch=N``):
what it changed, read from its config against its parent's, and what followed epoch N: its
training successes, whether its moving success collapsed after N, and how low it went. Each
parent and branch epoch also gets a row for the parent as it ran, over the same epochs.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

from ber_torchrl.episodes import paper_episode
from ber_torchrl.evaluation.runs import Run, RunError, finished_run_dirs, load_run
from ber_torchrl.evaluation.tables import write_csv, write_markdown
from ber_torchrl.report.runs import COLLAPSE_AFTER, COLLAPSE_BELOW, collapses, success_curve
from ber_torchrl.saved_config import upgrade_saved

#: Config keys that say how a branch ran, not what it changed.
_NOT_A_CHANGE = (
    "branch",
    "branch_epoch",
    "epochs",
    "schedule_epochs",
    "eval_episodes",
    "device",
    "threads",
    "checkpoint_every",
    "checkpoint_minutes",
    "progress_seconds",
    "snapshot_epochs",
    "rerun",
    "resume",
    "overwrite",
)
#: f's older key, which a branch that sets ``task.back_step`` clears so that it does not set
#: f back (``branch.branched_config``); cleared, it sets nothing, so it is no change.
_OLD_BACK_STEP = "algo.ber.back_step"


def _flat(node: Any, prefix: str = "") -> Iterator[tuple[str, Any]]:
    if isinstance(node, dict):
        for key, value in node.items():
            yield from _flat(value, f"{prefix}{key}.")
    else:
        yield prefix.rstrip("."), node


def variant(branch: Run, parent: Run) -> str:
    """What the branch changed, as ``key=value`` overrides (``control``: nothing)."""
    old = dict(_flat(upgrade_saved(OmegaConf.to_container(parent.config))))
    new = dict(_flat(upgrade_saved(OmegaConf.to_container(branch.config))))
    changes = [
        f"{key}={_value(new[key])}"
        for key in new
        if key.split(".")[0] not in _NOT_A_CHANGE
        and old.get(key) != new[key]
        and not (key == _OLD_BACK_STEP and new[key] is None)
    ]
    return " ".join(changes) or "control"


def _value(value: Any) -> str:
    """``value`` as Hydra reads it on the command line (``true``, ``null``)."""
    if value is None:
        return "null"
    return str(value).lower() if isinstance(value, bool) else str(value)


def _after(run: Run, first: int, epochs: int) -> dict[str, Any]:
    """What ``run`` did in epochs ``first`` … ``first + epochs − 1``."""
    per_epoch = run.config.task.num_envs
    successes = run.metrics["success"][first : first + epochs] * per_epoch
    curve = success_curve(run)[first : first + epochs]
    start = paper_episode(first, per_epoch)
    fell = [c for c in collapses(run) if start < c.fell <= paper_episode(first + epochs, per_epoch)]
    return {
        "epochs": len(successes),
        "successes": f"{int(round(successes.sum()))}/{len(successes) * per_epoch}",
        "success_rate": round(float(successes.sum()) / (len(successes) * per_epoch), 3),
        "lowest_moving_success": round(float(curve.min()), 3),
        "collapsed": f"at episode {fell[0].fell}" if fell else "no",
        "final_moving_success": round(float(curve[-1]), 3),
    }


def branch_rows(branches: list[Run], root: Path) -> list[dict[str, Any]]:
    """One row per branch, and one per (parent, branch epoch) for the parent as it ran."""
    rows: dict[tuple, dict[str, Any]] = {}
    parents: dict[str, Run] = {}
    for branch in branches:
        parent_dir = branch.config.get("branch")
        if parent_dir is None:
            raise RunError(f"{branch.path}: not a branch (its config.yaml has no `branch`)")
        parent = parents.setdefault(parent_dir, load_run(Path(parent_dir)))
        n = int(branch.config.branch_epoch)
        epochs = int(branch.summary["epochs"]) - n
        name = _relative(Path(parent_dir), root)
        key = (name, n, "parent as run", "")
        rows.setdefault(key, {"parent": name, "branch_epoch": n, "variant": "parent as run"})
        rows[key].update(_after(parent, n, epochs))
        row = {"parent": name, "branch_epoch": n, "variant": variant(branch, parent)}
        rows[(name, n, row["variant"], str(branch.path))] = {**row, **_after(branch, n, epochs)}
    return [rows[key] for key in sorted(rows, key=lambda k: (k[0], k[1], k[2] != "parent as run"))]


def _relative(path: Path, root: Path) -> str:
    try:
        return str(path.resolve().relative_to(root.resolve()))
    except ValueError:
        return str(path)


def report_collapse(paths: list[Path], out: Path, root: Path = Path(".")) -> list[Path]:
    """``collapse_branches.md`` and ``.csv`` in ``out`` from the finished branches under
    ``paths``."""
    branches = [load_run(path) for path in finished_run_dirs(paths)]
    rows = branch_rows(branches, root)
    out.mkdir(parents=True, exist_ok=True)
    preamble = (
        f"Branches of collapsing runs (`python -m ber_torchrl.report collapse`): training "
        f"successes in the epochs after the branch epoch, the lowest moving success (the last "
        f"50 episodes) there, and whether it collapsed there (fell below {COLLAPSE_BELOW:g} "
        f"after reaching {COLLAPSE_AFTER:g}, the episode it fell).\n\n"
    )
    write_csv(out / "collapse_branches.csv", rows)
    write_markdown(out / "collapse_branches.md", rows, preamble)
    return [out / "collapse_branches.md", out / "collapse_branches.csv"]
