"""The installed MuJoCo (CI runs these on the oldest and the newest the robotics extra allows):
the project's robotics tasks are built and stepped, and the joint helpers put in place of
gymnasium-robotics' own (``envs.mujoco_joints``) make Fetch and read and write each joint's
own slice."""

import pytest

pytest.importorskip(
    "gymnasium_robotics", reason="needs the robotics extra: pip install -e '.[robotics]'"
)

import numpy as np  # noqa: E402
import torch  # noqa: E402

from ber_torchrl.build import env_from_config  # noqa: E402
from ber_torchrl.envs.goal_gym import make_goal_env  # noqa: E402
from ber_torchrl.envs.mujoco_joints import (  # noqa: E402
    get_joint_qpos,
    get_joint_qvel,
    set_joint_qpos,
    set_joint_qvel,
)

#: FetchPush's joints of each kind and their sizes in qpos and qvel: the object's free joint,
#: a slide and a hinge of the arm.
JOINTS = [("object0:joint", 7, 6), ("robot0:slide0", 1, 1), ("robot0:shoulder_pan_joint", 1, 1)]


@pytest.fixture(scope="module")
def push():
    env = make_goal_env("FetchPush-v4", "gymnasium_robotics")
    env.reset(seed=0)
    yield env.unwrapped
    env.close()


def test_fetch_push_is_made_and_stepped_on_the_installed_mujoco(push):
    before = push.data.qpos.copy()
    push.step(np.ones(4, dtype=np.float32))
    assert not np.array_equal(push.data.qpos, before)


@pytest.mark.parametrize(("name", "nq", "nv"), JOINTS)
def test_the_setters_write_the_joints_own_slice_and_nothing_else(push, name, nq, nv):
    model, data = push.model, push.data
    joint = model.joint(name).id
    expected_q, expected_v = data.qpos.copy(), data.qvel.copy()
    start_q, start_v = model.jnt_qposadr[joint], model.jnt_dofadr[joint]
    expected_q[start_q : start_q + nq] = np.arange(1.0, nq + 1)
    expected_v[start_v : start_v + nv] = np.arange(1.0, nv + 1)
    set_joint_qpos(model, data, name, np.arange(1.0, nq + 1))
    set_joint_qvel(model, data, name, np.arange(1.0, nv + 1))
    assert np.array_equal(data.qpos, expected_q) and np.array_equal(data.qvel, expected_v)


@pytest.mark.parametrize(("name", "nq", "nv"), JOINTS)
def test_the_getters_read_back_what_the_setters_wrote(push, name, nq, nv):
    model, data = push.model, push.data
    set_joint_qpos(model, data, name, np.full(nq, 0.25))
    set_joint_qvel(model, data, name, np.full(nv, -0.5))
    assert np.array_equal(get_joint_qpos(model, data, name), np.full(nq, 0.25))
    assert np.array_equal(get_joint_qvel(model, data, name), np.full(nv, -0.5))


@pytest.mark.parametrize("task", ["fetch_reach", "point_maze", "point_maze_open"])
def test_each_robotics_task_is_built_and_stepped_on_the_installed_mujoco(config_factory, task):
    env = env_from_config(config_factory("algo=ber", f"task={task}").task, 2, seed=0)
    td = env.reset()
    td["action"] = env.action_spec.rand()
    out = env.step(td)["next"]
    assert not torch.equal(out[env.state_key], td[env.state_key])
