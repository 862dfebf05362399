"""What train.py settles before any work, and what it tells its user about the run.

Hydra makes the run directory before it calls the task function, so :class:`CheckFirst`
(``hydra.callbacks`` in ``conf/config.yaml``) runs :func:`prepare` on the composed config
before that happens: a bad value leaves no directory behind. The task function runs
:func:`prepare` again on its job's own config (a sweep composes each job separately). Nothing
here imports torch, so these checks take no more than Hydra's own start-up.
"""

from __future__ import annotations

import copy
import json
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf, open_dict, read_write

from ber_torchrl.config import Config, ConfigError, typed_config, validate

#: Every file a run writes into its directory (what ``overwrite=true`` removes).
RUN_FILES = ("config.yaml", "metrics.csv", "summary.json", "checkpoint.pt")
RUN_PATTERNS = ("run*.rrd", "*.tmp", "snapshots/epoch*.pt", "snapshots/*.tmp")
#: What a resumed run may change: how it runs, not what it learns.
RESUMABLE_KEYS = (
    "epochs",
    "device",
    "threads",
    "eval_episodes",
    "checkpoint_every",
    "checkpoint_minutes",
    "progress_seconds",
    "snapshot_epochs",
    "rerun",
)
GROUPS = ("algo", "task")


class LaunchError(ConfigError):
    """The command cannot run as given; the message names the key or the directory."""


@dataclass
class Launch:
    """The checked config and what to do in ``run_dir``: ``fresh`` (an empty directory),
    ``restart`` (over a run that has no checkpoint), ``resume`` or ``finished``."""

    config: Config
    run_dir: Path
    plan: str


def _override_keys(overrides: Sequence[str]) -> list[str]:
    """The config keys set on the command line (Hydra's own and ``resume`` left out)."""
    keys = [o.split("=", 1)[0].lstrip("+~").split("@")[0] for o in overrides]
    return [k for k in keys if not k.startswith("hydra") and "/" not in k and k != "resume"]


def _plain(value: Any) -> Any:
    return OmegaConf.to_container(value) if OmegaConf.is_config(value) else value


def resumed_config(run_dir: Path, cfg: DictConfig, overrides: Sequence[str]) -> Config:
    """The run's own ``config.yaml`` with the command line's overrides, each checked: only
    :data:`RESUMABLE_KEYS` may change, and ``epochs`` may grow (extend the run), not shrink."""
    saved = OmegaConf.load(run_dir / "config.yaml")
    for key in _override_keys(overrides):
        path = f"{key}.name" if key in GROUPS else key
        old, new = _plain(OmegaConf.select(saved, path)), _plain(OmegaConf.select(cfg, path))
        if old == new or key == "overwrite":
            continue
        if key == "epochs" and new < old:
            raise LaunchError(
                f"epochs: the run in {run_dir} is for {old} epochs; a resume may extend it "
                f"(epochs >= {old}), not shorten it (got {new})"
            )
        if key.split(".")[0] not in RESUMABLE_KEYS:
            raise LaunchError(
                f"{path}: the run in {run_dir} has {old!r}, not {new!r}; a resumed run keeps "
                f"its settings (it may change {', '.join(RESUMABLE_KEYS)})"
            )
        OmegaConf.update(saved, path, new, force_add=True)
    with open_dict(saved):
        saved.resume, saved.overwrite = cfg.resume, False
    return typed_config(saved, f"{run_dir}/config.yaml")


def _finished_epochs(run_dir: Path) -> int | None:
    """The epochs of the finished run in ``run_dir`` (its summary.json), or None."""
    path = run_dir / "summary.json"
    if not path.is_file():
        return None
    try:
        return int(json.loads(path.read_text())["epochs"])
    except (ValueError, KeyError, TypeError):
        raise LaunchError(f"{path}: unreadable; move it away to resume the run") from None


def _check_writable(run_dir: Path) -> None:
    existing = next(p for p in (run_dir, *run_dir.parents) if p.exists())
    if not (existing.is_dir() and os.access(existing, os.W_OK)):
        raise LaunchError(
            f"hydra.run.dir: {run_dir} cannot be made ({existing} is not a writable directory)"
        )


