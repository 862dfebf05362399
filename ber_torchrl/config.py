"""Structured configs: the typed schema behind ``conf/`` (Hydra's ConfigStore).

Hydra validates keys and types against these dataclasses when it composes the config, so a
misspelt key or a wrong type fails at start-up naming the key. Value checks that types
cannot express (ranges, combinations) live in ``__post_init__`` and :func:`validate`, and
raise :class:`ConfigError` whose message names the offending key. Reading a saved run's
config back, its identity and the upgrades of older saves: ``ber_torchrl.saved_config``.

Longer than ~300 lines on purpose: it is the one home of every key (each with its one-line
meaning), and splitting the schema would split Hydra's single ConfigStore registration.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig, OmegaConf

DISCRETE_BASES = ("dqn",)
CONTINUOUS_BASES = ("ddpg", "td3", "sac", "ppo")
REPLAYS = ("uniform", "her", "ber", "ber_her", "on_policy")
SCHEDULE_NAMES = ("exponential", "step", "constant", "linear")
HER_STRATEGIES = ("future", "final", "episode", "random")  # TorchRL's HERReplayBuffer
#: Largest RK4 step found stable for the default robot (docs/results/snake/convergence.md).
SNAKE_MAX_DT = 0.05
FIXED_TARGET = (0.0, 0.5)  # fixed_target's default target (m), paper Sec. III-C-2
#: The default robot's top speed over the ground (m/s): 32.43 mm/s, the fastest constant-bias
#: gait of docs/results/snake/steering.md (``python -m ber_torchrl.validation.snake_steering``).
#: A target farther from the start (the origin) than this speed carries the robot in an
#: episode, ``task.max_steps`` periods, cannot be reached.
SNAKE_TOP_SPEED = 0.0325
#: NumPy takes seeds below 2^32; the evaluation stream is seeded at seed + 1,000,003.
MAX_SEED = 2**32 - 1_000_004
SCHEDULE_COUNTS = ("episodes", "epochs")
BACK_STEP_MAPS = ("paper", "exact")


class ConfigError(ValueError):
    """A user error in the config; its message names the key."""


def _require(ok: bool, key: str, message: str) -> None:
    if not ok:
        raise ConfigError(f"{key}: {message}")


def _probability(value: float | None, key: str) -> None:
    if value is not None:
        _require(0.0 <= value <= 1.0, key, f"must be a probability in [0, 1], got {value}")


# -- tasks --------------------------------------------------------------------------


@dataclass
class TaskConfig:
    """What every task has; ``action_space`` tells which learners fit it."""

    name: str = MISSING
    action_space: str = MISSING
    num_envs: int = 1  # episodes collected side by side in one epoch

    def __post_init__(self) -> None:
        _require(self.num_envs >= 1, "task.num_envs", f"must be >= 1, got {self.num_envs}")


@dataclass
class BitFlipTaskConfig(TaskConfig):
    """The n-bit flipping game (paper Sec. II-C)."""

    name: str = "bitflip"
    action_space: str = "discrete"
    n_bits: int = 8
    max_steps: int | None = None  # None: n_bits steps, as in the HER paper

    def __post_init__(self) -> None:
        super().__post_init__()
        _require(self.n_bits >= 1, "task.n_bits", f"must be >= 1, got {self.n_bits}")
        if self.max_steps is not None:
            _require(self.max_steps >= 1, "task.max_steps", f"must be >= 1, got {self.max_steps}")


#: The snake's tasks (paper Sec. III-C-2 and III-C-3).
SNAKE_TASKS = ("fixed_target", "random_target")
#: Six bending actuators of two sections each (four chambers: a left and a right per section).
SNAKE_ACTUATORS, SNAKE_SECTIONS = 6, 12


def per_actuator_wiring() -> list[list[int]]:
    """One 90° phase step per actuator: actuator j (both its sections) has its left chambers on
    path (j mod 4) + 1 and its right chambers on ((j + 2) mod 4) + 1; 1.5 waves on the body."""
    per_section = SNAKE_SECTIONS // SNAKE_ACTUATORS
    actuators = [k // per_section for k in range(SNAKE_SECTIONS)]
    return [[j % 4 + 1, (j + 2) % 4 + 1] for j in actuators]


def per_section_wiring() -> list[list[int]]:
    """One 90° phase step per section: section k's left chamber on path (k mod 4) + 1, its
    right chamber on ((k + 2) mod 4) + 1; three waves on the body (the first reading of Fig. 3B)."""
    return [[k % 4 + 1, (k + 2) % 4 + 1] for k in range(SNAKE_SECTIONS)]


@dataclass
class RobotConfig:
    """The pneumatic soft snake robot (paper Sec. III-C; ``../shared/paper/NOTES.md``).

    ``wiring`` names a table of ``wirings``: (left path, right path) per section from the
    tail, paths 1-4 of Eq. 9. ``per_actuator`` is the default because its measured speeds and
    turning rates match Table I (docs/results/snake/steering.md); ``per_section`` is the earlier
    reading. The paper gives only the friction ratios 1 : 1 : 1.5; μ_f = 0.2 is our choice
    (the small Froude number makes the gait depend on the ratios, not the level).
    """

    wiring: str = "per_actuator"
    wirings: dict[str, list[list[int]]] = field(
        default_factory=lambda: {
            "per_actuator": per_actuator_wiring(),
            "per_section": per_section_wiring(),
        }
    )
    p_m: float = 276.0  # amplitude of the path pressures (kPa), Eq. 9
    b_m: float = 276.0  # largest bias (kPa), Eq. 10
    k_b: float = 0.058  # bending per pressure difference (1/(kPa·m)), Eq. 6
    period: float = 1.0  # actuation period T (s)
    length: float = 0.5  # body length L (m)
    density: float = 1.08  # linear density ρ (kg/m)
    mu_f: float = 0.2  # forward Coulomb coefficient, Eq. 7
    mu_b: float = 0.2  # backward
    mu_t: float = 0.3  # transverse
    v_reg: float = 5e-3  # friction regularisation speed (m/s)
    segments_per_section: int = 4  # serpentine chain segments resolving each section

    def __post_init__(self) -> None:
        positive = ("p_m", "b_m", "k_b", "period", "length", "density", "mu_f", "mu_b", "mu_t")
        for name in (*positive, "v_reg", "segments_per_section"):
            value = getattr(self, name)
            _require(value > 0, f"task.robot.{name}", f"must be > 0, got {value}")
        _require(
            self.wiring in self.wirings,
            "task.robot.wiring",
            f"must be one of {sorted(self.wirings)}, got {self.wiring!r}",
        )
        for name, table in self.wirings.items():
            check_wiring(table, f"task.robot.wirings.{name}")

    def wiring_table(self) -> tuple[tuple[int, int], ...]:
        """The chosen wiring as (left path, right path) per section."""
        return tuple((left, right) for left, right in self.wirings[self.wiring])


def check_wiring(table: Any, key: str) -> None:
    """A wiring table has one (left, right) pair of distinct paths in 1-4 per section."""
    _require(
        len(table) == SNAKE_SECTIONS,
        key,
        f"must have {SNAKE_SECTIONS} sections (rows), got {len(table)}",
    )
    for k, row in enumerate(table):
        _require(len(row) == 2, key, f"section {k} must be [left, right], got {list(row)}")
        left, right = row
        _require(
            {left, right} <= {1, 2, 3, 4} and left != right,
            key,
            f"section {k} must be two distinct paths in 1-4, got {list(row)}",
        )


@dataclass
class SnakeTaskConfig(TaskConfig):
    """The soft snake robot reaching a target (paper Sec. III); ``name`` is the task.

    The home of the task's defaults: ``SoftSnakeEnv`` takes its own from here.
    """

    name: str = "fixed_target"  # fixed_target | random_target
    action_space: str = "continuous"
    target: list[float] = field(default_factory=lambda: list(FIXED_TARGET))  # fixed_target's
    max_steps: int = 150  # periods (1 s each) before truncation
    dt: float = 0.04  # the simulator's RK4 step (s), from the convergence study
    physics: str = "fused"  # fused (numba kernel) | reference (torch, checked per period)
    w_1: float = -0.15  # weight of the distance ratio ΔL/ΔL_0, Eq. 13
    w_2: float = -1.0  # weight of the heading error 2Δθ_r/π, Eq. 13
    success_reward: float = 50.0  # R_g, Eq. 13
    success_radius: float = 0.03  # ε (m): the goal is reached within it
    robot: RobotConfig = field(default_factory=RobotConfig)

    def __post_init__(self) -> None:
        super().__post_init__()
        _require(
            self.name in SNAKE_TASKS,
            "task.name",
            f"must be one of {SNAKE_TASKS}, got {self.name!r}",
        )
        _require(self.max_steps >= 1, "task.max_steps", f"must be >= 1, got {self.max_steps}")
        _require(self.dt > 0, "task.dt", f"must be > 0, got {self.dt}")
        simulators = ("fused", "reference")
        _require(
            self.physics in simulators,
            "task.physics",
            f"must be one of {simulators}, got {self.physics!r}",
        )
        period = self.robot.period
        steps = round(period / self.dt)
        _require(
            steps >= 1 and abs(steps * self.dt - period) < 1e-9,
            "task.dt",
            f"must divide the {period:g} s actuation period (e.g. 0.04), got {self.dt}",
        )
        _require(
            self.dt <= SNAKE_MAX_DT,
            "task.dt",
            f"must be <= {SNAKE_MAX_DT} s, where RK4 stays stable, got {self.dt}",
        )
        _require(
            len(self.target) == 2 and all(math.isfinite(v) for v in self.target),
            "task.target",
            f"must be finite [x, y] in metres, got {self.target}",
        )
        _require(
            self.name == "fixed_target" or self.target == list(FIXED_TARGET),
            "task.target",
            "only task=fixed_target has a fixed target; random_target draws its own",
        )
        _require(self.w_1 <= 0, "task.w_1", f"must be <= 0 (a cost), got {self.w_1}")
        _require(self.w_2 <= 0, "task.w_2", f"must be <= 0 (a cost), got {self.w_2}")
        _require(self.success_reward >= 0, "task.success_reward", "must be >= 0")
        _require(
            self.success_radius > 0,
            "task.success_radius",
            f"must be > 0, got {self.success_radius}",
        )
        if self.name == "fixed_target":
            self._check_target_reachable()

    def _check_target_reachable(self) -> None:
        """The fixed target lies beyond the goal radius and within an episode's crawl."""
        distance = math.hypot(*self.target)
        reach = SNAKE_TOP_SPEED * self.max_steps * self.robot.period
        _require(
            distance <= reach,
            "task.target",
            f"{self.target} is {distance:.3g} m from the start, beyond the {reach:.3g} m the robot "
            f"crawls in an episode (task.max_steps={self.max_steps} periods of "
            f"{self.robot.period:g} s at its top speed of {1000 * SNAKE_TOP_SPEED:g} mm/s)",
        )
        _require(
            distance > self.success_radius,
            "task.target",
            f"{self.target} is within the goal radius task.success_radius={self.success_radius} m "
            "of the start (the origin): every episode would succeed at its first step",
        )


