"""Our update equals TorchRL's: the direct loss forwards and the foreach target update.

Exact equality (not a tolerance): runs are deterministic and archived runs are compared with
reruns, so the fast path must take the very step the loss module and ``SoftUpdate`` take.
"""

import pytest
import torch
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.objectives import SoftUpdate

from ber_torchrl.build import learner_from_config
from ber_torchrl.config import AlgoConfig
from ber_torchrl.envs import BitFlipEnv
from ber_torchrl.replay.transitions import valid_transitions
from ber_torchrl.trials import run_trial
from tests.fakes import PointEnv

BASES = {"dqn": "discrete", "ddpg": "continuous", "td3": "continuous", "sac": "continuous"}
EXACT = {"rtol": 0, "atol": 0}
DRAWN = {"td3": "loss_qvalue", "sac": "loss_actor"}  # a term of each loss's random draws


def _env(base):
    return BitFlipEnv(4, batch_size=(4,)) if BASES[base] == "discrete" else PointEnv((4,))


def _learner(base, torchrl: bool):
    """The learner as built, or (``torchrl``) the same one on TorchRL's loss and SoftUpdate."""
    torch.manual_seed(0)
    algo = AlgoConfig(name=base, base=base, hidden_sizes=[32])
    learner = learner_from_config(_env(base), algo, 10)
    if torchrl:
        learner.direct = None
        learner.target_updater = SoftUpdate(learner.loss, eps=learner.target_updater.eps)
    return learner


def _batch(base, mask: bool = False):
    torch.manual_seed(1)
    env, learner = _env(base), _learner(base, torchrl=False)
    with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
        trajectory = run_trial(env, learner.explore_policy)
    replay = TensorDictReplayBuffer(storage=LazyTensorStorage(1000), batch_size=16)
    replay.extend(valid_transitions(trajectory))
    batch = replay.sample()
    if mask:  # a validity mask in the batch: TorchRL's losses average over its True rows
        batch["collector", "mask"] = torch.arange(16) % 3 > 0
    return batch


def _steps(learner, batch, n=3):
    torch.manual_seed(2)  # TD3's smoothing noise and SAC's actions draw from the global RNG
    return [learner.update(batch.clone()) for _ in range(n)]


@pytest.mark.parametrize("mask", [False, True], ids=["uniform", "masked"])
@pytest.mark.parametrize("base", list(BASES))
def test_our_update_takes_torchrls_steps_exactly(base, mask):
    batch = _batch(base, mask)
    ours, theirs = _learner(base, torchrl=False), _learner(base, torchrl=True)
    for got, expected in zip(_steps(ours, batch), _steps(theirs, batch), strict=True):
        torch.testing.assert_close(got, expected, **EXACT)
    expected = theirs.loss.state_dict()  # networks and their targets
    assert expected
    for key, value in ours.loss.state_dict().items():
        torch.testing.assert_close(value, expected[key], **EXACT, msg=key)
    torch.testing.assert_close(
        ours.optimizer.state_dict()["state"], theirs.optimizer.state_dict()["state"], **EXACT
    )


@pytest.mark.parametrize("base", list(BASES))
def test_the_direct_forward_equals_the_loss_modules_terms(base):
    learner, batch = _learner(base, torchrl=False), _batch(base)
    torch.manual_seed(4)
    expected = learner.loss(batch.clone())
    torch.manual_seed(4)
    got = learner.direct(batch.clone())
    assert set(got) == set(learner.loss_keys)
    for key, value in got.items():
        torch.testing.assert_close(value, expected[key], **EXACT, msg=key)
    if base in DRAWN:  # the draws matter: other draws, other terms
        torch.manual_seed(5)
        assert learner.direct(batch.clone())[DRAWN[base]] != expected[DRAWN[base]]


@pytest.mark.parametrize("base", list(BASES))
def test_the_entries_the_learner_names_are_all_its_update_reads(base):
    batch = _batch(base, mask=True)
    some = batch.select(*_learner(base, torchrl=False).in_keys, strict=False)
    assert set(some.keys(True, True)) < set(batch.keys(True, True))
    ours, full = _learner(base, torchrl=False), _learner(base, torchrl=False)
    for got, expected in zip(_steps(ours, some), _steps(full, batch), strict=True):
        torch.testing.assert_close(got, expected, **EXACT)


def test_the_foreach_target_update_moves_every_target_towards_its_source():
    learner = _learner("ddpg", torchrl=False)
    loss = learner.loss
    with torch.no_grad():
        for p in loss.parameters():
            p.add_(1.0)
    before = loss.target_actor_network_params.detach().clone()
    learner.target_updater.step()
    tau = 1 - learner.target_updater.eps
    source = loss.actor_network_params.detach()
    after = loss.target_actor_network_params
    expected = before.apply(lambda t, s: t.lerp(s, tau), source)
    assert (after == expected).all()
    assert not (after == before).all()
