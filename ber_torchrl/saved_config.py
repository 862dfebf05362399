"""A saved run's config: reading ``config.yaml`` back as a typed config, what makes a run the
run it is (its identity, which a checkpoint carries and a resume must match), and the
upgrades that let settings saved by earlier versions read as they do today.

The schema itself is ``ber_torchrl.config``; nothing here imports torch.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException
from yaml import YAMLError

from ber_torchrl.config import (
    SNAKE_TASKS,
    TASK_SCHEMAS,
    AlgoConfig,
    Config,
    ConfigError,
    DDPGConfig,
    DQNConfig,
    PPOConfig,
    SACConfig,
    TD3Config,
    validate,
)
from ber_torchrl.config.algos import ON_POLICY, UNIFORM

#: What every run's config.yaml has said, from the first version on: what it ran.
_RUN_KEYS = ("algo", "task", "seed", "epochs")


def load_saved(path: Path) -> DictConfig:
    """A run's ``config.yaml`` as written, untyped; :class:`ConfigError` naming the file if
    it is missing, unreadable, or not a run's config (hand-edited, emptied, cut short)."""
    try:
        raw = OmegaConf.load(path)
    except FileNotFoundError:
        raise ConfigError(f"{path}: missing; the run cannot be read without it") from None
    except (OSError, YAMLError, OmegaConfBaseException, UnicodeDecodeError) as error:
        reason = (str(error).strip().splitlines() or [type(error).__name__])[0]
        raise ConfigError(f"{path}: unreadable ({reason})") from None
    missing = [key for key in _RUN_KEYS if not isinstance(raw, DictConfig) or key not in raw]
    if missing:
        raise ConfigError(f"{path}: not a run's config (no {missing[0]}); it was edited or damaged")
    return raw


def is_legacy_run(run_dir: Path) -> bool:
    """A run saved before runs wrote their marker (``run_directory.MARKER_NAME``): its first
    file, ``config.yaml``, reads as a whole run's config."""
    try:
        typed_config(load_saved(Path(run_dir) / "config.yaml"), str(run_dir))
    except ConfigError:
        return False
    return True


def load_run_config(run_dir: str | Path, device: str | None = None) -> Config:
    """The typed config of a run, from its ``config.yaml``; with ``device``, on that device
    instead of the one it trained on (a resumable key: where a run computes, not what)."""
    raw = load_saved(Path(run_dir) / "config.yaml")
    if device is not None:
        raw.device = device
    return typed_config(raw, f"{run_dir}/config.yaml")


#: What a resumed run may change: how it runs, not what it learns.
RESUMABLE_KEYS = (
    "epochs",
    "device",
    "threads",
    "eval_episodes",
    "eval_every",
    "reproducible",
    "checkpoint_every",
    "checkpoint_minutes",
    "progress_seconds",
    "snapshot_epochs",
    "rerun",
    "logger",
    "wandb",
    "algo.fast",  # the same numbers on TorchRL's public path, the way round a broken internal
)
#: How the command line asks for the run (continue it, start over, where its task's yaml
#: lies), not part of it.
LAUNCH_KEYS = ("resume", "overwrite", "config_dir")


def run_identity(config: Config) -> dict[str, Any]:
    """What makes a run the run it is: its config less :data:`RESUMABLE_KEYS` and
    :data:`LAUNCH_KEYS`. A checkpoint carries it, and a resume must match it."""
    return _less_resumable(asdict(config))


def saved_identity(saved: dict[str, Any]) -> dict[str, Any]:
    """A checkpoint's identity as :func:`run_identity` reads today: upgraded, and less the
    keys that became resumable after it was written (``eval_every``, ``reproducible`` and
    ``algo.fast`` were part of a run's identity when they were added)."""
    return _less_resumable(upgrade_saved(saved))


def is_resumable(key: str) -> bool:
    """Whether a resume may change the dotted ``key``: one of :data:`RESUMABLE_KEYS` or
    inside one."""
    return any(key == k or key.startswith(f"{k}.") for k in RESUMABLE_KEYS)


def _less_resumable(settings: dict[str, Any]) -> dict[str, Any]:
    """``settings`` less :data:`RESUMABLE_KEYS` (dotted ones inside their section) and
    :data:`LAUNCH_KEYS`, without changing ``settings``."""
    left_out = (*RESUMABLE_KEYS, *LAUNCH_KEYS)
    kept = {key: value for key, value in settings.items() if key not in left_out}
    for dotted in (key for key in RESUMABLE_KEYS if "." in key):
        section, name = dotted.split(".", 1)
        if isinstance(kept.get(section), dict):
            kept[section] = {k: v for k, v in kept[section].items() if k != name}
    return kept


