"""train.py's replay schemes: HER, BER and BER+HER plug into the same loop."""

import csv
import math

import pytest
import torch

from ber_torchrl.algorithm import epoch_trials
from ber_torchrl.build import env_from_config, learner_from_config, replay_from_config
from ber_torchrl.build_replays import schedule_from_config
from ber_torchrl.envs import BitFlipEnv
from ber_torchrl.training import train


def _rows(path):
    with path.open() as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize(
    "algo, kind, forward_kind",
    [
        ("dqn", "ForwardReplay", "TensorDictReplayBuffer"),
        ("her", "ForwardReplay", "GoalHERReplayBuffer"),
        ("ber", "BERReplay", "TensorDictReplayBuffer"),
        ("ber_her", "BERReplay", "GoalHERReplayBuffer"),
    ],
)
def test_algo_picks_its_replay(config_factory, algo, kind, forward_kind):
    config = config_factory(f"algo={algo}", "task.n_bits=3")
    replay = replay_from_config(BitFlipEnv(3), config.algo, seed=0)
    assert type(replay).__name__ == kind
    assert type(replay.forward_replay).__name__ == forward_kind


def test_ber_her_forward_replay_relabels_goals_with_later_achieved_ones(config_factory):
    env = BitFlipEnv(6, seed=1)
    replay = replay_from_config(env, config_factory("algo=ber_her").algo, seed=0).forward_replay
    torch.manual_seed(1)
    episode = env.rollout(6, break_when_any_done=False)  # random flips, one goal g0
    replay.extend(episode)
    batch = replay.sample(256)
    goal, stored = batch[env.goal_key], episode[0][env.goal_key]
    relabelled = (goal != stored).any(-1)
    assert relabelled.float().mean() > 0.5  # her.ratio = 0.8 of the rows, less chance hits
    achieved = episode["next", env.achieved_goal_key]
    assert all((achieved == g).all(-1).any() for g in goal[relabelled])  # goals of the episode
    reward = env.compute_reward(
        batch[env.state_key], batch["action"], batch["next", env.state_key], goal
    )
    assert torch.equal(batch["next", "reward"], reward)  # the env's reward for the new goal


@pytest.mark.parametrize("algo", ["ber", "ber_her"])
def test_paper_schedule_of_the_bit_flip_is_one_until_epoch_1000(config_factory, algo):
    config = config_factory(f"algo={algo}", "task=bitflip")
    schedule = schedule_from_config(config.algo.ber.schedule)
    assert (schedule(0), schedule(1000), schedule(1001)) == (1.0, 1.0, 0.0)


@pytest.mark.parametrize("algo", ["ber", "ber_her", "ber_td3"])
@pytest.mark.parametrize("task", ["fixed_target", "random_target"])
def test_paper_schedule_of_the_snake_decays_from_one_half(config_factory, algo, task):
    schedule = schedule_from_config(
        config_factory(f"algo={algo}", f"task={task}").algo.ber.schedule
    )
    assert schedule(0) == 0.5 and math.isclose(schedule(2500), 0.5 * math.exp(-5))
    assert schedule(2501) == 0.0


def test_a_schedule_on_the_command_line_wins_over_the_tasks(config_factory):
    config = config_factory("algo=ber", "task=bitflip", "algo.ber.schedule.name=exponential")
    assert schedule_from_config(config.algo.ber.schedule)(0) == 0.5


def test_ber_run_logs_p_backward_and_backward_trials(tmp_path, config_factory):
    config = config_factory(
        "algo=ber",
        "task.n_bits=3",
        "epochs=6",
        "eval_episodes=2",
        "algo.ber.schedule.name=step",
        "algo.ber.schedule.horizon=2",
        "rerun.enabled=false",
    )
    train(config, tmp_path, "ber")
    rows = _rows(tmp_path / "metrics.csv")
    assert [float(r["p_backward"]) for r in rows] == [1.0, 1.0, 0.0, 0.0, 0.0, 0.0]
    trials = [r["backward_success"] != "" for r in rows]  # empty: no backward trial
    assert trials == [True, True, False, False, False, False]


def test_a_distilling_run_draws_no_more_from_r_b_after_its_first_full_window(
    tmp_path, config_factory
):
    config = config_factory(
        "algo=ber",
        "task.n_bits=3",
        "task.num_envs=10",
        "epochs=8",
        "eval_episodes=0",
        "algo.ber.schedule.name=constant",
        "algo.ber.distil_at=0.0",  # reached by the first full window: 50 episodes, epoch 5
        "rerun.enabled=false",
    )
    train(config, tmp_path, "ber")
    rows = _rows(tmp_path / "metrics.csv")
    assert [float(r["p_backward"]) for r in rows] == [0.5] * 5 + [0.0] * 3
    assert all(int(r["backward_trials"]) > 0 for r in rows[5:])  # P_b keeps its schedule


