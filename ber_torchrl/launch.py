"""What train.py settles before any work, and what it tells its user about the run.

:func:`prepare` checks a composed config and plans the run in its directory: start afresh,
restart over a run that never checkpointed, resume, or nothing (finished). It runs twice:
on every job of the command line before Hydra makes a directory
(``command_line.check_command_line``), and in the task function again once the run holds its
directory's lock (``run_directory.RunLock``). Nothing here imports torch, so these checks take
no more than Hydra's own start-up.
"""

from __future__ import annotations

import copy
import json
import os
import re
import shlex
import sys
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from enum import IntEnum
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf, open_dict, read_write

from ber_torchrl.branch import branched_config
from ber_torchrl.config import Config, ConfigError, validate
from ber_torchrl.run_directory import (
    CHECKPOINT_NAME,
    CONFIG_NAME,
    LOCK_NAME,
    MARKER_NAME,
    METRICS_NAME,
    RUN_FILES,
    SUMMARY_NAME,
    RunDirInUse,
    check_not_in_use,
    has_marker,
)
from ber_torchrl.saved_config import (
    RESUMABLE_KEYS,
    is_legacy_run,
    is_resumable,
    override_keys,
    read_saved,
    saved_and_given,
    typed_config,
)


class Exit(IntEnum):
    """train.py's exit codes (docs/cli.md's table lists each); a stop by signal N is 128 + N."""

    DONE = 0  # finished, or finished already
    BAD_INPUT = 2  # a value, a key or a directory refused before any work
    NON_FINITE = 3  # a NaN or inf in the run
    IN_USE = 4  # the run directory belongs to another live run
    WRITE_FAILED = 5  # a write failed (disk full, quota, permissions); earlier files intact
    OUT_OF_MEMORY = 6  # a buffer or batch could not be allocated
    BRANCH_FAILED = 7  # a branch's replay differs from its parent (other code or settings)
    BUG = 70  # an unexpected exception: its traceback, after a checkpoint where possible


class LaunchError(ConfigError):
    """The command cannot run as given; the message names the key or the directory."""

    exit_code = Exit.BAD_INPUT


class InUseError(LaunchError):
    """The run directory is another live run's (:class:`run_directory.RunLock`)."""

    exit_code = Exit.IN_USE


@dataclass
class Launch:
    """The checked config and what to do in ``run_dir``: ``fresh`` (an empty directory),
    ``restart`` (over a run that has no checkpoint), ``resume`` or ``finished``."""

    config: Config
    run_dir: Path
    plan: str


def resumed_config(run_dir: Path, cfg: DictConfig, overrides: Sequence[str]) -> Config:
    """The run's own ``config.yaml`` with the command line's overrides, each checked: only
    :data:`RESUMABLE_KEYS` may change, and ``epochs`` may grow (extend the run), not shrink."""
    saved = read_saved(run_dir / CONFIG_NAME)
    for key in override_keys(overrides, leave_out=("resume",)):
        path, old, new = saved_and_given(saved, cfg, key)
        if old == new or key == "overwrite":
            continue
        if key == "epochs" and new < old:
            raise LaunchError(
                f"epochs: the run in {run_dir} is for {old} epochs; a resume may extend it "
                f"(epochs >= {old}), not shorten it (got {new})"
            )
        if not is_resumable(key):
            raise LaunchError(
                f"{path}: the run in {run_dir} has {old!r}, not {new!r}; a resumed run keeps "
                f"its settings (it may change {', '.join(RESUMABLE_KEYS)})"
            )
        OmegaConf.update(saved, path, new, force_add=True)
    with open_dict(saved):
        saved.resume, saved.overwrite, saved.config_dir = cfg.resume, False, cfg.config_dir
    return typed_config(saved, f"{run_dir}/{CONFIG_NAME}")


def _finished_epochs(run_dir: Path) -> int | None:
    """The epochs of the finished run in ``run_dir`` (its summary.json), or None."""
    path = run_dir / SUMMARY_NAME
    if not path.is_file():
        return None
    try:
        return int(json.loads(path.read_text())["epochs"])
    except (ValueError, KeyError, TypeError):
        raise LaunchError(f"{path}: unreadable; move it away to resume the run") from None


def _check_path(run_dir: Path) -> None:
    """No part of the path is longer than the file system allows (before any stat of it)."""
    existing = next(p for p in run_dir.absolute().parents if p.exists())
    longest = os.pathconf(existing, "PC_NAME_MAX")
    for part in run_dir.parts:
        if len(os.fsencode(part)) > longest:
            raise LaunchError(
                f"hydra.run.dir: {run_dir} cannot be made (a name longer than {longest} bytes)"
            )


def _check_writable(run_dir: Path) -> None:
    """A directory that can be made: its nearest existing parent is a directory in which a
    directory can be made (tried, and taken away again: permissions alone do not tell, for
    root or on a file system such as /proc)."""
    existing = next(p for p in (run_dir, *run_dir.absolute().parents) if p.exists())
    why = None if existing.is_dir() else f"{existing} is not a directory"
    if why is None:
        try:
            os.rmdir(tempfile.mkdtemp(prefix=".ber_torchrl_probe_", dir=existing))
        except OSError as error:
            why = f"no directory can be made in {existing}: {error.strerror.lower()}"
    if why is not None:
        raise LaunchError(f"hydra.run.dir: {run_dir} cannot be made ({why})")


