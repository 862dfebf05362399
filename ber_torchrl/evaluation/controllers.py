"""What Table I tests: the trained controllers of finished runs, and the planner beside them.

Both are a :class:`Controller`: the protocol runs ``policy_for(env)`` in a test env of the
controller's ``config`` (``protocol.evaluate_controller``), and the tables print what it says
of itself, so nothing downstream asks which kind a column is. The planner has no run behind
it: no seed and no epochs ("" in the tables, and in the statistics' pairing).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import torch
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import EnvBase

from ber_torchrl.build import env_from_config, learner_from_config
from ber_torchrl.checkpoint import CHECKPOINT_NAME, POLICY_NAME
from ber_torchrl.config import Config
from ber_torchrl.evaluation.runs import RunError, check_run_dir, load_config
from ber_torchrl.evaluation.snake_planner import LEVELS, GreedyPlanner, action_grid
from ber_torchrl.learners import Learner

#: The planner's name in the tables, as an algorithm and as a run.
PLANNER = "planner"


class Controller(Protocol):
    """A column of Table I."""

    @property
    def name(self) -> str:
        """Which one it is (the ``run`` column): a run directory, or the planner's name."""

    @property
    def config(self) -> Config:
        """The run's config: the robot and task of the test episodes."""

    @property
    def algo(self) -> str: ...

    @property
    def seed(self) -> int | str:
        """The training seed; "" where nothing was trained."""

    @property
    def epochs(self) -> int | str:
        """The training epochs; "" where nothing was trained."""

    def policy_for(self, env: EnvBase) -> TensorDictModuleBase:
        """The policy that acts in the test env ``env``."""

    def note(self, seconds_per_episode: float) -> str:
        """What Table I's preamble says of this column ("" for nothing)."""


@dataclass
class TrainedController:
    """A trained controller: its run directory, typed config, a one-env copy of its env (for
    keys and parameters) and learner (weights loaded)."""

    path: Path
    config: Config
    env: EnvBase
    learner: Learner

    @property
    def name(self) -> str:
        return str(self.path)

    @property
    def algo(self) -> str:
        return self.config.algo.name

    @property
    def seed(self) -> int:
        return self.config.seed

    @property
    def epochs(self) -> int:
        return self.config.epochs

    def policy_for(self, env: EnvBase) -> TensorDictModuleBase:
        return self.learner.policy

    def note(self, seconds_per_episode: float) -> str:
        return ""


@dataclass
class PlannerController:
    """The ceiling of the task: :class:`GreedyPlanner` on the robot and task of ``config``,
    with the test env it acts in as its model."""

    config: Config
    name: str = field(default=PLANNER, init=False)
    algo: str = field(default=PLANNER, init=False)
    seed: str = field(default="", init=False)
    epochs: str = field(default="", init=False)

    def policy_for(self, env: EnvBase) -> TensorDictModuleBase:
        return GreedyPlanner(env)

    def note(self, seconds_per_episode: float) -> str:
        return (
            f"`{PLANNER}`: the ceiling, a greedy one-period search over "
            f"{len(action_grid(LEVELS))} actions through the simulator "
            f"({seconds_per_episode:.2f} s per episode, batched over the targets).\n\n"
        )


def load_controller(
    run_dir: Path, weights: Path | None = None, *, snake_only: bool = True
) -> TrainedController:
    """Rebuild a finished run's learner with the networks of ``weights`` (a checkpoint or
    snapshot) or, by default, its final policy: ``policy.pt`` where the run was archived,
    else the networks of ``checkpoint.pt``. With ``snake_only``, a run of another task is
    refused."""
    run_dir = Path(run_dir)
    check_run_dir(run_dir)
    config = load_config(run_dir, snake_only)
    env = env_from_config(config.task, 1, seed=config.seed, device=config.device, evaluation=True)
    learner = learner_from_config(env, config.algo, config.span)
    controller = TrainedController(run_dir, config, env, learner)
    if weights is not None:
        load_weights(controller, weights)
    elif (run_dir / POLICY_NAME).is_file():
        path = run_dir / POLICY_NAME
        state = _read(path, weights_only=True, map_location=config.device)
        _fit(path, lambda: controller.learner.policy.load_state_dict(state))
    else:
        load_weights(controller, run_dir / CHECKPOINT_NAME)
    return controller


def load_weights(controller: TrainedController, path: Path) -> None:
    """Load the networks of a checkpoint or snapshot (its ``"loss"`` state) into ``controller``."""
    state = _read(path, weights_only=False, map_location=controller.config.device)
    _fit(path, lambda: controller.learner.loss.load_state_dict(state["loss"]))


def _read(path: Path, **options) -> object:
    """``torch.load``; a one-line RunError for a file cut short or not torch's at all."""
    try:
        return torch.load(path, **options)
    except Exception as error:  # torch's reader raises any kind for a damaged file
        raise RunError(f"{path}: unreadable ({type(error).__name__}); it is damaged") from None


def _fit(path: Path, load: Callable[[], object]) -> None:
    """Load the read networks; a one-line RunError where they are not this run's."""
    try:
        load()
    except (KeyError, TypeError, RuntimeError) as error:
        reason = (str(error).strip().splitlines() or [type(error).__name__])[0][:200]
        raise RunError(f"{path}: its networks do not fit the run ({reason})") from None
