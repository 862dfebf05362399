"""The episode a run's recording shows every ``rerun.episode_every`` epochs."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase

from ber_torchrl.envs.protocols import BodyView
from ber_torchrl.replay.transitions import MASK_KEY
from ber_torchrl.runlog.run_logger import RunLogger


def log_episode(logger: RunLogger, epoch: int, trajectory: TensorDictBase, env) -> None:
    """The first env's episode: its states as a (time × state) tensor and its goal; for an
    env with a body (``BodyView``: the snake), the COM path, the target and the body shape
    at each step."""
    row = trajectory[(0,) * (trajectory.ndim - 1)]
    row = row[row[MASK_KEY]]
    states = torch.cat([row[env.state_key][:1], row["next", env.state_key]])
    logger.log_tensor(epoch, "episode/states", states.cpu().numpy())
    logger.log_tensor(epoch, "episode/goal", row[env.goal_key][:1].cpu().numpy())
    if isinstance(env, BodyView):
        bodies = env.body_polyline(row["next"])
        path = torch.cat([row[env.achieved_goal_key][:1], row["next", env.achieved_goal_key]])
        logger.log_lines(epoch, "episode/com_path", [path.cpu().numpy()])
        logger.log_points(epoch, "episode/target", row[env.goal_key][:1].cpu().numpy())
        logger.log_lines(epoch, "episode/body", list(bodies.cpu().numpy()))
