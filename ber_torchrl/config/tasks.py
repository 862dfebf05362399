"""The tasks' schemas: any env (``TaskConfig``), the bit flip (paper Sec. II-C) and the soft
snake (Sec. III).

A task names its env by ``task.env._target_``, which Hydra instantiates with plain arguments
(``build.env_from_config``; ``envs.protocols`` says with which). The snake's keys mirror the
env's and the robot's own defaults (``envs.snake_task``, ``envs.physics.params``), which are
read from there, torch-free.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

from omegaconf import MISSING, DictConfig, OmegaConf
from omegaconf.errors import ConfigKeyError, OmegaConfBaseException

from ber_torchrl.config.checks import ConfigError, require, require_one_of
from ber_torchrl.envs.physics.params import (
    DEFAULT_WIRING,
    MAX_DT,
    SIMULATORS,
    TOP_SPEED,
    WIRINGS,
    PneumaticParams,
    wiring_error,
)
from ber_torchrl.envs.snake_task import BACK_STEPS
from ber_torchrl.envs.snake_task import TASK_DEFAULTS as SNAKE
from ber_torchrl.envs.snake_task import TASKS as SNAKE_TASKS

BITFLIP_ENV = "ber_torchrl.envs.bitflip.BitFlipEnv"
SNAKE_ENV = "ber_torchrl.envs.snake.SoftSnakeEnv"


@dataclass
class TaskConfig:
    """What every task has, and all that a task of a user's own needs (docs/own_env.md):
    ``env``, its env's ``_target_`` (a class path) and plain arguments; ``action_space``,
    which tells the learners that fit it."""

    name: str = MISSING
    action_space: str = MISSING  # discrete | continuous
    num_envs: int = 1  # episodes collected side by side in one epoch
    env: dict[str, Any] = field(default_factory=dict)  # _target_: mypkg.MyEnv, and its arguments
    schema: str = "task"  # this schema's name in TASK_SCHEMAS, which reads a saved config back

    def __post_init__(self) -> None:
        require(self.num_envs >= 1, "task.num_envs", f"must be >= 1, got {self.num_envs}")
        require_one_of(self.action_space, ("discrete", "continuous"), "task.action_space")
        target = self.env.get("_target_")
        require(
            target is None or isinstance(target, str),
            "task.env._target_",
            f"must be a class path such as mypkg.MyEnv, got {target!r}",
        )
        own = next((name for name, schema in TASK_SCHEMAS.items() if schema is type(self)), None)
        if own is not None:
            require(self.schema == own, "task.schema", f"is {own!r} here, got {self.schema!r}")

    def env_arguments(self) -> dict[str, Any]:
        """What ``hydra.utils.instantiate`` builds the env from: ``env``, and the task's own
        keys for it where a typed task has some."""
        return dict(self.env)


@dataclass
class BitFlipTaskConfig(TaskConfig):
    """The n-bit flipping game (paper Sec. II-C)."""

    name: str = "bitflip"
    action_space: str = "discrete"
    n_bits: int = 8
    max_steps: int | None = None  # None: n_bits steps, as in the HER paper
    env: dict[str, Any] = field(default_factory=lambda: {"_target_": BITFLIP_ENV})
    schema: str = "bitflip"

    def __post_init__(self) -> None:
        super().__post_init__()
        require(self.n_bits >= 1, "task.n_bits", f"must be >= 1, got {self.n_bits}")
        if self.max_steps is not None:
            require(self.max_steps >= 1, "task.max_steps", f"must be >= 1, got {self.max_steps}")

    def env_arguments(self) -> dict[str, Any]:
        return {**super().env_arguments(), "n_bits": self.n_bits, "max_steps": self.max_steps}


@dataclass
class RobotConfig:
    """The pneumatic soft snake robot (paper Sec. III-C): a mirror of the physics' own
    :class:`~ber_torchrl.envs.physics.params.PneumaticParams`, whose defaults it reads, with
    the wiring chosen by name from ``wirings`` (``params.WIRINGS`` by default: (left path,
    right path) per section from the tail, paths 1-4 of Eq. 9).
    """

    wiring: str = DEFAULT_WIRING
    wirings: dict[str, list[list[int]]] = field(
        default_factory=lambda: {name: [list(row) for row in t] for name, t in WIRINGS.items()}
    )
    p_m: float = PneumaticParams.p_m  # amplitude of the path pressures (kPa), Eq. 9
    b_m: float = PneumaticParams.b_m  # largest bias (kPa), Eq. 10
    k_b: float = PneumaticParams.k_b  # bending per pressure difference (1/(kPa·m)), Eq. 6
    period: float = PneumaticParams.period  # actuation period T (s)
    length: float = PneumaticParams.length  # body length L (m)
    density: float = PneumaticParams.density  # linear density ρ (kg/m)
    mu_f: float = PneumaticParams.mu_f  # forward Coulomb coefficient, Eq. 7
    mu_b: float = PneumaticParams.mu_b  # backward
    mu_t: float = PneumaticParams.mu_t  # transverse
    v_reg: float = PneumaticParams.v_reg  # friction regularisation speed (m/s)
    segments_per_section: int = PneumaticParams.segments_per_section  # chain segments per section

    def __post_init__(self) -> None:
        positive = ("p_m", "b_m", "k_b", "period", "length", "density", "mu_f", "mu_b", "mu_t")
        for name in (*positive, "v_reg", "segments_per_section"):
            value = getattr(self, name)
            require(value > 0, f"task.robot.{name}", f"must be > 0, got {value}")
        require_one_of(self.wiring, tuple(sorted(self.wirings)), "task.robot.wiring")
        for name, table in self.wirings.items():
            error = wiring_error(table)
            require(error is None, f"task.robot.wirings.{name}", str(error))

    def wiring_table(self) -> tuple[tuple[int, int], ...]:
        """The chosen wiring as (left path, right path) per section."""
        return tuple((left, right) for left, right in self.wirings[self.wiring])

    def env_arguments(self) -> dict[str, Any]:
        """The robot as plain values (``PneumaticParams.from_values``), the wiring a table."""
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        del values["wirings"]
        return {**values, "wiring": [list(row) for row in self.wiring_table()]}


@dataclass
class SnakeTaskConfig(TaskConfig):
    """The soft snake robot reaching a target (paper Sec. III); ``name`` is the task.

    A mirror of the env's own defaults (``envs.snake_task.TASK_DEFAULTS``), which it reads.
    """

    name: str = SNAKE.name  # fixed_target | random_target
    action_space: str = "continuous"
    target: list[float] = field(default_factory=lambda: list(SNAKE.target))  # fixed_target's
    max_steps: int = SNAKE.max_steps  # periods (1 s each) before truncation
    dt: float = SNAKE.dt  # the simulator's RK4 step (s), from the convergence study
    physics: str = SNAKE.physics  # fused (numba kernel) | reference (torch, checked per period)
    w_1: float = SNAKE.w_1  # weight of the distance ratio ΔL/ΔL_0, Eq. 13
    w_2: float = SNAKE.w_2  # weight of the heading error 2Δθ_r/π, Eq. 13
    success_reward: float = SNAKE.success_reward  # R_g, Eq. 13
    success_radius: float = SNAKE.success_radius  # ε (m): the goal is reached within it
    back_step: str = SNAKE.back_step  # f: paper (b_{a,1}, b_{a,2}, −c) | exact (b_{t−1}, −c)
    robot: RobotConfig = field(default_factory=RobotConfig)
    env: dict[str, Any] = field(default_factory=lambda: {"_target_": SNAKE_ENV})
    schema: str = "snake"

    def __post_init__(self) -> None:
        super().__post_init__()
        require_one_of(self.name, SNAKE_TASKS, "task.name")
        require(self.max_steps >= 1, "task.max_steps", f"must be >= 1, got {self.max_steps}")
        require(self.dt > 0, "task.dt", f"must be > 0, got {self.dt}")
        require_one_of(self.physics, SIMULATORS, "task.physics")
        require_one_of(self.back_step, BACK_STEPS, "task.back_step")
        period = self.robot.period
        steps = round(period / self.dt)
        require(
            steps >= 1 and abs(steps * self.dt - period) < 1e-9,
            "task.dt",
            f"must divide the {period:g} s actuation period (e.g. 0.04), got {self.dt}",
        )
        require(
            self.dt <= MAX_DT,
            "task.dt",
            f"must be <= {MAX_DT} s, where RK4 stays stable, got {self.dt}",
        )
        require(
            len(self.target) == 2 and all(math.isfinite(v) for v in self.target),
            "task.target",
            f"must be finite [x, y] in metres, got {self.target}",
        )
        require(
            self.name == "fixed_target" or self.target == list(SNAKE.target),
            "task.target",
            "only task=fixed_target has a fixed target; random_target draws its own",
        )
        require(self.w_1 <= 0, "task.w_1", f"must be <= 0 (a cost), got {self.w_1}")
        require(self.w_2 <= 0, "task.w_2", f"must be <= 0 (a cost), got {self.w_2}")
        require(self.success_reward >= 0, "task.success_reward", "must be >= 0")
        require(
            self.success_radius > 0,
            "task.success_radius",
            f"must be > 0, got {self.success_radius}",
        )
        if self.name == "fixed_target":
            self._check_target_reachable()

    def env_arguments(self) -> dict[str, Any]:
        own = ("target", "max_steps", "dt", "physics", "w_1", "w_2", "success_reward")
        own += ("success_radius", "back_step")
        return {
            **super().env_arguments(),
            "task": self.name,
            **{key: getattr(self, key) for key in own},
            "params": self.robot.env_arguments(),
        }

    def _check_target_reachable(self) -> None:
        """The fixed target lies beyond the goal radius and within an episode's crawl."""
        distance = math.hypot(*self.target)
        reach = TOP_SPEED * self.max_steps * self.robot.period
        require(
            distance <= reach,
            "task.target",
            f"{self.target} is {distance:.3g} m from the start, beyond the {reach:.3g} m the robot "
            f"crawls in an episode (task.max_steps={self.max_steps} periods of "
            f"{self.robot.period:g} s at its top speed of {1000 * TOP_SPEED:g} mm/s)",
        )
        require(
            distance > self.success_radius,
            "task.target",
            f"{self.target} is within the goal radius task.success_radius={self.success_radius} m "
            "of the start (the origin): every episode would succeed at its first step",
        )


#: The task schemas by name: ``conf/task/*.yaml`` build on ``/schema/<name>``, and a task's
#: ``schema`` key names its own, so that a saved config.yaml reads back typed.
TASK_SCHEMAS: dict[str, type[TaskConfig]] = {
    "task": TaskConfig,
    "bitflip": BitFlipTaskConfig,
    "snake": SnakeTaskConfig,
}


def typed_task(task: DictConfig) -> DictConfig:
    """``task`` typed by the schema its ``schema`` key names (``task`` by default), so that a
    task yaml of a user's own needs no defaults list; a typed one is returned as it is."""
    kind = OmegaConf.get_type(task)
    if isinstance(kind, type) and issubclass(kind, TaskConfig):
        return task
    name = task.get("schema", "task")
    require_one_of(name, tuple(TASK_SCHEMAS), "task.schema")
    try:
        return OmegaConf.merge(OmegaConf.structured(TASK_SCHEMAS[name]), task)
    except ConfigKeyError as error:
        raise ConfigError(f"task.{error.full_key}: not a config key") from None
    except OmegaConfBaseException as error:
        raise ConfigError(f"task.{error.full_key}: {str(error).splitlines()[0]}") from None
