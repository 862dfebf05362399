"""R_b's twin filter (``algo.ber.twin_filter``): a new twin is kept only where Eq. 2 holds for
it, K ≤ K_max in goal space, re-stepped in an env of its own."""

import math

import pytest
import torch
from omegaconf import OmegaConf
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

from ber_torchrl.build import build_parts, restep_env_from_config
from ber_torchrl.config import ConfigError
from ber_torchrl.envs.bitflip import BitFlipEnv
from ber_torchrl.replay import BERReplay, Constant, make_backward_replay
from ber_torchrl.reversibility import random_trials
from ber_torchrl.saved_config import load_run_config
from ber_torchrl.training import train
from ber_torchrl.transforms import BackStep, TwinFilter
from ber_torchrl.transforms.twin_filter import twin_k
from tests.cli import metrics, train_cli
from tests.fakes import PointEnv

QUIET = ("algo=ber", "task.n_bits=3", "eval_episodes=0", "rerun.enabled=false", "threads=1")


class NextBitFlip(BitFlipEnv):
    """A wrong f: flip the next bit, so that a twin lands two bits from s_t (K = √2)."""

    def back_step_action(self, transition):
        return (transition["action"] + 1) % self.n_bits


class HalfWrongBitFlip(BitFlipEnv):
    """f exact after an even bit's flip (K = 0), wrong after an odd one's (K = √2)."""

    def back_step_action(self, transition):
        action = transition["action"]
        return torch.where(action % 2 == 0, action, (action + 1) % self.n_bits)


def point_env(batch_size, device="cpu"):
    """A factory of an env without a re-step (``envs.protocols.Restep``)."""
    env = PointEnv(batch_size)
    env.rng = torch.Generator()
    return env


def _env(kind=BitFlipEnv):
    return kind(n_bits=6, batch_size=16, seed=0)


def _twins(kind=BitFlipEnv):
    env = _env(kind)
    return BackStep(env).back_step(random_trials(env, seed=0))


def _filtered_ber(kind, k_max=1.0):
    twin_filter = TwinFilter(_env(kind), k_max)
    backward = make_backward_replay(_env(kind), 10_000, twin_filter=twin_filter)
    forward = TensorDictReplayBuffer(storage=LazyTensorStorage(10_000))
    return BERReplay(forward, backward, Constant(0.5))


# -- which twins it keeps --------------------------------------------------------------------


def test_the_filter_keeps_every_twin_of_an_exact_f():
    twins, twin_filter = _twins(), TwinFilter(_env(), k_max=1.0)
    kept = twin_filter.inv(twins)
    assert kept.shape == twins.shape and twin_filter.dropped_share() == 0.0


def test_the_filter_drops_every_twin_of_a_wrong_f_at_k_max_1():
    twins, twin_filter = _twins(NextBitFlip), TwinFilter(_env(NextBitFlip), k_max=1.0)
    assert twin_filter.inv(twins) is None and twin_filter.dropped_share() == 1.0


def test_a_bound_above_the_wrong_fs_k_keeps_its_twins():
    twins = _twins(NextBitFlip)
    assert TwinFilter(_env(NextBitFlip), k_max=1.5).holds(twins).all()  # K = √2 < 1.5


def test_a_twin_that_does_not_move_has_no_k_and_is_kept():
    twins = _twins(NextBitFlip)
    twins["next", "state"][0] = twins["state"][0]
    held = TwinFilter(_env(NextBitFlip), k_max=1.0).holds(twins)
    assert held[0] and not held[1:].any()


# -- in R_b ----------------------------------------------------------------------------------


def test_r_b_stores_only_the_twins_that_hold_and_reports_the_share_dropped():
    ber, env = _filtered_ber(HalfWrongBitFlip), _env(HalfWrongBitFlip)
    trajectory = random_trials(env, seed=0)
    k = twin_k(env, BackStep(env).back_step(trajectory))["goal"]
    ber.set_epoch(1)
    ber.extend(trajectory)
    assert 0 < (k > 1).sum() < k.numel()
    assert len(ber.backward_replay) == int((k <= 1).sum())
    assert ber.epoch_figures()["twins_dropped"] == pytest.approx((k > 1).double().mean().item())


def test_twins_dropped_counts_each_epoch_afresh():
    ber = _filtered_ber(NextBitFlip)
    ber.set_epoch(1)
    ber.extend(random_trials(_env(NextBitFlip), seed=0))
    ber.set_epoch(2)
    assert math.isnan(ber.epoch_figures()["twins_dropped"])  # no twin written yet


