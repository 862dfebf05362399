"""Checkpoints of a training run: everything needed to continue it as if never stopped.

A checkpoint holds the networks and their targets (the loss module), the exploration state,
the optimiser, every replay buffer's filled slots (R_f, R_b, HER) with its writer and sampler
state, the BER schedule's epoch and generator, the RNG states (torch, NumPy, env) and the
loop's counters. It is written to a temporary file and renamed over the old one, so a crash
never leaves a half-written checkpoint as the latest.
"""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torchrl.envs import EnvBase

from ber_torchrl.config import Config, saved_schedule_name
from ber_torchrl.learners import Learner
from ber_torchrl.replay.base import Replay

CHECKPOINT_NAME = "checkpoint.pt"
#: A finished run's greedy policy alone (``python -m ber_torchrl.archive``): small enough for git.
POLICY_NAME = "policy.pt"
FORMAT = 1


class CheckpointError(RuntimeError):
    """A checkpoint that cannot be used; the message says why."""


@dataclass
class LoopState:
    """The training loop's own counters."""

    epoch: int = 0  # the next epoch to run
    env_steps: int = 0
    successes: list[float] = field(default_factory=list)  # the moving window
    epochs_to_90: int | None = None
    env_steps_to_90: int | None = None  # env steps (forward and backward) by then
    wall_s: float = 0.0


def run_identity(config: Config) -> dict[str, Any]:
    """What a checkpoint must share with the config resuming it: all but the budget."""
    return {"seed": config.seed, "algo": asdict(config.algo), "task": asdict(config.task)}


def save_checkpoint(
    run_dir: Path, config: Config, loop: LoopState, learner: Learner, replay: Replay, env: EnvBase
) -> Path:
    """Write ``run_dir/checkpoint.pt`` atomically (temporary file, fsync, rename)."""
    state = {
        "format": FORMAT,
        "identity": run_identity(config),
        "loop": asdict(loop),
        "loss": learner.loss.state_dict(),
        "explore_policy": learner.explore_policy.state_dict(),
        "optimizer": learner.optimizer.state_dict(),
        "learner_updates": learner.updates,
        "replay": replay.state_dict(),
        "rng": {
            "torch": torch.get_rng_state(),
            "numpy": np.random.get_state(),
            "env": env.rng.get_state(),
        },
    }
    path = Path(run_dir) / CHECKPOINT_NAME
    tmp = path.with_suffix(".tmp")
    with tmp.open("wb") as f:
        torch.save(state, f)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    return path


def snapshot_path(run_dir: Path, epoch: int) -> Path:
    """Where the snapshot taken before ``epoch`` lies: ``snapshots/epochNNNNN.pt``."""
    return Path(run_dir) / "snapshots" / f"epoch{epoch:05d}.pt"


def snapshot_epochs(run_dir: Path) -> list[int]:
    """The epochs whose snapshots lie in ``run_dir`` (:func:`snapshot_path`), in order."""
    paths = Path(run_dir).glob("snapshots/epoch*.pt")
    return sorted(int(path.stem.removeprefix("epoch")) for path in paths)


def save_snapshot(run_dir: Path, epoch: int, learner: Learner) -> Path:
    """The networks (and targets) as they are before ``epoch`` (:func:`snapshot_path`)."""
    path = snapshot_path(run_dir, epoch)
    path.parent.mkdir(exist_ok=True)
    tmp = path.with_suffix(".tmp")
    torch.save({"epoch": epoch, "loss": learner.loss.state_dict()}, tmp)
    os.replace(tmp, path)
    return path


def read_checkpoint(run_dir: Path, config: Config) -> dict[str, Any]:
    """Load and check a checkpoint without touching anything; raise CheckpointError."""
    path = Path(run_dir) / CHECKPOINT_NAME
    if not path.is_file():
        raise CheckpointError(f"{run_dir}: no {CHECKPOINT_NAME} to resume from")
    try:
        state = torch.load(path, weights_only=False)
    except Exception as error:
        raise CheckpointError(f"{path}: unreadable checkpoint ({type(error).__name__})") from None
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not a ber_torchrl checkpoint of format {FORMAT}")
    differences = _differences(_saved_identity(state["identity"]), run_identity(config))
    if differences:
        raise CheckpointError(
            f"{path}: the checkpoint was made with other settings: {'; '.join(differences)}"
        )
    return state


def restore_checkpoint(
    state: dict[str, Any], learner: Learner, replay: Replay, env: EnvBase
) -> LoopState:
    """Put a checked checkpoint's state into freshly built learner, replay and env."""
    learner.loss.load_state_dict(state["loss"])
    learner.explore_policy.load_state_dict(state["explore_policy"])
    learner.optimizer.load_state_dict(state["optimizer"])
    learner.updates = state.get("learner_updates", 0)
    replay.load_state_dict(state["replay"])
    torch.set_rng_state(state["rng"]["torch"])
    np.random.set_state(state["rng"]["numpy"])
    env.rng.set_state(state["rng"]["env"])
    return LoopState(**state["loop"])


def _saved_identity(identity: dict[str, Any]) -> dict[str, Any]:
    """A checkpoint's identity as it reads today (the schedule name, see saved_schedule_name)."""
    schedule = identity["algo"]["ber"]["schedule"]
    schedule["name"] = saved_schedule_name(schedule["name"], identity["task"]["name"])
    return identity


def _differences(saved: Any, current: Any, prefix: str = "") -> list[str]:
    """Dotted keys whose values differ, as 'key: saved → current'."""
    if isinstance(saved, dict) and isinstance(current, dict):
        keys = sorted(set(saved) | set(current))
        return [
            d for k in keys for d in _differences(saved.get(k), current.get(k), f"{prefix}{k}.")
        ]
    if saved != current:
        return [f"{prefix.rstrip('.')}: {saved!r} → {current!r}"]
    return []
