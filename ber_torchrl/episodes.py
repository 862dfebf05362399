"""The paper's epoch is one episode: how the loop's epochs count the paper's episodes, the
paper's 50-episode window of training success, and the level that window is to reach.

An epoch of this loop runs ``task.num_envs`` = B episodes side by side, so its epoch e (from
1) holds the paper's episodes (e − 1)·B + 1 … e·B. The loop, BER's schedules, the snake's
curriculum and the reports all count with :func:`paper_episode`. The window (Figs. 2, 6 and
8) is the ⌈50 / B⌉ epochs that hold at least the last 50 episodes.
"""

from __future__ import annotations

import math

EPISODE_WINDOW = 50
#: The moving success that "episodes to 90 %" waits for (Table I, Figs. 2, 6 and 8).
SUCCESS_LEVEL = 0.9


def paper_episode(epoch, num_envs: int):
    """The paper's episodes run by the end of the loop's epoch ``epoch`` (counted from 1;
    0 before the first), for an int or an array of epochs."""
    return epoch * num_envs


def window_epochs(num_envs: int) -> int:
    """The epochs of ``num_envs`` episodes each that hold the last ``EPISODE_WINDOW`` episodes."""
    return math.ceil(EPISODE_WINDOW / num_envs)
