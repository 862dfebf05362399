"""benchmarks/sb3_goal_her.py: SB3's reference run gets the task's own learner settings."""

import sys

import pytest

from tests.cli import ROOT

sys.path.insert(0, str(ROOT / "benchmarks"))
import sb3_goal_her  # noqa: E402


@pytest.mark.parametrize("task", ["fetch_reach", "point_maze_open"])
def test_sb3_takes_the_tasks_settings_and_our_updates_per_episode(task):
    config = sb3_goal_her.task_config(task, [])
    given = sb3_goal_her.settings(config)
    algo, num_envs = config.algo, config.task.num_envs
    assert given["policy_kwargs"] == {"net_arch": list(algo.hidden_sizes)}
    assert (given["gamma"], given["tau"], given["batch_size"]) == (
        algo.gamma,
        algo.tau,
        algo.batch_size,
    )
    assert given["learning_rate"] == algo.lr == algo.ddpg.actor_lr  # SB3's DDPG has one
    assert given["gradient_steps"] * num_envs == algo.updates_per_epoch
    assert given["learning_starts"] == algo.warmup_epochs * num_envs * config.task.env["max_steps"]


def test_hers_relabelled_share_becomes_sb3s_sampled_goals():
    assert sb3_goal_her.settings(sb3_goal_her.task_config("fetch_reach", []))["n_sampled_goal"] == 4
    overrides = ["algo.her.ratio=0.5"]
    assert (
        sb3_goal_her.settings(sb3_goal_her.task_config("fetch_reach", overrides))["n_sampled_goal"]
        == 1
    )


def test_a_task_without_a_gymnasium_id_is_refused_in_one_line(tmp_path, capsys):
    with pytest.raises(SystemExit) as stop:
        sb3_goal_her.main(["--task", "bitflip", "--epochs", "1", "--out", str(tmp_path / "x")])
    assert stop.value.code == 2
    assert "--task bitflip: not a gymnasium goal task" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("task", ["fetch_reach", "point_maze_open"])
def test_an_episode_ends_at_its_goal_and_says_so_on_every_env(task):
    pytest.importorskip(
        "gymnasium_robotics", reason="needs the robotics extra: pip install -e '.[robotics]'"
    )
    env = sb3_goal_her.make_env(sb3_goal_her.task_config(task, []).task.env)
    observation, _ = env.reset(seed=0)
    env.unwrapped.goal = observation["achieved_goal"].copy()  # the goal where it stands
    *_, terminated, _, info = env.step(env.action_space.sample() * 0)
    assert terminated and info["is_success"] == 1.0
