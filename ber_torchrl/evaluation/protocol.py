"""The greedy test: the paper's test protocol (Sec. III-C), and the training loop's own.

Greedy (deterministic) episodes from the paper's start, batched, one per env: to targets
drawn once from the whole half ring, the same for every controller (``evaluate``,
:func:`evaluate_controller`), or to goals the env draws itself (:func:`greedy_test`
at the end of a run). Either way the per-episode figures are ``trials.trial_stats``'s.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from ber_torchrl.build import env_from_config
from ber_torchrl.config import Config, SnakeTaskConfig
from ber_torchrl.trials import run_trial, trial_stats

if TYPE_CHECKING:
    from ber_torchrl.evaluation.controllers import Controller
    from ber_torchrl.learners import Learner


def draw_test_targets(count: int, seed: int) -> torch.Tensor:
    """``count`` targets [count, 2] from the whole half ring, drawn from ``seed``."""
    task = SnakeTaskConfig(name="random_target")
    env = env_from_config(task, count, seed=seed, evaluation=True)
    return env.reset()[env.goal_key]


def make_test_env(config: Config, count: int) -> EnvBase:
    """A test env of ``config``'s task, ``count`` episodes side by side; its seed does not
    matter, the targets are given."""
    return env_from_config(config.task, count, seed=0, device=config.device, evaluation=True)


def greedy_trial(
    env: EnvBase, policy: TensorDictModuleBase, targets: torch.Tensor | None = None
) -> TensorDictBase:
    """One greedy episode per env of the batch (``trials.run_trial``), to ``targets``
    [batch, 2] where given, else to the goals the env draws; the ``[batch, T]`` trajectory."""
    start = None
    if targets is not None:
        start = TensorDict({env.goal_key: targets.to(env.device)}, batch_size=env.batch_size)
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        return run_trial(env, policy, start)


def greedy_figures(
    env: EnvBase, policy: TensorDictModuleBase, targets: torch.Tensor | None = None
) -> dict[str, torch.Tensor]:
    """Per-episode return, success, length and the env's own figures of one greedy trial."""
    return trial_stats(greedy_trial(env, policy, targets), env)


def controller_trial(
    controller: Controller, targets: torch.Tensor
) -> tuple[EnvBase, TensorDictBase]:
    """``controller``'s greedy trial to ``targets`` in a test env of its task: the env and
    the ``[targets, T]`` trajectory."""
    env = make_test_env(controller.config, len(targets))
    return env, greedy_trial(env, controller.policy_for(env), targets)


@dataclass
class Result:
    """A controller's test: its figures per target, and the time it took."""

    controller: Controller
    figures: dict[str, np.ndarray]
    seconds_per_episode: float  # batched over the targets


def evaluate_controller(controller: Controller, targets: torch.Tensor) -> Result:
    """The protocol for one controller: per target the return, success, length, distance,
    deflection and velocity."""
    env = make_test_env(controller.config, len(targets))
    policy = controller.policy_for(env)
    started = time.perf_counter()
    trajectory = greedy_trial(env, policy, targets)
    seconds = (time.perf_counter() - started) / len(targets)
    stats = trial_stats(trajectory, env)
    figures = {key: value.float().cpu().numpy() for key, value in stats.items()}
    return Result(controller, figures, seconds)


#: The test env's seed, apart from training's: the same starts and goals at every test.
_TEST_SEED = 1_000_003


def test_env(config: Config, episodes: int) -> EnvBase:
    """A run's test env: ``episodes`` rows on the test's own seed stream."""
    return env_from_config(
        config.task, episodes, seed=config.seed + _TEST_SEED, device=config.device, evaluation=True
    )


def greedy_test(
    config: Config, learner: Learner, episodes: int, env: EnvBase | None = None
) -> dict[str, float]:
    """Greedy test trials on fresh starts and goals (a seed stream apart from training);
    ``env``: a :func:`test_env` to reuse, its seed set again so that it draws the same ones."""
    if env is None:
        env = test_env(config, episodes)
    else:
        env.set_seed(config.seed + _TEST_SEED)
    stats = greedy_figures(env, learner.policy)
    return {f"eval_{key}": value.float().mean().item() for key, value in stats.items()}
