"""The training loop of Algorithm 1, for any off-policy learner and replay scheme.

One epoch = one forward trial per env of the batch (then a backward trial after those the
replay asks for: BER's P_b draws; ``trials.epoch_trials``), then N optimisation steps on
minibatches from the replay. The loop speaks only the replay protocol (``replay.base``).
The paper's epoch is one episode: ``episodes`` counts them, B = ``task.num_envs`` per epoch
here. Every ``checkpoint_every`` epochs, and when asked to stop (SIGINT, SIGTERM), the run
is checkpointed at an epoch boundary; ``resume`` continues it from there.
"""

from __future__ import annotations

import signal
import time
from collections.abc import Iterator
from contextlib import contextmanager
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import OmegaConf
from tensordict import TensorDictBase
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from ber_torchrl.checkpoint import (
    LoopState,
    read_checkpoint,
    restore_checkpoint,
    save_checkpoint,
    save_snapshot,
)
from ber_torchrl.config import Config
from ber_torchrl.envs.factory import make_env
from ber_torchrl.learners import Learner, make_learner
from ber_torchrl.replay.base import Replay
from ber_torchrl.replay.factory import make_replay
from ber_torchrl.runlog import RunLogger
from ber_torchrl.runlog.window import window_epochs
from ber_torchrl.trials import MASK_KEY, epoch_trials, run_trial, trial_stats


class NumericsError(RuntimeError):
    """A NaN or inf in the run; the message names the epoch and the quantity."""


def seed_everything(seed: int) -> None:
    """Seed torch's global generator (exploration, minibatch sampling) and NumPy's."""
    torch.manual_seed(seed)
    np.random.seed(seed)


def greedy_test(config: Config, learner: Learner, episodes: int) -> dict[str, float]:
    """Greedy test trials on fresh starts and goals (a seed stream apart from training)."""
    env = make_env(
        config.task, episodes, seed=config.seed + 1_000_003, device=config.device, evaluation=True
    )
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        stats = trial_stats(run_trial(env, learner.policy), env)
    return {f"eval_{key}": value.float().mean().item() for key, value in stats.items()}


def _check_finite(epoch: int, trajectory: TensorDictBase, env) -> None:
    mask = trajectory[MASK_KEY]
    for key in (env.observation_key, "action", ("next", env.observation_key), ("next", "reward")):
        if not torch.isfinite(trajectory[key][mask].float()).all():
            raise NumericsError(f"epoch {epoch}: non-finite {key} in a trial")


def _optimise(
    epoch: int, learner: Learner, replay: Replay, warmup_epochs: int, updates_per_epoch: int
) -> dict[str, float]:
    """N optimisation steps (none during warm-up; the replay may set N); each loss term's mean."""
    losses: dict[str, list[torch.Tensor]] = {key: [] for key in learner.loss_keys}
    if epoch >= warmup_epochs:
        for _ in range(replay.updates(updates_per_epoch)):
            for key, value in learner.update(replay.sample()).items():
                losses[key].append(value)
    means = {k: torch.stack(v).mean().item() if v else float("nan") for k, v in losses.items()}
    for key, value in means.items():
        if not np.isfinite(value) and losses[key]:
            raise NumericsError(f"epoch {epoch}: non-finite {key}")
    return means


def run_epoch(
    epoch: int,
    env: EnvBase,
    learner: Learner,
    replay: Replay,
    warmup_epochs: int,
    updates_per_epoch: int,
) -> tuple[TensorDictBase, dict[str, float], dict[str, float]]:
    """Epoch ``epoch`` (from 0) of Algorithm 1: the schedules (the replay's and the env's
    curriculum, counted from 1), the trials, the updates. Returns the forward trial, the
    trials' figures and the mean of each loss term."""
    replay.set_epoch(epoch + 1)
    env.set_epoch(epoch + 1)
    check = partial(_check_finite, epoch, env=env)
    trajectory, figures = epoch_trials(env, learner.explore_policy, replay, check)
    losses = _optimise(epoch, learner, replay, warmup_epochs, updates_per_epoch)
    learner.end_epoch()
    return trajectory, figures, losses