def test_ber_without_backward_trials_runs_none(tmp_path, config_factory):
    config = config_factory(
        "algo=ber",
        "task.n_bits=3",
        "epochs=4",
        "eval_episodes=0",
        "algo.ber.backward_trials=false",
        "rerun.enabled=false",
    )
    train(config, tmp_path, "ber")
    assert all(r["backward_success"] == "" for r in _rows(tmp_path / "metrics.csv"))


@pytest.mark.parametrize("algo", ["her", "ber_her"])
def test_goal_relabelling_runs_learn_steps(tmp_path, config_factory, algo):
    config = config_factory(
        f"algo={algo}", "task.n_bits=3", "epochs=5", "eval_episodes=2", "rerun.enabled=false"
    )
    summary = train(config, tmp_path, algo)
    losses = [float(r["loss"]) for r in _rows(tmp_path / "metrics.csv")[1:]]
    assert summary["epochs"] == 5 and all(math.isfinite(x) for x in losses)


def test_unknown_schedule_is_named(config_factory):
    with pytest.raises(ValueError, match="algo.ber.schedule.name"):
        config_factory("algo=ber", "algo.ber.schedule.name=cosine")


# -- the paper's epoch is one episode -------------------------------------------------------


def test_an_8_env_runs_schedule_is_the_papers_per_episode_curve(config_factory):
    config = config_factory("algo=ber", "task=random_target", "task.num_envs=8", "epochs=1250")
    env = env_from_config(config.task, 8, seed=0, epochs=config.epochs)
    replay = replay_from_config(env, config.algo, seed=0)
    for episodes in (8, 400, 2000, 2496, 2504, 10_000):
        replay.set_epoch(episodes // 8)  # the loop's epoch that ends at this episode
        assert replay.p_backward == 0.5 * math.exp(-0.002 * episodes) * (episodes <= 2500)


def test_backward_trials_follow_only_the_episodes_drawn_and_the_rest_are_stored_nowhere(
    config_factory,
):
    config = config_factory("algo=ber", "task.n_bits=16", "task.num_envs=4")
    env = env_from_config(config.task, 4, seed=0)
    learner = learner_from_config(env, config.algo, config.epochs)
    replay = replay_from_config(env, config.algo, seed=0)
    replay.backward_trial_rows = lambda: torch.tensor([True, False, False, True])
    trajectory, figures = epoch_trials(env, learner.explore_policy, replay)
    forward_goals = trajectory["desired_goal"][:, 0]
    stored = replay.forward_replay[:]
    starts = stored["state"][stored["step_count"].squeeze(-1) == 0]
    # A backward trial starts at its forward episode's goal; its twins have it as goal.
    started = (starts[:, None] == forward_goals[None]).all(-1).any(0)
    twin_goals = replay.backward_replay[:]["desired_goal"]
    twinned = (twin_goals[:, None] == forward_goals[None]).all(-1).any(0)
    assert started.tolist() == twinned.tolist() == [True, False, False, True]
    assert figures["backward_trials"] == 2


def test_metrics_count_the_runs_episodes(tmp_path, config_factory):
    config = config_factory(
        "algo=ber",
        "task.n_bits=3",
        "task.num_envs=3",
        "epochs=4",
        "eval_episodes=0",
        "rerun.enabled=false",
    )
    train(config, tmp_path, "ber")
    assert [int(r["episodes"]) for r in _rows(tmp_path / "metrics.csv")] == [3, 6, 9, 12]


def test_summary_reports_episodes_and_env_steps_to_90_percent(tmp_path, config_factory):
    # One bit and two steps: every episode succeeds, so success is 1 from the start and the
    # 50-episode window of two-episode epochs is full, at 90 %, after 25 epochs.
    config = config_factory(
        "task.n_bits=1",
        "task.max_steps=2",
        "task.num_envs=2",
        "epochs=51",
        "algo.updates_per_epoch=1",
        "eval_episodes=0",
        "rerun.enabled=false",
    )
    summary = train(config, tmp_path, "dqn")
    rows = _rows(tmp_path / "metrics.csv")
    assert summary["epochs_to_90"] == 24 and summary["episodes_to_90"] == 50
    assert summary["env_steps_to_90"] == int(rows[24]["env_steps"])


@pytest.mark.parametrize("base", ["ddpg", "td3", "sac"])
def test_ber_runs_on_any_continuous_off_policy_base(tmp_path, config_factory, base):
    config = config_factory(
        "algo=ber",
        f"algo.base={base}",
        "task=random_target",
        "task.num_envs=2",
        "task.max_steps=4",
        "epochs=3",
        "algo.updates_per_epoch=2",
        "algo.warmup_epochs=1",
        "eval_episodes=1",
        "rerun.enabled=false",
    )
    summary = train(config, tmp_path, base)
    losses = [float(r["loss_actor"]) for r in _rows(tmp_path / "metrics.csv")[1:]]
    assert summary["epochs"] == 3 and all(math.isfinite(x) for x in losses)
