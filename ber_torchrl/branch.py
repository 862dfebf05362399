"""Counterfactual branches of a run: ``python train.py branch=<run dir> branch_epoch=N ...``.

Runs are deterministic, so a branch replays its parent's epochs 0 … N−1 exactly, hands the
state at epoch N (networks, optimiser, replays, RNGs, loop counters: a checkpoint's parts)
to learners built from the command line's overrides, and runs on from there. Which part of
a run caused what it did (a collapse, say) can then be settled by changing one thing at one
epoch and nothing before it.

A branch's ``config.yaml`` is its parent's with the overrides and ``branch``/``branch_epoch``
set, so a branch resumes, and can itself be branched, like any run. What a branch may not
change is :data:`BRANCH_FIXED`: what its parent's first N epochs depend on and what the
handed-over state must fit. Nothing here imports torch.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path

from omegaconf import DictConfig, OmegaConf, open_dict

from ber_torchrl.config import Config, ConfigError
from ber_torchrl.origin import replay_obstacle
from ber_torchrl.run_directory import CONFIG_NAME, METRICS_NAME
from ber_torchrl.saved_config import (
    load_run_config,
    override_keys,
    read_saved,
    saved_and_given,
    typed_config,
)

#: What a branch keeps from its parent: the task and the seed (the run's identity), and the
#: learner and replay whose state it takes over (their kind and sizes). Of the task, what it
#: pays and BER's f may change (:data:`BRANCH_TASK_KEYS`): the env's dynamics stay.
BRANCH_FIXED = (
    "task",
    "seed",
    "algo.name",
    "algo.base",
    "algo.replay",
    "algo.hidden_sizes",
    "algo.buffer_size",
)
BRANCH_TASK_KEYS = ("task.w_1", "task.w_2", "task.success_reward", "task.back_step")
#: The metrics.csv column a replay need not repeat: the wall clock.
_UNREPEATED = ("wall_s",)


class BranchError(ConfigError):
    """A branch that cannot be made as asked; the message names the key."""


def completed_epochs(run_dir: Path) -> int:
    """The epochs a run has logged: the rows of its ``metrics.csv``."""
    path = Path(run_dir) / METRICS_NAME
    if not path.is_file():
        return 0
    with path.open(newline="") as f:
        return max(sum(1 for _ in csv.reader(f)) - 1, 0)


#: Keys that say how to launch a branch, not what it changes.
_LAUNCH_KEYS = ("resume", "overwrite", "branch", "branch_epoch", "branch_seed")


def branched_config(cfg: DictConfig, overrides: Sequence[str], run_dir: Path) -> Config:
    """The config of a new branch: its parent's ``config.yaml`` with the command line's
    overrides of ``cfg`` (the composed config) applied; :class:`BranchError` for a parent
    that is not a run, an epoch it has not reached, or an override of :data:`BRANCH_FIXED`."""
    parent = Path(cfg.branch)
    epoch = cfg.branch_epoch
    if not (parent / CONFIG_NAME).is_file():
        raise BranchError(f"branch: {parent} holds no run (no {CONFIG_NAME})")
    if parent.resolve() == Path(run_dir).resolve():
        raise BranchError(f"branch: {parent} is the branch's own directory; give another")
    if epoch is None:
        raise BranchError("branch_epoch: required with branch=<run dir> (the epoch to branch at)")
    reached = completed_epochs(parent)
    if not 1 <= epoch <= reached:
        raise BranchError(
            f"branch_epoch: {parent} ran {reached} epochs; a branch starts at one of 1..{reached}"
            f", not {epoch}"
        )
    saved = read_saved(parent / CONFIG_NAME)
    span = saved.get("schedule_epochs") or saved.epochs  # the parent's schedules' epochs
    given = override_keys(overrides, leave_out=_LAUNCH_KEYS)
    for key in given:
        path, old, new = saved_and_given(saved, cfg, key)
        if old == new:
            continue
        fixed = next((f for f in BRANCH_FIXED if path == f or path.startswith(f"{f}.")), None)
        fixed = None if path in BRANCH_TASK_KEYS else fixed
        if fixed is not None:
            raise BranchError(
                f"{path}: a branch keeps its parent's ({old!r}, not {new!r}): its first "
                f"{epoch} epochs are the parent's, and their state must fit it "
                f"(fixed: {', '.join(BRANCH_FIXED)})"
            )
        OmegaConf.update(saved, path, new, force_add=True)
        if path == "task.back_step":  # the older key, which would set it back, yields to it
            OmegaConf.update(saved, "algo.ber.back_step", None, force_add=True)
    with open_dict(saved):
        if "schedule_epochs" not in given:  # a short branch sees the parent's schedules
            saved.schedule_epochs = span
        saved.branch, saved.branch_epoch = str(parent), epoch
        saved.branch_seed = cfg.branch_seed
        saved.resume, saved.overwrite, saved.config_dir = cfg.resume, False, cfg.config_dir
    config = typed_config(saved, f"{parent}/{CONFIG_NAME} with the overrides")
    obstacle = replay_obstacle(parent, epoch, kernel=getattr(config.task, "physics", "") == "fused")
    if obstacle is not None:
        raise BranchError(f"branch: {parent} would not replay here: {obstacle}")
    if config.epochs <= epoch:
        raise BranchError(
            f"epochs: the branch ends at epoch {config.epochs}, not after its branch_epoch "
            f"{epoch}; give epochs > {epoch}"
        )
    return config


def lineage(config: Config) -> list[tuple[Config, int]]:
    """The configs a run's epochs are run with, each with the epoch it starts at: a plain
    run is ``[(config, 0)]``; a branch at N is its parent's lineage cut at N, then
    ``(config, N)`` (N ≥ 1: :func:`branched_config`)."""
    if config.branch is None:
        return [(config, 0)]
    ancestors = lineage(load_run_config(config.branch, device=config.device))  # the branch's
    kept = [(c, start) for c, start in ancestors if start < config.branch_epoch]
    return [*kept, (config, config.branch_epoch)]


def first_difference(parent: Path, replay: Path, epochs: int) -> str | None:
    """Where the replay's first ``epochs`` rows of metrics.csv differ from its parent's (the
    wall clock aside), as ``epoch i, column c: parent a, replay b``; None where they agree."""
    parent_rows, replay_rows = _rows(parent, epochs), _rows(replay, epochs)
    unrepeated = set(_UNREPEATED)
    if parent_rows and "episode_successes" not in parent_rows[0]:
        unrepeated.add("success_mean50")  # the parent's window was 56 episodes then
    for epoch, (old, new) in enumerate(zip(parent_rows, replay_rows, strict=True)):
        for column in old.keys() & new.keys() - unrepeated:
            if not _same(old[column], new[column]):
                return f"epoch {epoch}, {column}: parent {old[column]!r}, replay {new[column]!r}"
    return None


def _rows(run_dir: Path, epochs: int) -> list[dict[str, str]]:
    with (Path(run_dir) / METRICS_NAME).open(newline="") as f:
        rows = list(csv.DictReader(f))[:epochs]
    if len(rows) < epochs:
        raise BranchError(f"branch: {run_dir}/{METRICS_NAME} has {len(rows)} of {epochs} rows")
    return rows


def _same(a: str, b: str) -> bool:
    """The same logged value: equal strings, or equal numbers (NaN equal to NaN)."""
    if a == b:
        return True
    try:
        x, y = float(a), float(b)
    except ValueError:
        return False
    return x == y or (math.isnan(x) and math.isnan(y))
