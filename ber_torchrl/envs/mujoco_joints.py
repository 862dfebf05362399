"""Fetch's joint helpers made to work on every MuJoCo from 3.12 on (4.x included).

gymnasium-robotics 1.4.2's ``mujoco_utils.set_joint_qpos``, ``set_joint_qvel``,
``get_joint_qpos`` and ``get_joint_qvel`` size a joint by comparing ``model.jnt_type[i]``,
an ``np.int32``, with ``mujoco.mjtJoint``'s members. From MuJoCo 3.12 on,
``mjtJoint.mjJNT_SLIDE == np.int32(2)`` is False (the reverse comparison is True), so their
``assert joint_type in (mjJNT_HINGE, mjJNT_SLIDE)`` fails on every slide or hinge joint, and
FetchReach-v4 and FetchPush-v4 cannot even be made.

The way chosen is to wrap gymnasium-robotics' helpers, not to cast in the project's own
code: Fetch calls them from its ``__init__`` (``_env_setup``, ``_get_obs``), before the
project could touch the env. :func:`patch_joint_helpers` replaces those four in their module
with the same reads and writes through MuJoCo's named access (``data.joint(name).qpos``,
which knows each joint's size), so that no joint type is compared at all; on the MuJoCo
versions where the originals work they give the same values (but for a ball joint's qvel,
which the original reads as 4 numbers, not its 3). The patch is applied when the project
makes a goal env (``goal_gym.make_goal_env``), and does nothing without gymnasium-robotics.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.error import DependencyNotInstalled


def set_joint_qpos(model: Any, data: Any, name: str, value: Any) -> None:
    """Set joint ``name``'s qpos (7 numbers for a free joint, 4 for a ball, 1 otherwise);
    ``KeyError`` for an unknown joint, ``ValueError`` for a value of the wrong size."""
    data.joint(name).qpos[:] = np.asarray(value)


def set_joint_qvel(model: Any, data: Any, name: str, value: Any) -> None:
    """Set joint ``name``'s qvel (6 numbers for a free joint, 3 for a ball, 1 otherwise)."""
    data.joint(name).qvel[:] = np.asarray(value)


def get_joint_qpos(model: Any, data: Any, name: str) -> np.ndarray:
    """A copy of joint ``name``'s qpos; ``KeyError`` for an unknown joint."""
    return data.joint(name).qpos.copy()


def get_joint_qvel(model: Any, data: Any, name: str) -> np.ndarray:
    """A copy of joint ``name``'s qvel."""
    return data.joint(name).qvel.copy()


#: The helpers of ``gymnasium_robotics.utils.mujoco_utils`` that compare joint types.
JOINT_HELPERS = {
    "set_joint_qpos": set_joint_qpos,
    "set_joint_qvel": set_joint_qvel,
    "get_joint_qpos": get_joint_qpos,
    "get_joint_qvel": get_joint_qvel,
}


def patch_joint_helpers() -> None:
    """Put :data:`JOINT_HELPERS` in place of gymnasium-robotics' own, in their module (where
    its own ``robot_get_obs`` finds them too), where it is installed with MuJoCo."""
    try:
        from gymnasium_robotics.utils import mujoco_utils
    except (ImportError, DependencyNotInstalled):
        return
    for name, helper in JOINT_HELPERS.items():
        setattr(mujoco_utils, name, helper)