# -- algorithms ---------------------------------------------------------------------


@dataclass
class ScheduleConfig:
    """P_{t,b}, the probability of drawing a transition from R_b at the paper's epoch i.

    The default is the snake's (Sec. III-C): 0.5·exp(−0.002 i) until epoch 2,500, then 0;
    ``conf/tuning/bitflip.yaml`` sets the bit flip's ``step`` (Sec. II-C: 1 until epoch
    1,000, then 0). Unset fields keep the schedule's own defaults, which are these values.
    The paper's epoch is one episode; ``count=epochs`` counts the loop's epochs of
    ``task.num_envs`` episodes instead (the ablation's epoch-counted schedule).
    """

    name: str = "exponential"  # exponential | step | constant | linear
    p0: float | None = None  # starting probability (None: the schedule's default)
    p_end: float = 0.0  # final probability (linear)
    rate: float = 0.002  # exponential decay per epoch
    horizon: int | None = None  # last epoch with P_{t,b} > 0 (None: the schedule's default)
    count: str = "episodes"  # i counts episodes (the paper's epochs) | epochs (of num_envs)

    def __post_init__(self) -> None:
        _require(self.rate >= 0, "algo.ber.schedule.rate", f"must be >= 0, got {self.rate}")


@dataclass
class BERConfig:
    """Back-stepping Experience Replay (paper Algorithm 1)."""

    schedule: ScheduleConfig = field(default_factory=ScheduleConfig)
    backward_trials: bool = True  # run backward trials (Algorithm 1, line 19) w.p. P_b
    p_trial: float | None = None  # P_b; None: P_b = P_{t,b}, as in the paper
    backward_replay: bool = True  # sample R_b w.p. P_{t,b}; false: never (P_b keeps schedule)
    cut_at_goal: bool = True  # end each reversed episode at its first twin reaching the goal
    back_step: str = "paper"  # f of the snake: paper (b_t, −c) | exact (b_{t−1}, −c)

    def __post_init__(self) -> None:
        for key, value, allowed in (
            ("schedule.name", self.schedule.name, SCHEDULE_NAMES),
            ("schedule.count", self.schedule.count, SCHEDULE_COUNTS),
            ("back_step", self.back_step, BACK_STEP_MAPS),
        ):
            _require(
                value in allowed, f"algo.ber.{key}", f"must be one of {allowed}, got {value!r}"
            )
        _probability(self.p_trial, "algo.ber.p_trial")
        _probability(self.schedule.p0, "algo.ber.schedule.p0")
        _probability(self.schedule.p_end, "algo.ber.schedule.p_end")
        if self.schedule.horizon is not None:
            _require(
                self.schedule.horizon >= 0,
                "algo.ber.schedule.horizon",
                f"must be >= 0, got {self.schedule.horizon}",
            )