def upgrade_saved(saved: dict[str, Any]) -> dict[str, Any]:
    """A saved run's settings (``config.yaml``'s, or a checkpoint's identity) as they read
    today, in place.

    * Runs saved before the paper's per-task schedules moved into ``conf/`` wrote
      ``algo.ber.schedule.name: paper``, meaning the task's schedule: ``step`` for the bit
      flip, ``exponential`` for the snake (both with their defaults).
    * ``algo.ber.backward_draws`` was called ``backward_replay``, the name of R_b itself.
    * Runs saved before branches existed have no ``branch``/``branch_epoch``/``branch_seed``:
      not a branch;
      nor ``schedule_epochs``: their schedules spanned their ``epochs``.
    * Runs saved before ``algo.ber.distil_at`` have none: never, the paper's schedule alone.
    * Runs saved before ``algo.ber.distil_trials`` have none: trials kept their schedule.
    * Runs saved before ``algo.ber.twin_filter`` have none: every twin kept, as the paper.
    * Runs saved before backward trials stepped the drawn rows alone have no
      ``algo.ber.backward_rows``: ``all``, the trials they ran (the length of a trial, and so
      the exploration noise drawn, depends on the rows not drawn too).
    * Runs saved before ``algo.ber.time_reversal`` and ``algo.ber.twin_goal`` have neither:
      the twins kept the forward velocities and had their segment's start as goal.
    * Gymnasium tasks saved before ``task.env.paired`` have none: a backward trial's reset
      drew from the gym's own generator.
    * Runs saved before ``algo.fast`` have none: TorchRL's internals, the one path then.
    * Runs saved before envs became plug-ins: :func:`_upgrade_task`.
    * Runs saved before learners and replays became plug-ins: :func:`_upgrade_algo`.
    """
    ber = saved.get("algo", {}).get("ber", {})
    schedule = ber.get("schedule", {})
    if schedule.get("name") == "paper":
        bitflip = saved.get("task", {}).get("name") == "bitflip"
        schedule["name"] = "step" if bitflip else "exponential"
    if "backward_replay" in ber:
        ber["backward_draws"] = ber.pop("backward_replay")
    ber.setdefault("distil_at", None)
    ber.setdefault("distil_trials", False)
    ber.setdefault("twin_filter", None)
    ber.setdefault("backward_rows", "all")
    ber.setdefault("time_reversal", False)
    ber.setdefault("twin_goal", "start")
    ber.setdefault("future_share", 0.5)  # read by twin_goal=mix alone
    saved.get("algo", {}).setdefault("fast", True)
    env = saved.get("task", {}).get("env", {})
    if str(env.get("_target_", "")).endswith("GoalGymEnv"):
        env.setdefault("paired", False)
    saved.setdefault("branch", None)
    saved.setdefault("branch_epoch", None)
    saved.setdefault("branch_seed", None)
    saved.setdefault("schedule_epochs", None)
    _upgrade_task(saved)
    _upgrade_algo(saved)
    return saved


#: ``algo.replay`` by name, as runs saved before replays became plug-ins name it.
_REPLAYS = {
    "uniform": {"_target_": UNIFORM},
    "her": {"_target_": "ber_torchrl.build_replays.her"},
    "ber": {"_target_": "ber_torchrl.build_replays.ber"},
    "ber_her": {"_target_": "ber_torchrl.build_replays.ber", "relabel": True},
    "on_policy": {"_target_": ON_POLICY},
}
#: The learners' keys that were ``algo``'s own then, and the learners that read each.
_MOVED = {
    "eps_start": ("dqn",),
    "eps_end": ("dqn",),
    "eps_decay_epochs": ("dqn",),
    "actor_lr": ("ddpg", "td3", "sac"),
    "noise_sigma": ("ddpg", "td3"),
    "policy_delay": ("td3",),
}
_LEARNERS = {
    "dqn": DQNConfig,
    "ddpg": DDPGConfig,
    "td3": TD3Config,
    "sac": SACConfig,
    "ppo": PPOConfig,
}


