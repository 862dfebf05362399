"""Structured configs: the typed schema behind ``conf/`` (Hydra's ConfigStore).

Hydra validates keys and types against these dataclasses when it composes the config, so a
misspelt key or a wrong type fails at start-up naming the key. Value checks that types
cannot express (ranges, combinations) live in ``__post_init__`` and :func:`validate`, and
raise :class:`ConfigError` whose message names the offending key. Reading a saved run's
config back, its identity and the upgrades of older saves: ``ber_torchrl.saved_config``.

The schema is split by floor: ``tasks`` (the envs' keys), ``algos`` (the learners' and
the replays'), and the run's own keys here; ``checks`` holds the error they raise.
Nothing here imports torch.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig, OmegaConf, read_write

from ber_torchrl.config.algos import (
    CONTINUOUS_BASES,
    DISCRETE_BASES,
    AlgoConfig,
    BERConfig,
    HERConfig,
    ScheduleConfig,
)
from ber_torchrl.config.checks import ConfigError, require
from ber_torchrl.config.learners import DDPGConfig, DQNConfig, PPOConfig, SACConfig, TD3Config
from ber_torchrl.config.loggers import WandbConfig, logger_names
from ber_torchrl.config.tasks import (
    SNAKE_TASKS,
    TASK_SCHEMAS,
    BitFlipTaskConfig,
    RobotConfig,
    SnakeTaskConfig,
    TaskConfig,
    typed_task,
)

__all__ = [
    "CONTINUOUS_BASES",
    "DISCRETE_BASES",
    "MAX_SEED",
    "SNAKE_TASKS",
    "TASK_SCHEMAS",
    "AlgoConfig",
    "BERConfig",
    "BitFlipTaskConfig",
    "Config",
    "ConfigError",
    "DDPGConfig",
    "DQNConfig",
    "HERConfig",
    "PPOConfig",
    "RerunConfig",
    "RobotConfig",
    "SACConfig",
    "ScheduleConfig",
    "SnakeTaskConfig",
    "TD3Config",
    "TaskConfig",
    "WandbConfig",
    "register_configs",
    "validate",
]

#: NumPy takes seeds below 2^32; the evaluation stream is seeded at seed + 1,000,003.
MAX_SEED = 2**32 - 1_000_004


@dataclass
class RerunConfig:
    enabled: bool = True
    episode_every: int = 50  # log an episode's states every this many epochs

    def __post_init__(self) -> None:
        require(
            self.episode_every >= 1,
            "rerun.episode_every",
            f"must be >= 1, got {self.episode_every}",
        )


@dataclass
class Config:
    algo: Any = MISSING  # an AlgoConfig, from conf/algo/
    task: Any = MISSING  # a TaskConfig subclass, from conf/task/
    seed: int = 0
    epochs: int = 2000
    # the epochs the run's schedules span (the random-target curriculum, DQN's ε decay);
    # None: ``epochs``. A branch keeps its parent's, so that a short branch sees what it saw.
    schedule_epochs: int | None = None
    eval_episodes: int = 100  # greedy test episodes at the end of the run
    # a greedy test of eval_episodes episodes every this many epochs (the test_success column
    # of metrics.csv: one fixed set of starts and goals, apart from training); 0: none
    eval_every: int = 0
    # the learner, the replays and the env's tensors (cuda: the snake's fused physics still
    # runs on the CPU, its state copied there and back); evaluation tools run on the CPU
    device: str = "cpu"
    threads: int = 1  # torch threads; small networks run fastest single-threaded
    # pin torch's and MKL's CPU dispatch (origin.PINNED_DISPATCH), so that the run's numbers
    # are the same on every x86-64 CPU, not only on CPUs of this one's instruction set
    reproducible: bool = False
    checkpoint_every: int = 100  # epochs between checkpoints (also written at the end) ...
    checkpoint_minutes: float = 5.0  # ... and minutes between them, whichever comes first
    progress_seconds: float = 60.0  # seconds between progress lines when not at a terminal
    # networks saved before these epochs into snapshots/ (the Q-maps of the paper's Fig. 7)
    snapshot_epochs: list[int] = field(default_factory=lambda: [0, 100, 500, 1000])
    resume: str | None = None  # a run directory to continue, or "auto" (docs/runs.md)
    overwrite: bool = False  # allow starting afresh in a directory holding a run
    # the folder of the user's own (--config-dir) whose task/ held the task's yaml, which a
    # resume or a branch composes again: set by train.py, never given (launch.prepare)
    config_dir: str | None = None
    branch: str | None = None  # a run directory whose first branch_epoch epochs this replays
    branch_epoch: int | None = None  # ... and from which it runs with its own overrides
    branch_seed: int | None = None  # a placebo branch: other draws from branch_epoch on
    rerun: RerunConfig = field(default_factory=RerunConfig)
    # TorchRL's loggers beside metrics.csv and Rerun, into the run's loggers/: csv, tensorboard,
    # wandb, a list of them, or none (the default: a run needs no optional package)
    logger: Any = field(default_factory=list)
    wandb: WandbConfig = field(default_factory=WandbConfig)

    def __post_init__(self) -> None:
        self.logger = logger_names(self.logger)
        require(0 <= self.seed <= MAX_SEED, "seed", f"must be in [0, {MAX_SEED}], got {self.seed}")
        require(self.epochs >= 1, "epochs", f"must be >= 1, got {self.epochs}")
        require(
            self.schedule_epochs is None or self.schedule_epochs >= 1,
            "schedule_epochs",
            f"must be >= 1, got {self.schedule_epochs}",
        )
        require(self.eval_episodes >= 0, "eval_episodes", "must be >= 0")
        require(self.eval_every >= 0, "eval_every", f"must be >= 0, got {self.eval_every}")
        require(
            self.eval_every == 0 or self.eval_episodes >= 1,
            "eval_every",
            "needs eval_episodes >= 1 (the episodes of each test)",
        )
        require(self.threads >= 1, "threads", f"must be >= 1, got {self.threads}")
        require(self.checkpoint_every >= 1, "checkpoint_every", "must be >= 1")
        require(self.checkpoint_minutes > 0, "checkpoint_minutes", "must be > 0")
        require(self.progress_seconds > 0, "progress_seconds", "must be > 0")
        require(
            all(epoch >= 0 for epoch in self.snapshot_epochs),
            "snapshot_epochs",
            f"must be epochs >= 0, got {self.snapshot_epochs}",
        )
        _check_device(self.device)
        if self.branch_epoch is not None:
            require(self.branch is not None, "branch_epoch", "set only with branch=<run dir>")
            require(
                self.branch_epoch >= 1,
                "branch_epoch",
                f"must be >= 1 (a branch shares an epoch with its parent), got {self.branch_epoch}",
            )
        if self.branch_seed is not None:
            require(self.branch is not None, "branch_seed", "set only with branch=<run dir>")
            require(0 <= self.branch_seed <= MAX_SEED, "branch_seed", f"must be in [0, {MAX_SEED}]")

    @property
    def span(self) -> int:
        """The epochs the run's schedules span: ``schedule_epochs``, else ``epochs``."""
        return self.schedule_epochs or self.epochs