@dataclass
class HERConfig:
    """Hindsight relabelling through TorchRL's HERReplayBuffer."""

    ratio: float = 0.8
    strategy: str = "future"

    def __post_init__(self) -> None:
        _probability(self.ratio, "algo.her.ratio")
        _require(
            self.strategy in HER_STRATEGIES,
            "algo.her.strategy",
            f"must be one of {HER_STRATEGIES}, got {self.strategy!r}",
        )


@dataclass
class PPOConfig:
    """PPO's own settings (its batch is each epoch's trials, not a replay)."""

    lr: float = 3e-4
    minibatch_size: int = 64
    passes: int = 10  # passes over each epoch's batch
    clip_epsilon: float = 0.2  # clipping of the probability ratio
    gae_lambda: float = 0.95  # λ of the advantage estimate
    entropy_coef: float = 1e-3  # weight of the entropy bonus

    def __post_init__(self) -> None:
        _require(self.lr > 0, "algo.ppo.lr", f"must be > 0, got {self.lr}")
        _require(self.minibatch_size >= 1, "algo.ppo.minibatch_size", "must be >= 1")
        _require(self.passes >= 1, "algo.ppo.passes", "must be >= 1")
        _require(
            self.clip_epsilon > 0, "algo.ppo.clip_epsilon", f"must be > 0, got {self.clip_epsilon}"
        )
        _probability(self.gae_lambda, "algo.ppo.gae_lambda")


