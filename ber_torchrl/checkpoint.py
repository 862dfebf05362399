"""Checkpoints of a training run: everything needed to continue it as if never stopped.

A checkpoint holds the networks and their targets (the loss module), the exploration state,
the optimiser, every replay buffer's filled slots (R_f, R_b, HER) with its writer and sampler
state, the BER schedule's epoch and generator, the RNG states (torch, NumPy, env, and the GPU's
on ``device=cuda``) and the loop's counters. It loads onto the run's device, so that a run
resumes on another (``device`` is resumable). It is written to a temporary file and renamed
over the old one (``run_directory.write_atomically``), so a crash or a full disk never
leaves a half-written checkpoint as the latest. Reading one checks every part before
anything is restored, and a part that does not fit the run is refused naming it, before the
run directory changes.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torchrl.envs import EnvBase

from ber_torchrl.config import Config
from ber_torchrl.episodes import EPISODE_WINDOW, paper_episode
from ber_torchrl.learners import Learner
from ber_torchrl.replay.base import Replay
from ber_torchrl.run_directory import (
    CHECKPOINT_NAME,
    SNAPSHOT_DIR,
    snapshot_epoch,
    snapshot_name,
    write_atomically,
)
from ber_torchrl.saved_config import run_identity, saved_identity

#: A finished run's greedy policy alone (``python -m ber_torchrl.archive``): small enough for git.
POLICY_NAME = "policy.pt"
FORMAT = 1
#: The parts of a checkpoint (:func:`save_checkpoint`); ``learner_updates`` is missing from
#: checkpoints written before it was added (0 updates then).
PARTS = ("format", "identity", "loop", "loss", "explore_policy", "optimizer", "replay", "rng")
OPTIONAL_PARTS = ("learner_updates",)
RNG_PARTS = ("torch", "numpy", "env")
#: The GPU generator's state, in the checkpoints of runs on one (the learner's draws there).
CUDA_RNG = "cuda"


class CheckpointError(RuntimeError):
    """A checkpoint that cannot be used; the message says why."""


@dataclass
class LoopState:
    """The training loop's own counters."""

    epoch: int = 0  # the next epoch to run
    env_steps: int = 0
    window: list[float] = field(default_factory=list)  # the last 50 episodes' successes
    episodes_to_90: int | None = None  # the episode at which the window reached 90 %
    epochs_to_90: int | None = None  # the epoch (from 0) that holds it
    env_steps_to_90: int | None = None  # env steps (forward and backward) by then
    wall_s: float = 0.0
    recording_id: str = ""  # the run's Rerun recording id ("": the run name, as runs before)


def upgrade_loop(loop: dict[str, Any], num_envs: int) -> dict[str, Any]:
    """A checkpoint's loop counters as they read today. Checkpoints written before the loop
    recorded each episode's success kept ``successes``: the last ⌈50 / B⌉ epochs' success
    fractions. Each becomes B episodes of that fraction, so the window's mean is exact again
    once 50 new episodes have run; the episode reaching 90 % is its epoch's last."""
    if "successes" in loop:
        fractions = loop.pop("successes")
        loop["window"] = [f for f in fractions for _ in range(num_envs)][-EPISODE_WINDOW:]
        epoch = loop.get("epochs_to_90")
        loop["episodes_to_90"] = None if epoch is None else paper_episode(epoch + 1, num_envs)
    return loop


def save_checkpoint(
    run_dir: Path, config: Config, loop: LoopState, learner: Learner, replay: Replay, env: EnvBase
) -> Path:
    """Write ``run_dir/checkpoint.pt`` atomically (temporary file, fsync, rename)."""
    state = checkpoint_state(config, loop, learner, replay, env)
    return write_atomically(Path(run_dir) / CHECKPOINT_NAME, lambda f: torch.save(state, f))


def checkpoint_state(
    config: Config, loop: LoopState, learner: Learner, replay: Replay, env: EnvBase
) -> dict[str, Any]:
    """Every part of a checkpoint (:data:`PARTS`), as :func:`restore_checkpoint` takes them."""
    return {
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
            **({CUDA_RNG: torch.cuda.get_rng_state(env.device)} if _on_cuda(env) else {}),
        },
    }


def _on_cuda(env: EnvBase) -> bool:
    return env.device is not None and torch.device(env.device).type == "cuda"


def snapshot_path(run_dir: Path, epoch: int) -> Path:
    """Where the snapshot taken before ``epoch`` lies: ``snapshots/epochNNNNN.pt``."""
    return Path(run_dir) / SNAPSHOT_DIR / snapshot_name(epoch)


def snapshot_epochs(run_dir: Path) -> list[int]:
    """The epochs whose snapshots lie in ``run_dir`` (:func:`snapshot_path`), in order."""
    epochs = (snapshot_epoch(path.name) for path in (Path(run_dir) / SNAPSHOT_DIR).glob("*.pt"))
    return sorted(epoch for epoch in epochs if epoch is not None)


def save_snapshot(run_dir: Path, epoch: int, learner: Learner) -> Path:
    """The networks (and targets) as they are before ``epoch`` (:func:`snapshot_path`)."""
    path = snapshot_path(run_dir, epoch)
    path.parent.mkdir(exist_ok=True)
    state = {"epoch": epoch, "loss": learner.loss.state_dict()}
    return write_atomically(path, lambda f: torch.save(state, f))