def _upgrade_algo(saved: dict[str, Any]) -> None:
    """An algo saved before learners and replays became plug-ins names its replay by name,
    and holds its learners' keys (``eps_*``, ``actor_lr``, ``noise_sigma``, ``policy_delay``)
    flat: the replay becomes its ``_target_``, each key moves to the learners that read it,
    and each learner's settings are completed with its defaults (which those runs had)."""
    algo = saved.get("algo")
    if not isinstance(algo, dict):
        return
    if isinstance(algo.get("replay"), str) and algo["replay"] in _REPLAYS:
        algo["replay"] = dict(_REPLAYS[algo["replay"]])
    for key, learners in _MOVED.items():
        if key in algo:
            value = algo.pop(key)
            for name in learners:
                algo.setdefault(name, {}).setdefault(key, value)
    if "learner" in algo:
        return  # saved with learners as plug-ins
    algo["learner"] = {}
    for name, schema in _LEARNERS.items():
        node = algo.setdefault(name, {})
        for key, value in asdict(schema()).items():
            node.setdefault(key, value)


def _upgrade_task(saved: dict[str, Any]) -> None:
    """A task saved before envs became plug-ins has no ``schema`` and no ``env``: it is the bit
    flip or the snake, by its name, and gets its schema's env; the snake's f was
    ``algo.ber.back_step`` then, which ``task.back_step`` is now (the old key stays)."""
    task = saved.get("task")
    if not isinstance(task, dict) or "schema" in task:
        return
    name = task.get("name")
    schema = "bitflip" if name == "bitflip" else "snake" if name in SNAKE_TASKS else None
    if schema is None:
        return  # not a task of ours: the plain schema reads it, or names what does not fit
    task["schema"] = schema
    task.setdefault("env", TASK_SCHEMAS[schema]().env)
    if schema == "snake":
        back_step = saved.get("algo", {}).get("ber", {}).get("back_step") or "paper"
        task.setdefault("back_step", back_step)


#: The config groups of ``conf/``: an override ``algo=ber`` sets ``algo.name``.
GROUPS = ("algo", "task")


def override_keys(overrides: Sequence[str], leave_out: Sequence[str] = ()) -> list[str]:
    """The config keys set on the command line, Hydra's own and ``leave_out`` left out."""
    keys = [o.split("=", 1)[0].lstrip("+~").split("@")[0] for o in overrides]
    return [k for k in keys if not k.startswith("hydra") and "/" not in k and k not in leave_out]


def saved_and_given(saved: DictConfig, cfg: DictConfig, key: str) -> tuple[str, Any, Any]:
    """An override's dotted path (a group's ``name``), and its value in the saved config and
    in the composed one, as plain values: what a resume or a branch compares."""
    path = f"{key}.name" if key in GROUPS else key
    old, new = (OmegaConf.select(c, path) for c in (saved, cfg))
    return path, *(OmegaConf.to_container(v) if OmegaConf.is_config(v) else v for v in (old, new))


def read_saved(path: Path) -> DictConfig:
    """A saved ``config.yaml`` as it reads today (:func:`upgrade_saved`), not yet typed: what
    the overrides of a resume or a branch are compared with and applied to, so that an
    override of a renamed key is not undone by the upgrade."""
    raw = load_saved(path)
    raw.pop("defaults", None)
    return OmegaConf.create(upgrade_saved(OmegaConf.to_container(raw)))


def typed_config(raw: DictConfig, origin: str) -> Config:
    """A saved config (which carries no types: the schemas are merged under it, the task's
    by its ``task.schema``, then :func:`validate` checks it); ``origin`` names it in errors."""
    try:
        raw.pop("defaults", None)  # written by runs before the schema lost its defaults list
        raw = OmegaConf.create(upgrade_saved(OmegaConf.to_container(raw)))
        schema = OmegaConf.select(raw, "task.schema", default="task")
        if schema not in TASK_SCHEMAS:
            raise ConfigError(f"{origin}: task.schema {schema!r} is unknown")
        typed = {"algo": OmegaConf.structured(AlgoConfig)}
        merged = OmegaConf.merge(OmegaConf.structured(Config), typed, raw)
    except (OmegaConfBaseException, AttributeError) as error:  # a hand-edited value or node
        reason = (str(error).strip().splitlines() or [type(error).__name__])[0]
        raise ConfigError(f"{origin}: not a run's config ({reason})") from None
    return validate(merged)