def test_a_replay_without_the_filter_reports_no_twins_dropped():
    backward = make_backward_replay(_env(), 100)
    forward = TensorDictReplayBuffer(storage=LazyTensorStorage(100))
    assert "twins_dropped" not in BERReplay(forward, backward, Constant(0.5)).epoch_figures()


# -- its own env -----------------------------------------------------------------------------


def test_the_filter_re_steps_in_an_env_of_its_own(config_factory):
    _, replay, env = build_parts(config_factory(*QUIET, "algo.ber.twin_filter=1.0"))
    restep_env = replay.twin_filter.env
    assert isinstance(restep_env, BitFlipEnv) and restep_env is not env


@pytest.fixture(scope="module")
def with_and_without(tmp_path_factory, config_factory):
    root = tmp_path_factory.mktemp("twin_filter")
    for name, extra in (("without", ()), ("with", ("algo.ber.twin_filter=1.0",))):
        train(config_factory(*QUIET, "epochs=6", *extra), root / name)
    return metrics(root / "without"), metrics(root / "with")


def test_a_filter_that_drops_nothing_leaves_the_run_as_it_was(with_and_without):
    without, filtered = with_and_without
    assert [{k: v for k, v in row.items() if k != "twins_dropped"} for row in filtered] == without
    assert {row["twins_dropped"] for row in filtered} == {"0.0"}
    assert "twins_dropped" not in without[0]


def test_a_filtered_run_resumed_ends_as_the_uninterrupted_run(tmp_path, config_factory):
    wrong = (*QUIET, "task.env._target_=tests.test_twin_filter.HalfWrongBitFlip")
    filtered = (*wrong, "algo.ber.twin_filter=1.0", "schedule_epochs=6")
    train(config_factory(*filtered, "epochs=6"), tmp_path / "whole")
    train(config_factory(*filtered, "epochs=3"), tmp_path / "resumed")
    train(config_factory(*filtered, "epochs=6"), tmp_path / "resumed", resume=True)
    whole = metrics(tmp_path / "whole")
    assert metrics(tmp_path / "resumed") == whole
    assert any(float(row["twins_dropped"]) > 0 for row in whole)  # the filter acted


# -- the config ------------------------------------------------------------------------------


@pytest.mark.parametrize("k_max", ["0", "-1", "nan"])
def test_a_bound_not_above_zero_is_refused_naming_the_key(config_factory, k_max):
    with pytest.raises(ConfigError, match=r"^algo\.ber\.twin_filter: must be > 0"):
        config_factory("algo=ber", f"algo.ber.twin_filter={k_max}")


def test_an_env_class_without_a_re_step_is_refused_before_any_work(tmp_path):
    run_dir = tmp_path / "run"
    result = train_cli(
        run_dir,
        "algo=ber",
        "task=plugin",
        "task.action_space=continuous",
        "+task.env._target_=tests.fakes.PointEnv",
        "algo.ber.twin_filter=1.0",
    )
    assert result.returncode == 2 and not run_dir.exists()
    error = result.stderr.strip()
    assert len(error.splitlines()) == 1
    assert error.startswith("error: algo.ber.twin_filter: tests.fakes.PointEnv"), error


def test_an_env_built_without_a_re_step_is_refused_naming_the_key(config_factory):
    config = config_factory(
        "algo=ber",
        "task=plugin",
        "task.action_space=continuous",
        "+task.env._target_=tests.test_twin_filter.point_env",
        "algo.ber.twin_filter=1.0",
    )
    with pytest.raises(ConfigError, match=r"^algo\.ber\.twin_filter: .*point_env .*without restep"):
        restep_env_from_config(config.task, config.algo, seed=0)


def test_without_the_filter_no_second_env_is_built(config_factory):
    config = config_factory("algo=ber")
    assert restep_env_from_config(config.task, config.algo, seed=0) is None


def test_a_run_saved_before_the_key_loads_with_every_twin_kept(tmp_path, config_factory):
    saved = OmegaConf.to_container(OmegaConf.structured(config_factory("algo=ber")))
    assert saved["algo"]["ber"].pop("twin_filter") is None
    (tmp_path / "config.yaml").write_text(OmegaConf.to_yaml(saved))
    assert load_run_config(tmp_path).algo.ber.twin_filter is None


# -- train.py --------------------------------------------------------------------------------


def test_train_py_logs_the_share_of_twins_dropped(tmp_path):
    args = ("algo=ber", "task.n_bits=3", "algo.ber.twin_filter=1.0", "epochs=3", "threads=1")
    result = train_cli(tmp_path, *args)
    assert result.returncode == 0, result.stderr[-2000:]
    assert [row["twins_dropped"] for row in metrics(tmp_path)] == ["0.0"] * 3
