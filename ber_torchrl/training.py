"""The training loop of Algorithm 1, for any off-policy learner and replay scheme.

One epoch = one forward trial per env of the batch (then, for BER, a backward trial with
probability P_b), then N optimisation steps on minibatches from the replay.
"""

from __future__ import annotations

import time
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from ber_torchrl.config import Config
from ber_torchrl.learners import make_learner
from ber_torchrl.logging import RunLogger
from ber_torchrl.replay.ber_replay import BERReplayBuffer
from ber_torchrl.replay.factory import make_replay
from ber_torchrl.tasks import make_env
from ber_torchrl.trials import MASK_KEY, run_trial, trial_stats

WINDOW = 50  # epochs in the moving window of the paper's learning curves


def seed_everything(seed: int) -> None:
    """Seed torch's global generator (exploration, minibatch sampling) and NumPy's."""
    torch.manual_seed(seed)
    np.random.seed(seed)


def evaluate(config: Config, learner, episodes: int) -> dict[str, float]:
    """Greedy test trials on fresh starts and goals (a seed stream apart from training)."""
    env = make_env(config.task, episodes, seed=config.seed + 1_000_003, device=config.device)
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        stats = trial_stats(run_trial(env, learner.policy))
    return {f"eval_{key}": value.float().mean().item() for key, value in stats.items()}


def train(config: Config, run_dir: Path, run_name: str = "run") -> dict[str, Any]:
    """Train as ``config`` says, writing metrics, recording and summary into ``run_dir``."""
    torch.set_num_threads(config.threads)
    seed_everything(config.seed)
    env = make_env(config.task, config.task.num_envs, seed=config.seed, device=config.device)
    learner = make_learner(env, config.algo, config.task.action_space, config.epochs)
    replay = make_replay(env, config.algo, config.task.name, config.seed)
    ber = isinstance(replay, BERReplayBuffer)
    logger = RunLogger(run_dir, config.epochs, run_name, rerun_enabled=config.rerun.enabled)

    successes: deque[float] = deque(maxlen=WINDOW)
    env_steps, epochs_to_90, start = 0, None, time.perf_counter()
    for epoch in range(config.epochs):
        if ber:
            replay.set_epoch(epoch)
        with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
            trajectory = run_trial(env, learner.explore_policy)
            replay.extend(trajectory)
            stats = trial_stats(trajectory)
            env_steps += int(stats["length"].sum())
            backward_success = float("nan")
            if ber and replay.runs_backward_trial():
                # Algorithm 1, line 19: a trial from the goal back to the start.
                swapped = env.backward_start(trajectory[..., 0])
                backward = run_trial(env, learner.explore_policy, swapped)
                replay.extend(backward)
                backward_stats = trial_stats(backward)
                env_steps += int(backward_stats["length"].sum())
                backward_success = backward_stats["success"].mean().item()

        losses: dict[str, list[torch.Tensor]] = {key: [] for key in learner.loss_keys}
        if epoch >= config.algo.warmup_epochs:
            for _ in range(config.algo.updates_per_epoch):
                for key, value in learner.update(replay.sample()).items():
                    losses[key].append(value)
        learner.end_epoch()

        success = stats["success"].mean().item()
        successes.append(success)
        success_mean = float(np.mean(successes))
        if epochs_to_90 is None and len(successes) == WINDOW and success_mean >= 0.9:
            epochs_to_90 = epoch
        row = {
            "epoch": epoch,
            "env_steps": env_steps,
            "return": stats["return"].mean().item(),
            "success": success,
            "success_mean50": success_mean,
            "wall_s": time.perf_counter() - start,
            **{key: _mean(values) for key, values in losses.items()},
        }
        if ber:
            row.update(p_backward=replay.p_backward, backward_success=backward_success)
        logger.log_epoch(row)
        if epoch % config.rerun.episode_every == 0 or epoch == config.epochs - 1:
            log_episode(logger, epoch, trajectory, env.state_key)

    summary = {
        "epochs": config.epochs,
        "env_steps": env_steps,
        "wall_s": time.perf_counter() - start,
        "final_success_mean50": float(np.mean(successes)),
        "epochs_to_90": epochs_to_90,
        **(evaluate(config, learner, config.eval_episodes) if config.eval_episodes else {}),
    }
    logger.close(summary)
    return summary


def _mean(values: list[torch.Tensor]) -> float:
    return torch.stack(values).mean().item() if values else float("nan")


def log_episode(logger: RunLogger, epoch: int, trajectory, state_key) -> None:
    """The first env's episode as a (time × state) tensor, start state first."""
    row = trajectory[(0,) * (trajectory.ndim - 1)]
    row = row[row[MASK_KEY]]
    states = torch.cat([row[state_key][:1], row["next", state_key]])
    logger.log_tensor(epoch, "episode/states", states.cpu().numpy())
    logger.log_tensor(epoch, "episode/goal", row["desired_goal"][:1].cpu().numpy())
