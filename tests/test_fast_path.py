"""``algo.fast=false``, TorchRL's public path, trains as the fast path on its internals does.

The public path is ``replay.sample()``, the loss module's ``forward`` and ``SoftUpdate``; the
fast one is a draw from the storage, the direct forwards and one foreach Polyak step
(``_torchrl_internals``). PPO reads none of them, so it has no case here.
"""

import json

import pytest
import torch
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.objectives import SoftUpdate

from ber_torchrl.branch import first_difference
from ber_torchrl.build import learner_from_config
from ber_torchrl.config import AlgoConfig
from ber_torchrl.envs import BitFlipEnv
from ber_torchrl.replay import base
from ber_torchrl.training import train
from tests.fakes import PointEnv
from tests.test_ber_replay import bitflip_rows

EPOCHS = 4  # a warm-up epoch, then three of updates
BITFLIP = ("task=bitflip", "task.n_bits=3")
SNAKE = ("task=random_target", "task.max_steps=3")
CASES = {
    "dqn": ("algo=dqn", *BITFLIP),
    "her": ("algo=her", *BITFLIP),
    "ber": ("algo=ber", *BITFLIP),
    "ddpg": ("algo=ddpg", *SNAKE),
    "td3": ("algo=td3", *SNAKE),
    "sac": ("algo=sac", *SNAKE),
    "ber_ddpg": ("algo=ber", "algo.base=ddpg", *SNAKE),
}
CASES_OF_LEARNERS = [("dqn", "discrete"), ("ddpg", "continuous"), ("td3", "continuous")]
CASES_OF_LEARNERS += [("sac", "continuous")]


def _run(config_factory, tmp_path, overrides, fast):
    run_dir = tmp_path / f"fast_{fast}"
    common = (f"epochs={EPOCHS}", "eval_episodes=2", "rerun.enabled=false")
    train(config_factory(*overrides, *common, f"algo.fast={fast}"), run_dir)
    summary = json.loads((run_dir / "summary.json").read_text())
    return run_dir, {key: value for key, value in summary.items() if key != "wall_s"}


@pytest.mark.parametrize("case", CASES)
def test_the_public_path_gives_the_fast_paths_metrics(config_factory, tmp_path, case):
    fast, fast_summary = _run(config_factory, tmp_path, CASES[case], True)
    public, public_summary = _run(config_factory, tmp_path, CASES[case], False)
    assert first_difference(fast, public, EPOCHS) is None
    assert public_summary == fast_summary


@pytest.mark.parametrize("base, action_space", CASES_OF_LEARNERS)
def test_the_public_path_builds_the_loss_modules_forward_and_softupdate(base, action_space):
    env = BitFlipEnv(3) if action_space == "discrete" else PointEnv()
    algo = AlgoConfig(name=base, base=base, hidden_sizes=[8], fast=False)
    learner = learner_from_config(env, algo, 10)
    assert learner.direct is None and type(learner.target_updater) is SoftUpdate


def test_a_public_draw_takes_the_buffers_own_sample(monkeypatch):
    replay = TensorDictReplayBuffer(storage=LazyTensorStorage(100), batch_size=4)
    replay.extend(bitflip_rows().reshape(-1))
    monkeypatch.setattr(base, "storage_draw", None)  # any use of it fails
    torch.manual_seed(0)
    got = base.draw(replay, fast=False)
    torch.manual_seed(0)
    assert torch.equal(got["index"], replay.sample()["index"])