def _check_device(device: str) -> None:
    """A device torch knows and this machine has (torch is imported only for a non-CPU one)."""
    if device == "cpu":
        return
    import torch

    try:
        kind = torch.device(device).type
    except RuntimeError:
        raise ConfigError(
            f"device: {device!r} is not a torch device (cpu, cuda, cuda:1, mps)"
        ) from None
    available = {"cuda": torch.cuda.is_available, "mps": torch.backends.mps.is_available}
    require(
        kind in available and available[kind](),
        "device",
        f"{device!r} is not available on this machine (torch {torch.__version__})",
    )


def _unknown_keys(given: Any, schema: Any, prefix: str = "") -> list[str]:
    """Dotted keys of ``given`` that ``schema`` lacks (a ``+key=`` override Hydra let in)."""
    if not (isinstance(given, dict) and isinstance(schema, dict)):
        return []
    unknown = []
    for key, value in given.items():
        if key not in schema:
            close = difflib.get_close_matches(str(key), list(map(str, schema)), n=1)
            hint = f" (did you mean {prefix}{close[0]}?)" if close else ""
            unknown.append(f"{prefix}{key}: not a config key{hint}")
        else:
            unknown += _unknown_keys(value, schema[key], f"{prefix}{key}.")
    return unknown


def _with_typed_task(cfg: DictConfig) -> DictConfig:
    """``cfg`` with its task typed by its schema (``tasks.typed_task``), every task key set."""
    if OmegaConf.is_missing(cfg, "task") or not isinstance(cfg.task, DictConfig):
        return cfg
    task = typed_task(cfg.task)
    if task is not cfg.task:
        cfg = cfg.copy()
        with read_write(cfg):
            cfg.task = task
    missing = sorted(key for key in OmegaConf.missing_keys(cfg) if key.startswith("task."))
    if missing:  # one line naming the key, where OmegaConf would name only the schema
        raise ConfigError(
            f"{missing[0]}: has no value; set it in the task's yaml, or {missing[0]}=..."
        )
    return cfg


def _move_back_step(config: Config) -> None:
    """``algo.ber.back_step``, f's key before f became the snake's own option, still sets
    ``task.back_step`` (and stays, so that a resume given it again matches the run); tasks
    without the option ignore it, as the bit flip always did."""
    back_step = config.algo.ber.back_step
    if back_step is not None and hasattr(config.task, "back_step"):
        config.task.back_step = back_step


def validate(cfg: DictConfig) -> Config:
    """Build the typed config (running every ``__post_init__``) and check combinations."""
    cfg = _with_typed_task(cfg)
    try:
        config: Config = OmegaConf.to_object(cfg)  # type: ignore[assignment]
    except ConfigError:
        raise
    except Exception as error:  # OmegaConf's own errors carry the full key
        raise ConfigError(str(error).splitlines()[0]) from None
    unknown = _unknown_keys(
        OmegaConf.to_container(cfg), OmegaConf.to_container(OmegaConf.structured(config))
    )
    if unknown:
        raise ConfigError(unknown[0])
    _move_back_step(config)
    if config.algo.learner:  # a learner of one's own answers for its action space
        return config
    base = config.algo.resolved_base(config.task.action_space)
    allowed = DISCRETE_BASES if config.task.action_space == "discrete" else CONTINUOUS_BASES
    require(
        base in allowed,
        "algo.base",
        f"{base!r} cannot act in the {config.task.action_space} action space of "
        f"task={config.task.name}; use one of {allowed}",
    )
    return config


def register_configs() -> None:
    """Register the schemas that ``conf/`` builds on."""
    cs = ConfigStore.instance()
    cs.store(name="config_schema", node=Config)
    cs.store(group="schema", name="algo", node=AlgoConfig)
    for name, schema in TASK_SCHEMAS.items():
        cs.store(group="schema", name=name, node=schema)