def _check_launch_keys(config: Config, run_dir: str) -> None:
    """The keys that say how to launch (``resume``, ``overwrite``, ``branch``, the run
    directory) name a path where they take one, and do not contradict each other."""
    paths = {"resume": config.resume, "branch": config.branch, "hydra.run.dir": run_dir}
    for key, path in paths.items():
        if path is not None and not str(path).strip():
            raise LaunchError(f"{key}: an empty path; give a directory")
    if config.resume is not None and config.overwrite:
        raise LaunchError(
            f"overwrite: contradicts resume={config.resume} (a resume continues the run, "
            "overwrite=true starts it afresh); give one of them"
        )
    if config.resume not in (None, "auto") and config.branch is not None:
        raise LaunchError(
            f"branch: contradicts resume={config.resume} (a resumed run is what its own "
            f"{CONFIG_NAME} says, a branch or not); give one of them"
        )


def _check_threads(config: Config) -> None:
    """No more torch threads than CPUs this process may run on: more only wait for each
    other (``threads=1000`` on 2 CPUs ran 70× slower)."""
    cpus = len(os.sched_getaffinity(0))
    if config.threads > cpus:
        raise LaunchError(
            f"threads: {config.threads} is more than the {cpus} CPUs this process may use "
            f"(os.sched_getaffinity); give threads={cpus} or fewer (a resume may change it)"
        )


def holds_run(run_dir: Path) -> bool:
    """``run_dir`` is a run's: it has the run's marker, or it was saved before runs wrote
    one and its ``config.yaml`` is a whole run's config (``saved_config.is_legacy_run``)."""
    return has_marker(run_dir) or is_legacy_run(run_dir)


def prepare(
    cfg: DictConfig, overrides: Sequence[str], run_dir: Path | str, config_dir: str | None = None
) -> Launch:
    """Check ``cfg`` (the composed config, without ``hydra``) and plan the run in
    ``run_dir``; raise :class:`ConfigError` naming the key or the directory. ``config_dir``
    (:func:`task_config_dir`) becomes the run's ``config_dir``."""
    if "config_dir" in override_keys(overrides):
        raise LaunchError(
            "config_dir: set from where the task's yaml was found; give --config-dir DIR instead"
        )
    with read_write(cfg), open_dict(cfg):
        cfg.config_dir = config_dir
    config = validate(cfg)
    _check_launch_keys(config, str(run_dir))
    run_dir = Path(run_dir)
    _check_path(run_dir)
    try:
        check_not_in_use(run_dir)
    except RunDirInUse as error:
        raise InUseError(str(error)) from None
    resume = config.resume
    if resume not in (None, "auto") and not (run_dir / CHECKPOINT_NAME).is_file():
        raise LaunchError(f"resume: {resume} holds no checkpoint.pt to resume from")
    found = [n for n in RUN_FILES if (run_dir / n).exists()]
    if not found:
        _check_writable(run_dir)
        return _planned(_new_run(config, cfg, overrides, run_dir), run_dir, "fresh")
    if not holds_run(run_dir):
        raise LaunchError(
            f"{run_dir} holds {', '.join(found)} but no {MARKER_NAME}: not a run's files, so "
            "neither resume nor overwrite=true touches them; give another hydra.run.dir or "
            "move them away"
        )
    if resume is None:
        if not config.overwrite:
            kind = "finished" if (run_dir / SUMMARY_NAME).is_file() else "stopped"
            raise LaunchError(
                f"{run_dir} already holds a {kind} run; pass resume=auto to continue it or "
                "overwrite=true to start afresh"
            )
        return _planned(_new_run(config, cfg, overrides, run_dir), run_dir, "restart")
    if not (run_dir / CHECKPOINT_NAME).is_file():  # killed before its first checkpoint
        return _planned(_new_run(config, cfg, overrides, run_dir), run_dir, "restart")
    if not (run_dir / METRICS_NAME).is_file():
        raise LaunchError(
            f"{run_dir / METRICS_NAME}: missing; the run cannot be resumed without its rows"
        )
    config = resumed_config(run_dir, cfg, overrides)
    finished = _finished_epochs(run_dir)
    if finished is not None and finished >= config.epochs:
        return Launch(config, run_dir, "finished")
    return _planned(config, run_dir, "resume")


def _planned(config: Config, run_dir: Path, plan: str) -> Launch:
    """A run that will train: its final config checked against this machine."""
    _check_threads(config)
    return Launch(config, run_dir, plan)


def _new_run(config: Config, cfg: DictConfig, overrides: Sequence[str], run_dir: Path) -> Config:
    """The config a run starts from: the command line's, or for ``branch=<run dir>`` its
    parent's with the command line's overrides (:func:`branch.branched_config`)."""
    return config if config.branch is None else branched_config(cfg, overrides, run_dir)


