"""BERReplay: R_f, R_b and the sampling strategy S_t (Algorithm 1), with TorchRL losses."""

from __future__ import annotations

import math

import pytest
import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.modules import MLP, QValueActor, ValueOperator
from torchrl.objectives import DDPGLoss, DQNLoss

from ber_torchrl.envs import BitFlipEnv
from ber_torchrl.replay import (
    BERReplay,
    Constant,
    make_backward_replay,
    make_her_replay,
    make_schedule,
)
from ber_torchrl.transforms import BackStep
from tests.fakes import PointEnv, padded


def make_ber(
    env,
    schedule=None,
    forward_replay=None,
    seed=0,
    episodes_per_epoch=1,
    count="episodes",
    distil_at=None,
    distil_trials=False,
) -> BERReplay:
    return BERReplay(
        forward_replay or TensorDictReplayBuffer(storage=LazyTensorStorage(1000)),
        make_backward_replay(env, 1000),
        schedule or Constant(0.5),
        episodes_per_epoch=episodes_per_epoch,
        count=count,
        generator=torch.Generator().manual_seed(seed),
        distil_at=distil_at,
        distil_trials=distil_trials,
    )


def bitflip_rows(n_bits=4, rows=3, steps=8, seed=0):
    torch.manual_seed(seed)
    return BitFlipEnv(n_bits, batch_size=rows, seed=seed).rollout(steps, break_when_any_done=False)


# -- extend ------------------------------------------------------------------------------


def test_extend_stores_real_transitions_in_forward_replay():
    ber, trajectory = make_ber(BitFlipEnv(4)), bitflip_rows()
    ber.extend(trajectory)
    stored = ber.forward_replay[:].exclude("index")
    assert (stored == trajectory.reshape(-1)).all()


def test_extend_stores_back_stepped_twins_in_backward_replay():
    env = BitFlipEnv(4)
    ber, trajectory = make_ber(env), bitflip_rows()
    ber.extend(trajectory)
    assert (ber.backward_replay[:].exclude("index") == BackStep(env).back_step(trajectory)).all()


def test_extend_drops_masked_steps_from_both_buffers():
    ber, row = make_ber(BitFlipEnv(4)), bitflip_rows(rows=1, steps=5)[0]
    ber.extend(padded(row, 8))
    assert len(ber.forward_replay) == len(ber.backward_replay) == 5
    assert ber.forward_replay[:]["collector", "mask"].all()


def test_extend_with_every_step_masked_stores_nothing():
    ber, row = make_ber(BitFlipEnv(4)), bitflip_rows(rows=1, steps=5)[0]
    row["collector", "mask"] = torch.zeros(5, dtype=torch.bool)
    ber.extend(row)
    assert len(ber) == 0


# -- schedule and backward trials -------------------------------------------------------


def test_set_epoch_sets_p_backward_from_the_schedule():
    ber = make_ber(BitFlipEnv(4), make_schedule("exponential"))
    ber.set_epoch(100)
    assert ber.p_backward == pytest.approx(0.5 * math.exp(-0.2))
    ber.set_epoch(2501)
    assert ber.p_backward == 0.0


def test_p_trial_defaults_to_p_backward():
    ber = make_ber(BitFlipEnv(4), make_schedule("linear", horizon=10))
    ber.set_epoch(5)
    assert ber.p_trial.item() == ber.p_backward == pytest.approx(0.25)


def test_backward_trials_run_with_probability_p_b():
    ber = make_ber(BitFlipEnv(4), Constant(0.3))
    runs = sum(int(ber.backward_trial_rows().sum()) for _ in range(4000))
    assert abs(runs - 1200) < 4.5 * math.sqrt(4000 * 0.3 * 0.7)


def test_backward_trials_are_reproducible_from_the_generator():
    a, b = make_ber(BitFlipEnv(4), seed=7), make_ber(BitFlipEnv(4), seed=7)
    draws = [[ber.backward_trial_rows().item() for _ in range(50)] for ber in (a, b)]
    assert draws[0] == draws[1]


