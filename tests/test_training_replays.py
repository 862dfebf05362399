"""train.py's replay schemes: HER, BER and BER+HER plug into the same loop."""

import csv
import math

import pytest

from ber_torchrl.envs import BitFlipEnv
from ber_torchrl.replay.ber_replay import BERReplayBuffer
from ber_torchrl.replay.factory import make_p_backward_schedule, make_replay
from ber_torchrl.replay.her import GoalHERReplayBuffer
from ber_torchrl.training import train


def _rows(path):
    with path.open() as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize(
    "algo, kind, forward_kind",
    [
        ("dqn", "ForwardOnlyReplay", "TensorDictReplayBuffer"),
        ("her", "ForwardOnlyReplay", "GoalHERReplayBuffer"),
        ("ber", "BERReplayBuffer", "TensorDictReplayBuffer"),
        ("ber_her", "BERReplayBuffer", "GoalHERReplayBuffer"),
    ],
)
def test_algo_picks_its_replay(config_factory, algo, kind, forward_kind):
    config = config_factory(f"algo={algo}", "task.n_bits=3")
    replay = make_replay(BitFlipEnv(3), config.algo, "bitflip", seed=0, learner=None)
    assert type(replay).__name__ == kind
    assert type(replay.forward_replay).__name__ == forward_kind


def test_ber_her_forward_replay_relabels(config_factory):
    config = config_factory("algo=ber_her")
    replay = make_replay(BitFlipEnv(3), config.algo, "bitflip", seed=0, learner=None)
    assert isinstance(replay, BERReplayBuffer)
    assert isinstance(replay.forward_replay, GoalHERReplayBuffer)


def test_paper_schedule_of_the_bit_flip_is_one_until_epoch_1000(config_factory):
    schedule = make_p_backward_schedule(config_factory("algo=ber").algo.ber.schedule, "bitflip")
    assert (schedule(0), schedule(1000), schedule(1001)) == (1.0, 1.0, 0.0)


def test_paper_schedule_of_the_snake_decays_from_one_half(config_factory):
    schedule = make_p_backward_schedule(config_factory("algo=ber").algo.ber.schedule, "snake")
    assert schedule(0) == 0.5 and math.isclose(schedule(2500), 0.5 * math.exp(-5))
    assert schedule(2501) == 0.0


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