def prepare(cfg: DictConfig, overrides: Sequence[str], run_dir: Path) -> Launch:
    """Check ``cfg`` (the composed config, without ``hydra``) and plan the run in
    ``run_dir``; raise :class:`ConfigError` naming the key or the directory."""
    run_dir = Path(run_dir)
    config = validate(cfg)
    resume = config.resume
    if resume not in (None, "auto") and not (run_dir / "checkpoint.pt").is_file():
        raise LaunchError(f"resume: {resume} holds no checkpoint.pt to resume from")
    started = any(p.exists() for n in RUN_FILES for p in [run_dir / n])
    if not started:
        _check_writable(run_dir)
        return Launch(config, run_dir, "fresh")
    if resume is None:
        if not config.overwrite:
            kind = "finished" if (run_dir / "summary.json").is_file() else "stopped"
            raise LaunchError(
                f"{run_dir} already holds a {kind} run; pass resume=auto to continue it or "
                "overwrite=true to start afresh"
            )
        return Launch(config, run_dir, "restart")
    if not (run_dir / "checkpoint.pt").is_file():
        return Launch(config, run_dir, "restart")  # killed before its first checkpoint
    if (run_dir / "config.yaml").is_file():
        config = resumed_config(run_dir, cfg, overrides)
    finished = _finished_epochs(run_dir)
    plan = "finished" if finished is not None and finished >= config.epochs else "resume"
    return Launch(config, run_dir, plan)


def clear_run_files(run_dir: Path) -> list[str]:
    """Remove the files a run writes (and nothing else) from ``run_dir``; return their names."""
    paths = [run_dir / n for n in RUN_FILES] + [p for g in RUN_PATTERNS for p in run_dir.glob(g)]
    removed = []
    for path in paths:
        if path.is_file():
            path.unlink()
            removed.append(str(path.relative_to(run_dir)))
    snapshots = run_dir / "snapshots"
    if snapshots.is_dir() and not any(snapshots.iterdir()):
        snapshots.rmdir()
    return removed


class CheckFirst(Callback):
    """Runs :func:`prepare` before Hydra makes a directory; a bad value exits with code 2.

    ``new_run_dir`` is the directory Hydra is about to make (None if it exists already), so
    that a Ctrl-C during start-up can take it away again while it is empty.
    """

    new_run_dir: Path | None = None

    def on_run_start(self, config: DictConfig, **kwargs: Any) -> None:
        run_dir = Path(str(OmegaConf.select(config, "hydra.run.dir")))
        CheckFirst.new_run_dir = None if run_dir.exists() else run_dir
        try:
            prepare(_task_config(config), config.hydra.overrides.task, run_dir)
        except ConfigError as error:
            fail(str(error))

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        try:
            validate(_task_config(config))  # each job is planned in its own directory
        except ConfigError as error:
            fail(str(error))


def _task_config(config: DictConfig) -> DictConfig:
    """The config without its ``hydra`` node, as the task function receives it."""
    task = copy.deepcopy(config)
    with read_write(task), open_dict(task):
        del task["hydra"]
    return task


def fail(message: str, code: int = 2) -> None:
    """One line on stderr, then exit (2: a user error before any work)."""
    print(f"error: {message}", file=sys.stderr)
    sys.exit(code)


# -- what the run tells its user ------------------------------------------------------


def describe(config: Config) -> str:
    return f"{config.algo.name} on {config.task.name}, seed {config.seed}"


def start_line(config: Config, run_dir: Path, from_epoch: int = 0) -> str:
    if from_epoch:
        epochs = f"epochs {from_epoch} → {config.epochs} (resumed from its checkpoint)"
    else:
        epochs = f"{config.epochs} epochs"
    return f"train: {describe(config)}, {epochs}, into {run_dir}"


def end_line(summary: dict[str, Any], run_dir: Path) -> str:
    figures = [f"{summary['epochs']} epochs in {summary['wall_s']:.0f} s"]
    figures.append(f"moving success {summary['final_success_mean50']:.2f}")
    if summary.get("epochs_to_90") is not None:
        figures.append(f"90 % at epoch {summary['epochs_to_90']}")
    if "eval_success" in summary:
        figures.append(f"test success {summary['eval_success']:.2f}")
    files = sorted(p.name for p in run_dir.iterdir() if p.suffix != ".tmp")
    return f"done: {', '.join(figures)}; files in {run_dir}: {', '.join(files)}"


def stop_line(epoch: int, run_dir: Path) -> str:
    return (
        f"stopped at epoch {epoch}, checkpoint written; continue with "
        f"`python train.py resume={run_dir}`"
    )