# -- the paper's epoch is one episode -------------------------------------------------------

PAPER = make_schedule("exponential")  # Sec. III-C: 0.5·exp(−0.002 i), 0 after i = 2,500


@pytest.mark.parametrize("episode", [8, 800, 2000, 2496, 2504, 8000, 10_000])
def test_p_backward_of_an_8_env_run_follows_the_per_episode_curve(episode):
    ber = make_ber(BitFlipEnv(4), PAPER, episodes_per_epoch=8)
    ber.set_epoch(episode // 8)  # a 10,000-episode run: 1,250 epochs of 8 episodes
    assert ber.p_backward == PAPER(episode)


@pytest.mark.parametrize("epoch", [1, 100, 312, 313, 1250])
def test_each_of_the_8_episodes_of_an_epoch_draws_with_its_own_p_b(epoch):
    ber = make_ber(BitFlipEnv(4), PAPER, episodes_per_epoch=8)
    ber.set_epoch(epoch)
    expected = [PAPER(i) for i in range(8 * epoch - 7, 8 * epoch + 1)]
    torch.testing.assert_close(ber.p_trial, torch.tensor(expected))


def test_backward_trials_are_drawn_per_episode():
    ber = make_ber(BitFlipEnv(4), Constant(0.5), episodes_per_epoch=8)
    rows = torch.stack([ber.backward_trial_rows() for _ in range(200)])
    assert rows.shape == (200, 8) and 0 < rows.float().mean() < 1
    assert (rows.any(-1) & ~rows.all(-1)).any()  # some epochs run some but not all


def test_an_8_env_run_runs_as_many_backward_trials_as_the_paper_over_10000_episodes():
    ber = make_ber(BitFlipEnv(4), PAPER, episodes_per_epoch=8)
    runs = 0
    for epoch in range(1, 1251):
        ber.set_epoch(epoch)
        runs += int(ber.backward_trial_rows().sum())
    expected = sum(PAPER(i) for i in range(1, 10_001))  # ≈ 248
    assert abs(runs - expected) < 4.5 * math.sqrt(expected)


def test_counting_epochs_stretches_the_schedule_over_the_batch():
    ber = make_ber(BitFlipEnv(4), PAPER, episodes_per_epoch=8, count="epochs")
    ber.set_epoch(600)  # episode 4,800: the paper's schedule is 0 by then
    assert ber.p_backward == PAPER(600) > 0.15


def test_counting_epochs_draws_one_backward_trial_decision_for_the_whole_batch():
    ber = make_ber(BitFlipEnv(4), Constant(0.5), episodes_per_epoch=8, count="epochs")
    rows = torch.stack([ber.backward_trial_rows() for _ in range(50)])
    assert (rows.all(-1) | ~rows.any(-1)).all() and rows.any()


def test_unknown_count_is_an_error_naming_it():
    with pytest.raises(ValueError, match="count"):
        make_ber(BitFlipEnv(4), count="steps")


# -- sampling ----------------------------------------------------------------------------


@pytest.mark.parametrize("p", [0.1, 0.5, 0.9])
def test_minibatch_share_from_backward_replay_matches_p_backward(p):
    ber = make_ber(BitFlipEnv(4), Constant(p))
    ber.extend(bitflip_rows())
    n, batches = 64, 100
    from_backward = sum(int(ber.sample(n)["ber", "backward"].sum()) for _ in range(batches))
    total = n * batches
    # 4.5σ binomial band: a false failure about once in 150,000 runs.
    assert abs(from_backward - p * total) < 4.5 * math.sqrt(total * p * (1 - p))


def test_minibatches_mix_within_a_batch_not_only_whole_batches():
    ber = make_ber(BitFlipEnv(4), Constant(0.5))
    ber.extend(bitflip_rows())
    shares = {int(ber.sample(32)["ber", "backward"].sum()) for _ in range(20)}
    assert shares - {0, 16, 32}


def test_origin_mark_names_the_buffer_a_transition_came_from():
    ber = make_ber(BitFlipEnv(4), Constant(0.5))
    ber.extend(bitflip_rows())
    batch = ber.sample(64)
    for backward, replay in ((True, ber.backward_replay), (False, ber.forward_replay)):
        part = batch[batch["ber", "backward"] == backward]
        stored = replay[part["index"]]
        assert (stored.exclude("index") == part.exclude("index", "ber")).all()


@pytest.mark.parametrize("p", [0.0, 0.7])
def test_empty_backward_replay_or_zero_p_samples_all_from_forward_replay(p):
    ber = make_ber(BitFlipEnv(4), Constant(p))
    trajectory = bitflip_rows()
    if p:
        ber.forward_replay.extend(trajectory.reshape(-1))  # R_b left empty
    else:
        ber.extend(trajectory)
    assert not ber.sample(50)["ber", "backward"].any()


def test_sampling_two_empty_buffers_is_an_error():
    with pytest.raises(RuntimeError, match="empty"):
        make_ber(BitFlipEnv(4)).sample(8)


def test_backward_replay_without_back_step_is_an_error():
    plain = TensorDictReplayBuffer(storage=LazyTensorStorage(10))
    with pytest.raises(ValueError, match="BackStep"):
        BERReplay(plain, plain, Constant(0.5))


def test_schedule_value_outside_unit_interval_is_an_error_naming_it():
    with pytest.raises(ValueError, match="p_backward"):
        make_ber(BitFlipEnv(4), schedule=lambda epoch: 1.5)


# -- distillation at a success level (distil_at) --------------------------------------------


def _window(successes: int, episodes: int = 50) -> list[float]:
    return [1.0] * successes + [0.0] * (episodes - successes)


def _after(
    *windows: list[float], distil_at: float | None = 0.5, distil_trials: bool = False
) -> BERReplay:
    """A replay at P_{t,b} = 0.4 whose epochs 7, 8, … ended with ``windows``, in the next."""
    ber = make_ber(BitFlipEnv(4), Constant(0.4), distil_at=distil_at, distil_trials=distil_trials)
    for epoch, window in enumerate(windows, start=7):
        ber.set_epoch(epoch)
        ber.end_epoch(window)
    ber.set_epoch(7 + len(windows))
    return ber


def test_distil_at_stops_draws_from_the_epoch_after_the_window_reaches_it():
    ber = make_ber(BitFlipEnv(4), Constant(0.4), distil_at=0.5)
    ber.set_epoch(7)
    ber.end_epoch(_window(25))
    assert ber.p_backward == 0.4  # this epoch's minibatches are drawn already
    ber.set_epoch(8)
    assert ber.p_backward == 0.0


def test_distil_at_ignores_a_window_below_the_level():
    assert _after(_window(24)).p_backward == 0.4


def test_distil_at_waits_for_a_full_window_of_50_episodes():
    assert _after([1.0] * 8).p_backward == 0.4


def test_distillation_is_for_good_when_success_falls_again():
    assert _after(_window(50), _window(0)).p_backward == 0.0


def test_distillation_keeps_the_backward_trials_schedule():
    assert _after(_window(50)).p_trial.tolist() == [pytest.approx(0.4)]


def test_without_distil_at_the_schedule_alone_decides():
    assert _after(_window(50), distil_at=None).p_backward == 0.4


def test_distil_trials_ends_the_backward_trials_with_the_draws():
    handoff = _after(_window(50), distil_trials=True)
    assert (handoff.p_backward, handoff.p_trial.tolist()) == (0.0, [0.0])


def test_distil_trials_keeps_the_trials_until_the_gate():
    assert _after(_window(20), distil_trials=True).p_trial.tolist() == [pytest.approx(0.4)]


def test_distil_trials_without_distil_at_is_refused():
    with pytest.raises(ValueError, match="distil_trials needs distil_at"):
        make_ber(BitFlipEnv(4), distil_trials=True)


def test_distillation_survives_a_checkpoint():
    restored = make_ber(BitFlipEnv(4), Constant(0.4), distil_at=0.5)
    restored.load_state_dict(_after(_window(50)).state_dict())
    assert restored.distilled_at == 7 and restored.p_backward == 0.0


def test_a_checkpoint_from_before_distil_at_loads_as_not_distilled():
    ber = make_ber(BitFlipEnv(4), Constant(0.4))
    ber.set_epoch(7)
    state = ber.state_dict()
    del state["distilled_at"]
    restored = make_ber(BitFlipEnv(4), Constant(0.4), distil_at=0.5)
    restored.load_state_dict(state)
    assert restored.distilled_at is None and restored.p_backward == 0.4


# -- checkpoints ---------------------------------------------------------------------------


def test_state_dict_round_trip_restores_epoch_generator_and_buffers():
    ber = make_ber(BitFlipEnv(4), make_schedule("exponential"))
    ber.extend(bitflip_rows())
    ber.set_epoch(42)
    state = ber.state_dict()
    expected_draws = [ber.backward_trial_rows().item() for _ in range(20)]
    restored = make_ber(BitFlipEnv(4), make_schedule("exponential"), seed=99)
    restored.load_state_dict(state)
    assert restored.epoch == 42 and restored.p_backward == ber.p_backward
    assert [restored.backward_trial_rows().item() for _ in range(20)] == expected_draws
    assert (restored.backward_replay[:] == ber.backward_replay[:]).all()
    assert (restored.forward_replay[:] == ber.forward_replay[:]).all()


# -- the same objects with TorchRL's off-policy losses -------------------------------------


def one_step(loss_module, batch) -> float:
    losses = loss_module(batch)
    total = sum(value for key, value in losses.items() if key.startswith("loss"))
    optimiser = torch.optim.Adam(loss_module.parameters(), lr=1e-3)
    optimiser.zero_grad()
    total.backward()
    optimiser.step()
    return float(total.detach())


def test_dqn_loss_trains_on_a_ber_her_minibatch():
    env = BitFlipEnv(4)
    q_net = QValueActor(
        MLP(in_features=8, out_features=4, num_cells=[16]),
        in_keys=["observation"],
        spec=env.action_spec,
    )
    value_network = TensorDictSequential(env.goal_conditioner(), q_net)
    loss = DQNLoss(value_network, action_space=env.action_spec, delay_value=False)
    ber = make_ber(env, forward_replay=make_her_replay(env, 1000, her_ratio=0.5))
    ber.extend(bitflip_rows())
    torch.manual_seed(0)
    batch = ber.sample(32)
    assert batch["ber", "backward"].any() and not batch["ber", "backward"].all()
    before = [p.detach().clone() for p in loss.parameters()]
    loss_before = one_step(loss, batch)
    assert any(not torch.equal(a, b) for a, b in zip(before, loss.parameters(), strict=True))
    with torch.no_grad():
        loss_after = float(loss(batch)["loss"])
    assert loss_after < loss_before  # a step down the TD error of that minibatch


def test_ddpg_loss_trains_on_a_ber_minibatch_with_history():
    env = PointEnv(batch_size=(2,))
    conditioner = env.goal_conditioner()
    actor = TensorDictSequential(
        conditioner,
        TensorDictModule(
            torch.nn.Sequential(
                MLP(in_features=6, out_features=3, num_cells=[16]), torch.nn.Tanh()
            ),
            in_keys=["observation"],
            out_keys=["action"],
        ),
    )
    value = TensorDictSequential(
        conditioner,
        ValueOperator(
            MLP(in_features=9, out_features=1, num_cells=[16]), in_keys=["observation", "action"]
        ),
    )
    loss = DDPGLoss(actor, value, delay_actor=False, delay_value=False)
    ber = make_ber(env, Constant(0.5))
    torch.manual_seed(0)
    ber.extend(env.rollout(6, break_when_any_done=False))
    batch = ber.sample(16)
    assert batch["ber", "backward"].any() and not batch["ber", "backward"].all()
    assert math.isfinite(one_step(loss, batch))


def test_the_former_name_is_the_same_class():
    from ber_torchrl.replay import BERReplayBuffer

    assert BERReplayBuffer is BERReplay