@dataclass
class AlgoConfig:
    """An off-policy learner (``base``) fed by a replay scheme (``replay``)."""

    name: str = MISSING
    base: str = "auto"  # dqn | ddpg | td3 | sac | ppo; auto: dqn on discrete, else ddpg
    replay: str = "uniform"  # uniform | her | ber | ber_her | on_policy (ppo)
    gamma: float = 0.98
    lr: float = 1e-3
    hidden_sizes: list[int] = field(default_factory=lambda: [256])
    batch_size: int = 128
    updates_per_epoch: int = 16  # N of Algorithm 1
    buffer_size: int = 1_000_000
    tau: float = 0.05  # Polyak step of the target networks
    warmup_epochs: int = 1  # epochs of data before the first update (PPO: all in its first batch)
    eps_start: float = 1.0  # DQN: ε of the ε-greedy policy, annealed linearly ...
    eps_end: float = 0.05
    eps_decay_epochs: int = 300  # ... over this many epochs
    actor_lr: float = 1e-3  # DDPG/TD3/SAC: the actor's learning rate (``lr`` is the critics')
    noise_sigma: float = 0.2  # DDPG/TD3: std of the Gaussian action noise
    policy_delay: int = 2  # TD3: critic updates per actor and target update
    compile: bool = False  # torch.compile the loss forward (pays off after ~10^4 updates)
    ppo: PPOConfig = field(default_factory=lambda: PPOConfig())
    her: HERConfig = field(default_factory=HERConfig)
    ber: BERConfig = field(default_factory=BERConfig)

    def __post_init__(self) -> None:
        bases = ("auto", *DISCRETE_BASES, *CONTINUOUS_BASES)
        _require(self.base in bases, "algo.base", f"must be one of {bases}, got {self.base!r}")
        _require(self.replay in REPLAYS, "algo.replay", f"must be one of {REPLAYS}")
        _require(0.0 < self.gamma <= 1.0, "algo.gamma", f"must be in (0, 1], got {self.gamma}")
        _require(self.lr > 0, "algo.lr", f"must be > 0, got {self.lr}")
        _require(self.actor_lr > 0, "algo.actor_lr", f"must be > 0, got {self.actor_lr}")
        _require(self.noise_sigma >= 0, "algo.noise_sigma", "must be >= 0")
        _require(
            self.policy_delay >= 1, "algo.policy_delay", f"must be >= 1, got {self.policy_delay}"
        )
        _require(self.batch_size >= 1, "algo.batch_size", f"must be >= 1, got {self.batch_size}")
        _require(
            self.buffer_size >= self.batch_size,
            "algo.buffer_size",
            f"must hold a batch (>= algo.batch_size = {self.batch_size}), got {self.buffer_size}",
        )
        _require(self.updates_per_epoch >= 0, "algo.updates_per_epoch", "must be >= 0")
        _require(0.0 < self.tau <= 1.0, "algo.tau", f"must be in (0, 1], got {self.tau}")
        _require(
            len(self.hidden_sizes) >= 1 and all(h >= 1 for h in self.hidden_sizes),
            "algo.hidden_sizes",
            f"must be one or more layer widths >= 1, got {self.hidden_sizes}",
        )
        _require(self.warmup_epochs >= 0, "algo.warmup_epochs", "must be >= 0")
        _require(self.eps_decay_epochs >= 1, "algo.eps_decay_epochs", "must be >= 1")
        _require(
            (self.base == "ppo") == (self.replay == "on_policy"),
            "algo.replay",
            "on_policy goes with algo.base=ppo, and ppo with on_policy",
        )
        _probability(self.eps_start, "algo.eps_start")
        _probability(self.eps_end, "algo.eps_end")

    def resolved_base(self, action_space: str) -> str:
        if self.base != "auto":
            return self.base
        return "dqn" if action_space == "discrete" else "ddpg"


