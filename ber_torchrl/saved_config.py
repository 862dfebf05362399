"""A saved run's config: reading ``config.yaml`` back as a typed config, what makes a run the
run it is (its identity, which a checkpoint carries and a resume must match), and the
upgrades that let settings saved by earlier versions read as they do today.

The schema itself is ``ber_torchrl.config``; nothing here imports torch.
"""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from ber_torchrl.config import (
    SNAKE_TASKS,
    AlgoConfig,
    BitFlipTaskConfig,
    Config,
    ConfigError,
    SnakeTaskConfig,
    validate,
)

TASK_SCHEMAS = {"bitflip": BitFlipTaskConfig, **dict.fromkeys(SNAKE_TASKS, SnakeTaskConfig)}


def load_run_config(run_dir: str | Path) -> Config:
    """The typed config of a run, from its ``config.yaml``."""
    return typed_config(OmegaConf.load(Path(run_dir) / "config.yaml"), f"{run_dir}/config.yaml")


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
#: How the command line asks for the run (continue it, start over), not part of it.
LAUNCH_KEYS = ("resume", "overwrite")


def run_identity(config: Config) -> dict[str, Any]:
    """What makes a run the run it is: its config less :data:`RESUMABLE_KEYS` and
    :data:`LAUNCH_KEYS`. A checkpoint carries it, and a resume must match it."""
    left_out = (*RESUMABLE_KEYS, *LAUNCH_KEYS)
    return {key: value for key, value in asdict(config).items() if key not in left_out}


def upgrade_saved(saved: dict[str, Any]) -> dict[str, Any]:
    """A saved run's settings (``config.yaml``'s, or a checkpoint's identity) as they read
    today, in place.

    * Runs saved before the paper's per-task schedules moved into ``conf/`` wrote
      ``algo.ber.schedule.name: paper``, meaning the task's schedule: ``step`` for the bit
      flip, ``exponential`` for the snake (both with their defaults).
    * ``algo.ber.backward_draws`` was called ``backward_replay``, the name of R_b itself.
    * Runs saved before branches existed have no ``branch``/``branch_epoch``/``branch_seed``:
      not a branch; nor ``schedule_epochs``: their schedules spanned their ``epochs``.
    """
    ber = saved.get("algo", {}).get("ber", {})
    schedule = ber.get("schedule", {})
    if schedule.get("name") == "paper":
        bitflip = saved.get("task", {}).get("name") == "bitflip"
        schedule["name"] = "step" if bitflip else "exponential"
    if "backward_replay" in ber:
        ber["backward_draws"] = ber.pop("backward_replay")
    saved.setdefault("branch", None)
    saved.setdefault("branch_epoch", None)
    saved.setdefault("branch_seed", None)
    saved.setdefault("schedule_epochs", None)
    return saved


def typed_config(raw: DictConfig, origin: str) -> Config:
    """A saved config (which carries no types: the schemas are merged under it, then
    :func:`validate` checks it); ``origin`` names it in errors."""
    raw.pop("defaults", None)  # written by runs before the schema lost its defaults list
    task_name = OmegaConf.select(raw, "task.name")
    if task_name not in TASK_SCHEMAS:
        raise ConfigError(f"{origin}: task.name {task_name!r} is unknown")
    raw = OmegaConf.create(upgrade_saved(OmegaConf.to_container(raw)))
    typed = {
        "task": OmegaConf.structured(TASK_SCHEMAS[task_name]),
        "algo": OmegaConf.structured(AlgoConfig),
    }
    return validate(OmegaConf.merge(OmegaConf.structured(Config), typed, raw))
