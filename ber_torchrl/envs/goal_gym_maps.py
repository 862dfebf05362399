"""GoalGymEnv's maps by the names a task config gives them (or a dotted path): f
(``task.env.back_step``), the time reversal of the observation (``task.env.reverse``) and
how a backward trial's start is set (``task.env.set_state``), for Fetch and the point mazes.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any

import numpy as np
import torch
from tensordict import TensorDictBase

#: What ``set_state`` does to an unwrapped gymnasium env: put it at ``(observation,
#: achieved_goal)`` (numpy rows of the state), and return its gymnasium observation dict.
StateSetter = Callable[[Any, np.ndarray, np.ndarray], dict[str, np.ndarray]]


def negate(transition: TensorDictBase) -> torch.Tensor:
    """f(s, a, s') = −a: exact where the action is a displacement (FetchReach's mocap)."""
    return -transition["action"]


def ball_force(env: Any) -> Callable[[TensorDictBase], torch.Tensor]:
    """f of a point maze's ball, from its equations of motion, for the states it is given.

    The ball (``point.xml``) is a mass m on two slide joints with damping d, pushed by the
    force gear·a, a ∈ [−1, 1], and integrated by MuJoCo's Euler, whose damping is implicit:
    one substep of h gives v' = α v + β a, α = m / (m + h d), β = h·gear / (m + h d), then
    x' = x + h v'; over the n substeps of a step, v_{t+1} = A v_t + B a with A = αⁿ and
    B = β(1 − αⁿ)/(1 − α) (the env clips |v| ≤ 5 first). The twin starts at s_{t+1} and
    should end at s_t, so f is the action that takes the velocity of s_{t+1} to that of s_t:

        ã = (v_t − A v_{t+1}) / B, clipped to [−1, 1].

    It minimises the Euclidean error of the observation (x, v) but for a share h² ≈ 1e-4:
    no action also undoes the position, which lags by h|v_t − v_{t+1}| (the integrator).
    On time-reversed states (velocities −v) this is ã = A a − (1 − A²) v_t / B ≈ a: a force
    is even under time reversal, and the damping term gives back what damping took. On the
    forward states it brakes the ball: ã = −A a + (1 − A²) v_t / B ≈ −a.
    """
    model, point = env.point_env.model, env.point_env
    h, n = float(model.opt.timestep), int(point.frame_skip)
    mass = float(model.body_mass[model.jnt_bodyid[0]])
    damping = torch.as_tensor(model.dof_damping[:2], dtype=torch.float64)
    gear = torch.as_tensor(model.actuator_gear[:2, 0], dtype=torch.float64)
    alpha = mass / (mass + h * damping)
    beta = h * gear / (mass + h * damping)
    big_a, big_b = alpha**n, beta * (1 - alpha**n) / (1 - alpha)

    def f(transition: TensorDictBase) -> torch.Tensor:
        v_t = transition["state"][..., 2:4].double()
        v_next = transition["next", "state"][..., 2:4].double().clamp(-5.0, 5.0)
        action = (v_t - big_a.to(v_t.device) * v_next) / big_b.to(v_t.device)
        return action.clamp(-1.0, 1.0).to(transition["action"].dtype)

    return f


def reverse_fetch(observation: torch.Tensor) -> torch.Tensor:
    """A Fetch observation seen backwards (``MujocoFetchEnv._get_obs``: grip_pos,
    object_pos, object_rel_pos, gripper_state, object_rot, object_velp, object_velr, grip_velp,
    gripper_vel): its velocities are its last 5 entries (grip_velp, gripper_vel), 11 with an
    object (object_velp and object_velr before them), negated."""
    n = 11 if observation.shape[-1] > 10 else 5
    return torch.cat([observation[..., :-n], -observation[..., -n:]], -1)


def reverse_ball(observation: torch.Tensor) -> torch.Tensor:
    """A point maze's observation (x, y, ẋ, ẏ) seen backwards: the ball's velocity negated."""
    return torch.cat([observation[..., :2], -observation[..., 2:]], -1)


def identity(observation: torch.Tensor) -> torch.Tensor:
    """An observation with no velocity in it: the same seen backwards."""
    return observation


def set_fetch_gripper(env: Any, observation: np.ndarray, achieved: np.ndarray) -> dict:
    """A Fetch arm with its gripper at ``achieved``: the mocap is moved by the gap and the
    arm settles, as ``MujocoFetchEnv._env_setup`` places it (again while a far move lags)."""
    for _ in range(6):
        grip = env._utils.get_site_xpos(env.model, env.data, "robot0:grip")
        if np.linalg.norm(achieved - grip) < 5e-4:
            break
        env._utils.reset_mocap2body_xpos(env.model, env.data)
        env.data.mocap_pos[0] += achieved - grip
        for _ in range(10):
            env._mujoco.mj_step(env.model, env.data, nstep=env.n_substeps)
    return env._get_obs()


def set_point_maze(env: Any, observation: np.ndarray, achieved: np.ndarray) -> dict:
    """A point maze's ball at ``achieved`` with the state's velocity (``observation[2:]``)."""
    env.point_env.set_state(np.asarray(achieved, np.float64), observation[2:].astype(np.float64))
    return env._get_obs(env.point_env._get_obs()[0])  # PointEnv._get_obs: (obs, info)


#: The setters that set the whole observation (PointMaze's ball: position and velocity), so
#: that a re-stepped twin is the real outcome in observation space too, not only in goal space.
WHOLE_OBSERVATION = (set_point_maze,)
#: Back-step maps and state setters by the names a task config may give; f's built from
#: the unwrapped gymnasium env (its model's constants) are by name too.
BACK_STEPS: dict[str, Callable[[TensorDictBase], torch.Tensor]] = {"negate": negate}
MODEL_BACK_STEPS: dict[str, Callable[[Any], Callable]] = {"ball": ball_force}
SETTERS: dict[str, StateSetter] = {"fetch": set_fetch_gripper, "point_maze": set_point_maze}
#: Time reversals of the gymnasium observation by name (``task.env.reverse``), and the one an
#: id gets by the start of its name when none is given; any other id: ``identity``.
REVERSALS: dict[str, Callable[[torch.Tensor], torch.Tensor]] = {
    "fetch": reverse_fetch,
    "point_maze": reverse_ball,
    "identity": identity,
}
REVERSAL_BY_ID = {"Fetch": "fetch", "PointMaze": "point_maze"}


def reversal_for(env_id: str, reverse: str | None) -> Callable[[torch.Tensor], torch.Tensor]:
    """The time reversal ``reverse`` names (or its dotted path), else the id's own."""
    if reverse is None:
        known = (name for prefix, name in REVERSAL_BY_ID.items() if env_id.startswith(prefix))
        reverse = next(known, "identity")
    return named(reverse, REVERSALS, "task.env.reverse")


def named(value: str, table: dict[str, Any], key: str) -> Callable:
    """``table[value]``, or the callable that the dotted path ``value`` names."""
    if value in table:
        return table[value]
    module_name, _, name = value.rpartition(".")
    try:
        found = getattr(importlib.import_module(module_name), name, None) if module_name else None
    except ImportError:
        found = None
    if not callable(found):
        raise ValueError(f"{key}: {value!r} is not one of {sorted(table)} or a dotted callable")
    return found
