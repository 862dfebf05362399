"""The paper's moving window of training success (Figs. 2, 6 and 8): the last 50 episodes.

An epoch of this loop holds ``task.num_envs`` episodes, so the window is the ⌈50 / num_envs⌉
epochs that hold at least 50 of them; the loop (``success_mean50``, ``episodes_to_90``) and
the reports use this one definition.
"""

from __future__ import annotations

import math

EPISODE_WINDOW = 50


def window_epochs(num_envs: int) -> int:
    """The epochs of ``num_envs`` episodes each that hold the last ``EPISODE_WINDOW`` episodes."""
    return math.ceil(EPISODE_WINDOW / num_envs)