def read_checkpoint(run_dir: Path, config: Config) -> dict[str, Any]:
    """Load and check a checkpoint without touching anything; raise CheckpointError."""
    path = Path(run_dir) / CHECKPOINT_NAME
    if not path.is_file():
        raise CheckpointError(f"{run_dir}: no {CHECKPOINT_NAME} to resume from")
    try:
        state = torch.load(path, weights_only=False, map_location=config.device)
    except Exception as error:
        raise CheckpointError(f"{path}: unreadable checkpoint ({type(error).__name__})") from None
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not a ber_torchrl checkpoint of format {FORMAT}")
    _check_parts(path, state)
    identity = run_identity(config)
    try:
        saved = saved_identity(state["identity"])
        if set(saved) != set(identity):
            raise KeyError("identity")
    except (KeyError, TypeError, AttributeError):
        raise _damaged(path, "the checkpoint's `identity` is not a run's settings") from None
    differences = _differences(saved, identity)
    if differences:
        raise CheckpointError(
            f"{path}: the checkpoint was made with other settings: {'; '.join(differences)}"
        )
    return state


def _damaged(path: Path, what: str) -> CheckpointError:
    return CheckpointError(f"{path}: {what}; it was written by another version or damaged")


def _check_parts(path: Path, state: dict[str, Any]) -> None:
    """Every part of :data:`PARTS` there, and nothing else; the same for the RNG states."""
    missing = [part for part in PARTS if part not in state]
    if missing:
        raise _damaged(path, f"the checkpoint has no `{missing[0]}`")
    extra = sorted(set(state) - set(PARTS) - set(OPTIONAL_PARTS))
    if extra:
        raise _damaged(path, f"the checkpoint has an unknown part `{extra[0]}`")
    rng = state["rng"]
    if not isinstance(rng, dict) or sorted(set(rng) - {CUDA_RNG}) != sorted(RNG_PARTS):
        raise _damaged(path, f"the checkpoint's `rng` is not the states of {', '.join(RNG_PARTS)}")


def restore_checkpoint(
    state: dict[str, Any], learner: Learner, replay: Replay, env: EnvBase, path: Path
) -> LoopState:
    """Put a checked checkpoint's state into freshly built learner, replay and env; raise
    :class:`CheckpointError` naming the part of ``path`` that does not fit them."""
    steps = (
        ("loss", lambda: learner.loss.load_state_dict(state["loss"])),
        ("explore_policy", lambda: learner.explore_policy.load_state_dict(state["explore_policy"])),
        ("optimizer", lambda: learner.optimizer.load_state_dict(state["optimizer"])),
        ("replay", lambda: replay.load_state_dict(state["replay"])),
        ("rng", lambda: _restore_rng(state["rng"], env)),
        ("loop", lambda: LoopState(**upgrade_loop(state["loop"], env.batch_size.numel()))),
    )
    for part, restore in steps:
        try:
            loop = restore()
        except (KeyError, TypeError, ValueError, RuntimeError, IndexError, AttributeError) as error:
            reason = (str(error).strip().splitlines() or [type(error).__name__])[0][:200]
            raise _damaged(
                path, f"the checkpoint's `{part}` does not fit this run ({reason})"
            ) from None
    learner.updates = state.get("learner_updates", 0)
    return loop


def learner_settings(learner: Learner) -> dict[str, Any]:
    """The hyperparameters held in a learner's state (those it declares,
    ``Learner.settings``, and each optimiser group's lr, betas, …): what
    :func:`restore_checkpoint` would overwrite with the saved."""
    tensors = {
        (name, key): tensor.detach().clone()
        for name, module in (("loss", learner.loss), ("explore", learner.explore_policy))
        for key, tensor in module.state_dict().items()
        if key.rsplit(".", 1)[-1] in learner.settings
    }
    groups = [{k: v for k, v in g.items() if k != "params"} for g in learner.optimizer.param_groups]
    return {"tensors": tensors, "groups": groups}


def apply_learner_settings(learner: Learner, settings: dict[str, Any]) -> None:
    """Put back what :func:`learner_settings` took (a branch's own hyperparameters)."""
    modules = {"loss": learner.loss, "explore": learner.explore_policy}
    for (name, key), value in settings["tensors"].items():
        module = modules[name]
        named = {**dict(module.named_buffers()), **dict(module.named_parameters())}
        with torch.no_grad():
            named[key].copy_(value)
    for group, saved in zip(learner.optimizer.param_groups, settings["groups"], strict=True):
        group.update(saved)


def _restore_rng(rng: dict[str, Any], env: EnvBase) -> None:
    """The saved states; the GPU's where the run was and is on one (a run moved between
    the CPU and a GPU continues, though not draw for draw)."""
    torch.set_rng_state(rng["torch"].cpu())
    np.random.set_state(rng["numpy"])
    env.rng.set_state(rng["env"].cpu())
    if CUDA_RNG in rng and _on_cuda(env):
        torch.cuda.set_rng_state(rng[CUDA_RNG].cpu(), env.device)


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