class NewRunDir(Callback):
    """Remembers the run directory Hydra is about to make (None if it exists already), so
    that a Ctrl-C during start-up can take it away again while it is empty."""

    path: Path | None = None

    def on_run_start(self, config: DictConfig, **kwargs: Any) -> None:
        run_dir = Path(str(OmegaConf.select(config, "hydra.run.dir")))
        NewRunDir.path = None if run_dir.exists() else run_dir


def task_config_dir(hydra: DictConfig) -> str | None:
    """The folder of the user's own (``--config-dir``, or an entry of ``hydra.searchpath``)
    whose ``task/`` held the run's task, the first on Hydra's search path that does; None for
    a task of ``conf/``. Saved in the run, so that a resume or a branch finds it again."""
    task = OmegaConf.select(hydra, "runtime.choices.task")
    for source in hydra.runtime.config_sources:
        if source.schema == "file" and (Path(source.path) / "task" / f"{task}.yaml").is_file():
            return None if source.provider == "main" else str(Path(source.path).absolute())
    return None


def saved_config_dir(key: str, run_dir: Path, saved: DictConfig, conf_dir: Path) -> list[str]:
    """``--config-dir <dir>`` for ``key=<run_dir>`` (a resume or a branch) whose task came
    from a folder of the user's own (``config_dir`` in its ``config.yaml``), or nothing for a
    task of ``conf_dir``; a :class:`LaunchError` naming the folder it needs where it has none."""
    config_dir, task = saved.get("config_dir"), OmegaConf.select(saved, "task.name")
    if config_dir is None:
        if (conf_dir / "task" / f"{task}.yaml").is_file():
            return []
        raise LaunchError(
            f"{key}: the task {task!r} of {run_dir} is not in conf/task/ and the run does not "
            f"say where it was (made before runs saved it); give --config-dir DIR of the folder "
            f"holding task/{task}.yaml"
        )
    if not (Path(config_dir) / "task" / f"{task}.yaml").is_file():
        raise LaunchError(
            f"{key}: the task {task!r} of {run_dir} came from --config-dir {config_dir}, which "
            f"holds no task/{task}.yaml now; give --config-dir DIR of a folder that does"
        )
    return ["--config-dir", config_dir]


def task_config(config: DictConfig) -> DictConfig:
    """The config without its ``hydra`` node, as the task function receives it."""
    task = copy.deepcopy(config)
    with read_write(task), open_dict(task):
        del task["hydra"]
    return task


def fail(message: str, code: int = Exit.BAD_INPUT) -> None:
    """One line on stderr, then exit with ``code`` (:class:`Exit`)."""
    print(f"error: {message}", file=sys.stderr)
    sys.exit(int(code))


# -- what the run tells its user ------------------------------------------------------


def describe(config: Config) -> str:
    return f"{config.algo.name} on {config.task.name}, seed {config.seed}"


def start_line(config: Config, run_dir: Path, from_epoch: int = 0) -> str:
    if from_epoch:
        epochs = f"epochs {from_epoch} → {config.epochs} (resumed from its checkpoint)"
    elif config.branch is not None:
        n = config.branch_epoch
        epochs = (
            f"{config.epochs} epochs, branched from {config.branch} at epoch {n} "
            f"(its epochs 0-{n - 1} replayed first)"
        )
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
    files = sorted(p.name for p in run_dir.iterdir() if p.suffix != ".tmp" and p.name != LOCK_NAME)
    return f"done: {', '.join(figures)}; files in {run_dir}: {', '.join(files)}"


#: A path Hydra's override grammar reads back unquoted as the same string: ASCII letters,
#: digits and ``_./\:@%+~-`` only, with a ``/`` (so never a number, bool or null).
_PLAIN_PATH = re.compile(r"[\w./\\:@%+~-]*/[\w./\\:@%+~-]*", re.ASCII)


def override_argument(key: str, value: str) -> str:
    """``key=value`` as one shell word that Hydra reads back as the string ``value``: quoted
    for Hydra where its grammar needs it (a space, a non-ASCII letter, a comma), then for the
    shell."""
    if not _PLAIN_PATH.fullmatch(value):
        value = "'" + value.replace("'", "\\'") + "'"
    word = f"{key}={value}"
    if word == shlex.quote(word) or any(c in word for c in '"$`\\!'):
        return shlex.quote(word)
    return f'"{word}"'  # the shell keeps Hydra's single quotes inside double quotes


def resume_command(run_dir: Path) -> str:
    """The command that continues the run in ``run_dir``, safe to paste into a shell."""
    return f"python train.py {override_argument('resume', str(run_dir))}"


def stop_line(epoch: int, run_dir: Path, replaying: bool = False) -> str:
    if replaying:
        return (
            f"stopped at epoch {epoch} while replaying the branch's parent, before its first "
            "checkpoint; the same command with overwrite=true starts the branch again"
        )
    command = resume_command(run_dir)
    return f"stopped at epoch {epoch}, checkpoint written; continue with `{command}`"