# -- the run ------------------------------------------------------------------------


@dataclass
class RerunConfig:
    enabled: bool = True
    episode_every: int = 50  # log an episode's states every this many epochs

    def __post_init__(self) -> None:
        _require(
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
    eval_episodes: int = 100  # greedy test episodes at the end of the run
    device: str = "cpu"
    threads: int = 1  # torch threads; small networks run fastest single-threaded
    checkpoint_every: int = 100  # epochs between checkpoints (also written at the end) ...
    checkpoint_minutes: float = 5.0  # ... and minutes between them, whichever comes first
    progress_seconds: float = 60.0  # seconds between progress lines when not at a terminal
    # networks saved before these epochs into snapshots/ (the Q-maps of the paper's Fig. 7)
    snapshot_epochs: list[int] = field(default_factory=lambda: [0, 100, 500, 1000])
    resume: str | None = None  # a run directory to continue, or "auto" (see README)
    overwrite: bool = False  # allow starting afresh in a directory holding a run
    rerun: RerunConfig = field(default_factory=RerunConfig)

    def __post_init__(self) -> None:
        _require(0 <= self.seed <= MAX_SEED, "seed", f"must be in [0, {MAX_SEED}], got {self.seed}")
        _require(self.epochs >= 1, "epochs", f"must be >= 1, got {self.epochs}")
        _require(self.eval_episodes >= 0, "eval_episodes", "must be >= 0")
        _require(self.threads >= 1, "threads", f"must be >= 1, got {self.threads}")
        _require(self.checkpoint_every >= 1, "checkpoint_every", "must be >= 1")
        _require(self.checkpoint_minutes > 0, "checkpoint_minutes", "must be > 0")
        _require(self.progress_seconds > 0, "progress_seconds", "must be > 0")
        _require(
            all(epoch >= 0 for epoch in self.snapshot_epochs),
            "snapshot_epochs",
            f"must be epochs >= 0, got {self.snapshot_epochs}",
        )
        _check_device(self.device)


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
    _require(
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


def validate(cfg: DictConfig) -> Config:
    """Build the typed config (running every ``__post_init__``) and check combinations."""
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
    base = config.algo.resolved_base(config.task.action_space)
    allowed = DISCRETE_BASES if config.task.action_space == "discrete" else CONTINUOUS_BASES
    _require(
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
    cs.store(group="schema", name="bitflip", node=BitFlipTaskConfig)
    cs.store(group="schema", name="snake", node=SnakeTaskConfig)
