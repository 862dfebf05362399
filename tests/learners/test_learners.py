"""Learners from TorchRL parts: each takes a finite step and reads raw states through ⊙."""

import pytest
import torch
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs.utils import ExplorationType, set_exploration_type

from ber_torchrl.build import learner_from_config, replay_from_config
from ber_torchrl.config import AlgoConfig
from ber_torchrl.config.algos import ON_POLICY
from ber_torchrl.envs import BitFlipEnv
from ber_torchrl.replay.transitions import valid_transitions
from ber_torchrl.trials import run_trial
from tests.fakes import PointEnv

CASES = [("dqn", "discrete"), ("ddpg", "continuous"), ("td3", "continuous"), ("sac", "continuous")]


def _env(action_space):
    return BitFlipEnv(4, batch_size=(4,)) if action_space == "discrete" else PointEnv((4,))


def _learner_and_batch(base, action_space):
    torch.manual_seed(0)
    env = _env(action_space)
    learner = learner_from_config(env, AlgoConfig(name=base, base=base, hidden_sizes=[32]), 10)
    with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
        trajectory = run_trial(env, learner.explore_policy)
    replay = TensorDictReplayBuffer(storage=LazyTensorStorage(1000), batch_size=16)
    replay.extend(valid_transitions(trajectory))
    return env, learner, replay.sample()


@pytest.mark.parametrize("base, action_space", CASES)
def test_one_update_gives_finite_losses_and_moves_the_parameters(base, action_space):
    _, learner, batch = _learner_and_batch(base, action_space)
    before = [p.detach().clone() for p in learner.loss.parameters()]
    losses = [learner.update(batch) for _ in range(learner.policy_delay)][-1]  # a policy step
    assert set(losses) == set(learner.loss_keys) and losses
    assert all(torch.isfinite(value) for value in losses.values())
    assert any(
        not torch.equal(a, b) for a, b in zip(before, learner.loss.parameters(), strict=True)
    )


@pytest.mark.parametrize("base, action_space", CASES)
def test_policy_rebuilds_its_input_from_the_relabelled_goal(base, action_space):
    env, learner, batch = _learner_and_batch(base, action_space)
    stale = batch.clone()
    stale[env.goal_key] = stale[env.achieved_goal_key]  # relabel without touching observation
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        out = learner.policy(stale)
    expected = env.goal_conditioner()(stale.clone())[env.observation_key]
    assert torch.equal(out[env.observation_key], expected)


@pytest.mark.parametrize("base", ["ddpg", "td3", "sac"])
def test_continuous_actions_stay_within_the_action_bounds(base):
    env, learner, batch = _learner_and_batch(base, "continuous")
    with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
        action = learner.explore_policy(batch.clone())["action"]
    assert action.abs().max() <= 1.0


def test_ppo_takes_a_finite_step_on_its_on_policy_batch():

    torch.manual_seed(0)
    env = PointEnv((4,))
    algo = AlgoConfig(name="ppo", base="ppo", replay={"_target_": ON_POLICY}, hidden_sizes=[32])
    learner = learner_from_config(env, algo, 10)
    replay = replay_from_config(env, algo, seed=0, advantage=learner.advantage)
    with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
        replay.extend(run_trial(env, learner.explore_policy))
    batch = replay.sample()
    assert "advantage" in batch.keys() and "action_log_prob" in batch.keys()
    losses = learner.update(batch)
    assert set(losses) == {"loss_objective", "loss_critic", "loss_entropy"}
    assert all(torch.isfinite(value) for value in losses.values())


def test_ppos_warm_up_trials_join_its_first_batch_and_later_trials_replace_it():

    torch.manual_seed(0)
    env = PointEnv((4,))
    algo = AlgoConfig(
        name="ppo", base="ppo", replay={"_target_": ON_POLICY}, hidden_sizes=[32], warmup_epochs=2
    )
    learner = learner_from_config(env, algo, 10)
    replay = replay_from_config(env, algo, seed=0, advantage=learner.advantage)
    sizes = []
    with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
        trials = [run_trial(env, learner.explore_policy) for _ in range(4)]
    for trial in trials[:3]:  # the warm-up's two epochs, then the first learning epoch
        replay.extend(trial)
        sizes.append(len(replay.forward_replay))
    replay.sample()
    replay.extend(trials[3])
    lengths = [int(valid_transitions(trial).shape[0]) for trial in trials]
    assert sizes == [sum(lengths[:1]), sum(lengths[:2]), sum(lengths[:3])]
    assert len(replay.forward_replay) == lengths[3]


@pytest.mark.slow  # 12 s on 2 loaded cores: out of the fast lane
def test_compiled_loss_takes_the_same_step_as_eager():
    # Three steps each: the later losses and the parameters (networks and targets) show
    # that the compiled loss's gradients move the networks as the eager loss's do.
    _, eager, batch = _learner_and_batch("dqn", "discrete")
    _, compiled, _ = _learner_and_batch("dqn", "discrete")
    compiled.compile = True
    for _ in range(3):
        expected, got = eager.update(batch.clone()), compiled.update(batch.clone())
        torch.testing.assert_close(got["loss"], expected["loss"])
    untrained = _learner_and_batch("dqn", "discrete")[1].loss.state_dict()
    moved = eager.loss.state_dict()
    assert any(not torch.equal(moved[key], untrained[key]) for key in moved)
    for key, value in compiled.loss.state_dict().items():
        torch.testing.assert_close(value, moved[key], msg=key)


def _snapshot(learner):
    """Copies of the actor, critic and target parameters of an actor-critic loss."""
    loss = learner.loss
    names = ("actor_network", "qvalue_network", "target_actor_network", "target_qvalue_network")
    return {name: getattr(loss, f"{name}_params").detach().clone() for name in names}


def _moved(before, after):
    return {name: not (before[name] == after[name]).all() for name in before}


def test_td3_updates_actor_and_targets_only_every_policy_delay_updates():
    _, learner, batch = _learner_and_batch("td3", "continuous")
    assert learner.policy_delay == 2
    start = _snapshot(learner)
    learner.update(batch)
    first = _snapshot(learner)
    assert _moved(start, first) == {
        "actor_network": False,
        "qvalue_network": True,
        "target_actor_network": False,
        "target_qvalue_network": False,
    }
    learner.update(batch)
    assert all(_moved(first, _snapshot(learner)).values())


def test_td3_returns_and_computes_its_actor_term_at_policy_updates_alone():
    _, learner, batch = _learner_and_batch("td3", "continuous")
    assert set(learner.update(batch)) == {"loss_qvalue"}
    assert set(learner.update(batch)) == {"loss_actor", "loss_qvalue"}
    assert set(learner.direct(batch, actor=False)) == {"loss_qvalue"}


def test_ddpg_updates_its_actor_and_targets_at_every_update():
    _, learner, batch = _learner_and_batch("ddpg", "continuous")
    params = learner.loss.actor_network_params.detach().clone()
    target = learner.loss.target_actor_network_params.detach().clone()
    learner.update(batch)
    assert not (params == learner.loss.actor_network_params).all()
    assert not (target == learner.loss.target_actor_network_params).all()