@contextmanager
def _stop_requests() -> Iterator[list[int]]:
    """SIGINT/SIGTERM ask the loop to stop at the next epoch boundary (checkpointed)."""
    requested: list[int] = []
    previous = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        for sig in previous:
            signal.signal(sig, lambda number, frame: requested.append(number))
    except ValueError:  # not the main thread: leave the handlers alone
        previous = {}
    try:
        yield requested
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def train(
    config: Config,
    run_dir: Path,
    run_name: str = "run",
    resume: bool = False,
    bar: bool | None = None,
) -> dict[str, Any]:
    """Train as ``config`` says, writing metrics, recording and summary into ``run_dir``.

    With ``resume``, continue from ``run_dir``'s checkpoint (checked against ``config``
    before anything is written). Progress shows as a bar at a terminal, else as a line every
    ``config.progress_seconds`` (``bar=False``: lines always, as in a sweep). Returns the
    summary, or ``{"stopped_at_epoch": i, "signal": number}`` when a stop was requested.
    """
    torch.set_num_threads(config.threads)
    seed_everything(config.seed)
    env = make_env(
        config.task, config.task.num_envs, config.seed, config.device, epochs=config.epochs
    )
    learner = make_learner(env, config.algo, config.epochs)
    replay = make_replay(env, config.algo, config.seed, learner.advantage)
    loop = LoopState()
    if resume:
        loop = restore_checkpoint(read_checkpoint(run_dir, config), learner, replay, env)
    Path(run_dir).mkdir(parents=True, exist_ok=True)
    (Path(run_dir) / "config.yaml").write_text(OmegaConf.to_yaml(OmegaConf.structured(config)))
    logger = RunLogger(
        run_dir,
        config.epochs,
        run_name,
        rerun_enabled=config.rerun.enabled,
        show_progress=bar,
        start_epoch=loop.epoch,
        progress_seconds=config.progress_seconds,
    )

    window = window_epochs(config.task.num_envs)
    started = time.perf_counter() - loop.wall_s
    checkpointed = time.monotonic()
    with _stop_requests() as stop:
        for epoch in range(loop.epoch, config.epochs):
            if epoch in config.snapshot_epochs:
                save_snapshot(run_dir, epoch, learner)
            algo = config.algo
            trajectory, figures, losses = run_epoch(
                epoch, env, learner, replay, algo.warmup_epochs, algo.updates_per_epoch
            )

            loop.env_steps += figures.pop("env_steps")
            loop.successes = (loop.successes + [figures["success"]])[-window:]
            success_mean = float(np.mean(loop.successes))
            if loop.epochs_to_90 is None and len(loop.successes) == window and success_mean >= 0.9:
                loop.epochs_to_90, loop.env_steps_to_90 = epoch, loop.env_steps
            loop.epoch, loop.wall_s = epoch + 1, time.perf_counter() - started
            logger.log_epoch(
                {
                    "epoch": epoch,
                    "episodes": _episodes(epoch, config.task.num_envs),
                    "env_steps": loop.env_steps,
                    "return": figures.pop("return"),
                    "success": figures.pop("success"),
                    "success_mean50": success_mean,
                    "wall_s": loop.wall_s,
                    **losses,
                    **figures,
                }
            )
            if epoch % config.rerun.episode_every == 0 or epoch == config.epochs - 1:
                log_episode(logger, epoch, trajectory, env)
            due = time.monotonic() - checkpointed >= 60 * config.checkpoint_minutes
            if stop or due or loop.epoch % config.checkpoint_every == 0:
                save_checkpoint(run_dir, config, loop, learner, replay, env)
                checkpointed = time.monotonic()
            if stop:
                logger.close()
                return {"stopped_at_epoch": loop.epoch, "signal": stop[0]}

    save_checkpoint(run_dir, config, loop, learner, replay, env)
    summary = {
        "epochs": loop.epoch,
        "env_steps": loop.env_steps,
        "wall_s": loop.wall_s,
        "final_success_mean50": float(np.mean(loop.successes)),
        "epochs_to_90": loop.epochs_to_90,
        "episodes_to_90": _episodes(loop.epochs_to_90, config.task.num_envs),
        "env_steps_to_90": loop.env_steps_to_90,
        **(greedy_test(config, learner, config.eval_episodes) if config.eval_episodes else {}),
    }
    logger.close(summary)
    return summary


def _episodes(epoch: int | None, num_envs: int) -> int | None:
    """The forward episodes run by the end of epoch ``epoch`` (counted from 0)."""
    return None if epoch is None else (epoch + 1) * num_envs


def log_episode(logger: RunLogger, epoch: int, trajectory: TensorDictBase, env) -> None:
    """The first env's episode: its states as a (time × state) tensor and its goal; for an
    env with a body (the snake), the COM path, the target and the body shape at each step."""
    row = trajectory[(0,) * (trajectory.ndim - 1)]
    row = row[row[MASK_KEY]]
    states = torch.cat([row[env.state_key][:1], row["next", env.state_key]])
    logger.log_tensor(epoch, "episode/states", states.cpu().numpy())
    logger.log_tensor(epoch, "episode/goal", row[env.goal_key][:1].cpu().numpy())
    bodies = env.body_polyline(row["next"])
    if bodies is not None:
        path = torch.cat([row[env.achieved_goal_key][:1], row["next", env.achieved_goal_key]])
        logger.log_lines(epoch, "episode/com_path", [path.cpu().numpy()])
        logger.log_points(epoch, "episode/target", row[env.goal_key][:1].cpu().numpy())
        logger.log_lines(epoch, "episode/body", list(bodies.cpu().numpy()))
