"""The learners' schema: an off-policy base fed by a replay scheme, and BER's own keys."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

from omegaconf import MISSING

from ber_torchrl.config.checks import require, require_one_of, require_probability
from ber_torchrl.config.learners import DDPGConfig, DQNConfig, PPOConfig, SACConfig, TD3Config
from ber_torchrl.envs.snake_task import BACK_STEPS
from ber_torchrl.replay.schedules import SCHEDULES

DISCRETE_BASES = ("dqn",)
CONTINUOUS_BASES = ("ddpg", "td3", "sac", "ppo")
#: The replays of ``conf/algo/*.yaml`` (``algo.replay._target_``): ``ber_torchrl.build_replays``.
UNIFORM = "ber_torchrl.build_replays.uniform"
#: PPO's batch, the one replay that goes with PPO, and PPO with it.
ON_POLICY = "ber_torchrl.build_replays.on_policy"
HER_STRATEGIES = ("future", "final", "episode", "random")  # TorchRL's HERReplayBuffer
SCHEDULE_COUNTS = ("episodes", "epochs")
#: Which rows a backward trial steps (``algorithm.epoch_trials``): those P_b drew, or the batch.
BACKWARD_ROWS = ("drawn", "all")
#: The goal a twin is given (``transforms.back_step.BackStep``): its segment's start s_0 (the
#: paper's rule), an achieved goal later along its reversed episode (HER's ``future``), or
#: ``future`` for a share ``algo.ber.future_share`` of the twins and s_0 for the rest.
TWIN_GOALS = ("start", "future", "mix")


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
        require(self.rate >= 0, "algo.ber.schedule.rate", f"must be >= 0, got {self.rate}")


@dataclass
class BERConfig:
    """Back-stepping Experience Replay (paper Algorithm 1)."""

    schedule: ScheduleConfig = field(default_factory=ScheduleConfig)
    backward_trials: bool = True  # run backward trials (Algorithm 1, line 19) w.p. P_b
    p_trial: float | None = None  # P_b; None: P_b = P_{t,b}, as in the paper
    backward_draws: bool = True  # draw from R_b w.p. P_{t,b}; false: never (P_b keeps schedule)
    # P_{t,b} = 0 from the epoch after the moving success (a full window of the last 50
    # episodes) first reaches this level: the distillation of Sec. II-B done at once, not by
    # decay; null: never (the paper). Backward trials keep P_b's schedule (see distil_trials).
    distil_at: float | None = None
    # with distil_at: backward trials end there too (P_b = 0), and the learner goes on as its
    # plain off-policy base (algo=ber_handoff); false: P_b keeps its schedule
    distil_trials: bool = False
    cut_at_goal: bool = True  # end each reversed episode at its first twin reaching the goal
    # K_max: each new twin is re-stepped (in an env of its own) and kept in R_b only if its K
    # of Eq. 2 in goal space is at most this (no K: kept), as TR-DRL's dynamics-consistency
    # filter; the env must have a re-step (envs.protocols.Restep). null: every twin (the paper)
    twin_filter: float | None = None
    # the rows a backward trial steps: drawn (the others cost nothing) | all (the batch, the
    # others masked out: what runs saved before the key did, so that they replay exactly)
    backward_rows: str = "drawn"
    back_step: str | None = None  # moved to task.back_step (the snake's f); still sets it
    # see both states of every twin running backwards (env.time_reversed: velocities negated;
    # f reads them so); false: the twins keep the forward velocities (the paper's construction)
    time_reversal: bool = False
    twin_goal: str = "start"  # start (s_0, the paper's) | future (HER's, on R_b) | mix
    future_share: float = 0.5  # with twin_goal=mix: the share of twins given a future goal

    def future_goal_share(self) -> float:
        """The share of twins that ``twin_goal`` gives a future goal."""
        return {"start": 0.0, "future": 1.0, "mix": self.future_share}[self.twin_goal]

    def __post_init__(self) -> None:
        for key, value, allowed in (
            ("schedule.name", self.schedule.name, tuple(SCHEDULES)),
            ("schedule.count", self.schedule.count, SCHEDULE_COUNTS),
            ("back_step", self.back_step, (None, *BACK_STEPS)),
            ("backward_rows", self.backward_rows, BACKWARD_ROWS),
            ("twin_goal", self.twin_goal, TWIN_GOALS),
        ):
            require_one_of(value, allowed, f"algo.ber.{key}")
        require_probability(self.p_trial, "algo.ber.p_trial")
        require_probability(self.future_share, "algo.ber.future_share")
        require_probability(self.distil_at, "algo.ber.distil_at")
        require(
            not self.distil_trials or self.distil_at is not None,
            "algo.ber.distil_trials",
            "needs algo.ber.distil_at, the level at which the trials end",
        )
        require(
            self.twin_filter is None or self.twin_filter > 0,
            "algo.ber.twin_filter",
            f"must be > 0 (K_max of Eq. 2) or null, got {self.twin_filter}",
        )
        require_probability(self.schedule.p0, "algo.ber.schedule.p0")
        require_probability(self.schedule.p_end, "algo.ber.schedule.p_end")
        if self.schedule.horizon is not None:
            require(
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
        require_probability(self.ratio, "algo.her.ratio")
        require_one_of(self.strategy, HER_STRATEGIES, "algo.her.strategy")


@dataclass
class AlgoConfig:
    """An off-policy learner (``base``) fed by a replay scheme (``replay``)."""

    name: str = MISSING
    base: str = "auto"  # dqn | ddpg | td3 | sac | ppo; auto: dqn on discrete, else ddpg
    # the replay scheme: ``_target_``, its builder's path (``ber_torchrl.build_replays``: uniform,
    # her, ber, on_policy, the one for ppo), and its own keyword arguments
    replay: dict[str, Any] = field(default_factory=lambda: {"_target_": UNIFORM})
    gamma: float = 0.98
    lr: float = 1e-3
    hidden_sizes: list[int] = field(default_factory=lambda: [256])
    batch_size: int = 128
    updates_per_epoch: int = 16  # N of Algorithm 1
    buffer_size: int = 1_000_000
    tau: float = 0.05  # Polyak step of the target networks
    warmup_epochs: int = 1  # epochs of data before the first update (PPO: all in its first batch)
    compile: bool = False  # torch.compile the loss forward (pays off after ~10^4 updates)
    fast: bool = True  # TorchRL's internals (_torchrl_internals); false: its public path
    # each learner's own settings; ``base`` picks the one that runs
    dqn: DQNConfig = field(default_factory=DQNConfig)
    ddpg: DDPGConfig = field(default_factory=DDPGConfig)
    td3: TD3Config = field(default_factory=TD3Config)
    sac: SACConfig = field(default_factory=SACConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    # a learner of one's own (docs/own_learner.md): ``_target_``, its factory's path, and its
    # keyword arguments; when set it runs, whatever ``base`` says
    learner: dict[str, Any] = field(default_factory=dict)
    her: HERConfig = field(default_factory=HERConfig)
    ber: BERConfig = field(default_factory=BERConfig)

    def __post_init__(self) -> None:
        bases = ("auto", *DISCRETE_BASES, *CONTINUOUS_BASES)
        require(self.base in bases, "algo.base", f"must be one of {bases}, got {self.base!r}")
        require(0.0 < self.gamma <= 1.0, "algo.gamma", f"must be in (0, 1], got {self.gamma}")
        require(self.lr > 0, "algo.lr", f"must be > 0, got {self.lr}")
        require(self.batch_size >= 1, "algo.batch_size", f"must be >= 1, got {self.batch_size}")
        require(
            self.buffer_size >= self.batch_size,
            "algo.buffer_size",
            f"must hold a batch (>= algo.batch_size = {self.batch_size}), got {self.buffer_size}",
        )
        require(self.updates_per_epoch >= 0, "algo.updates_per_epoch", "must be >= 0")
        require(0.0 < self.tau <= 1.0, "algo.tau", f"must be in (0, 1], got {self.tau}")
        require(
            len(self.hidden_sizes) >= 1 and all(h >= 1 for h in self.hidden_sizes),
            "algo.hidden_sizes",
            f"must be one or more layer widths >= 1, got {self.hidden_sizes}",
        )
        require(self.warmup_epochs >= 0, "algo.warmup_epochs", "must be >= 0")
        for key, node in (("algo.replay", self.replay), ("algo.learner", self.learner)):
            target = node.get("_target_")
            require(
                isinstance(target, str) or (key == "algo.learner" and not node),
                f"{key}._target_",
                f"must be a dotted path such as mypkg.make_it, got {target!r}",
            )
        require(
            (self.base == "ppo") == (self.replay["_target_"] == ON_POLICY),
            "algo.replay",
            f"{ON_POLICY} goes with algo.base=ppo, and ppo with it",
        )
        require(
            not self.learner or self.base == "auto",
            "algo.base",
            "set with algo.learner, which names the learner itself; leave algo.base auto",
        )

    def resolved_base(self, action_space: str) -> str:
        if self.base != "auto":
            return self.base
        return "dqn" if action_space == "discrete" else "ddpg"

    def learner_settings(self, action_space: str) -> dict[str, Any]:
        """The learner that runs, as ``_target_`` and its own keyword arguments: ``learner``
        where it names one, else the settings of ``base`` (resolved by ``action_space``)."""
        if self.learner:
            return dict(self.learner)
        return asdict(getattr(self, self.resolved_base(action_space)))
