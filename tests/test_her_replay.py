"""HER through TorchRL's HERReplayBuffer, rewards and terminations from the env contract."""

from __future__ import annotations

import pytest
import torch
from torchrl.data import HERReplayBuffer

from ber_torchrl.envs import BitFlipEnv
from ber_torchrl.replay import make_her_replay, make_her_reward_fn

N_BITS = 6


def filled_her(her_ratio=1.0, strategy="future"):
    """A HER replay holding one row of several bit-flip episodes, and that row."""
    torch.manual_seed(0)
    env = BitFlipEnv(N_BITS, seed=0)
    row = env.rollout(40, break_when_any_done=False)
    replay = make_her_replay(env, 100, her_ratio=her_ratio, strategy=strategy)
    replay.extend(row)
    return env, replay, row


def episode_end(row, index: int) -> int:
    """The last step of ``index``'s episode; HER closes the row's unfinished one at its end."""
    done = row["next", "done"].flatten().clone()
    done[-1] = True
    return index + int(done[index:].int().argmax())


def test_reward_is_the_envs_reward_for_the_relabelled_goal():
    env, replay, _ = filled_her()
    batch = replay.sample(64)
    expected = env.compute_reward(
        batch["state"], batch["action"], batch["next", "state"], batch["desired_goal"]
    )
    torch.testing.assert_close(batch["next", "reward"], expected)


def test_terminated_and_done_are_recomputed_for_the_relabelled_goal():
    env, replay, _ = filled_her()
    batch = replay.sample(64)
    reached = env.goal_reached(batch["next", "achieved_goal"], batch["desired_goal"])
    assert torch.equal(batch["next", "terminated"], reached)
    assert torch.equal(batch["next", "done"], reached | batch["next", "truncated"])
    assert reached.any()


def test_future_goals_are_achieved_at_or_after_the_transitions_next_state():
    _, replay, row = filled_her()
    batch = replay.sample(64)
    achieved = row["next", "achieved_goal"]
    for goal, index in zip(batch["desired_goal"], batch["index"].tolist(), strict=True):
        future = achieved[index : episode_end(row, index) + 1]
        assert (future == goal).all(-1).any()


def test_final_goal_is_the_episodes_last_achieved_goal():
    _, replay, row = filled_her(strategy="final")
    batch = replay.sample(32)
    ends = [episode_end(row, index) for index in batch["index"].tolist()]
    torch.testing.assert_close(batch["desired_goal"], row["next", "achieved_goal"][ends])


def test_rows_beyond_her_ratio_keep_their_stored_goals_and_flags():
    _, replay, row = filled_her(her_ratio=0.5)
    batch = replay.sample(64)[32:]
    stored = row[batch["index"]]
    for key in ("desired_goal", ("next", "reward"), ("next", "terminated"), ("next", "done")):
        assert torch.equal(batch[key], stored[key])


@pytest.mark.parametrize("strategy", ["future", "final", "episode", "random"])
def test_goals_and_rewards_are_torchrls_own_relabelling_draw_for_draw(strategy):
    env, replay, _ = filled_her(her_ratio=0.5, strategy=strategy)
    reference = HERReplayBuffer(
        make_her_reward_fn(env),
        storage=replay._storage,
        her_ratio=0.5,
        strategy=strategy,
        goal_key=env.goal_key,
        achieved_goal_key=("next", env.achieved_goal_key),
    )
    torch.manual_seed(1)
    batch = replay.sample(64)
    torch.manual_seed(1)
    expected = reference.sample(64)
    for key in ("index", "desired_goal", ("next", "desired_goal"), ("next", "reward")):
        assert torch.equal(batch[key], expected[key])


def test_her_ratio_outside_unit_interval_is_an_error_naming_it():
    with pytest.raises(ValueError, match="her_ratio"):
        make_her_replay(BitFlipEnv(3), 10, her_ratio=1.5)


def test_env_without_the_contract_is_an_error_naming_what_is_missing():
    class PlainEnv:
        state_key = "state"

    with pytest.raises(TypeError, match="compute_reward"):
        make_her_reward_fn(PlainEnv())
