"""BackStep: back-stepped transitions (s_{t+1} ⊙ s_0, ã_t, r_{b,t}, s_t ⊙ s_0), Algorithm 1."""

from __future__ import annotations

import pytest
import torch
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from tensordict import TensorDict, TensorDictBase
from torchrl.data import (
    LazyTensorStorage,
    TensorDictReplayBuffer,
)
from torchrl.envs import EnvBase

from ber_torchrl.envs import BitFlipEnv
from ber_torchrl.transforms import BackStep
from tests.fakes import PointEnv, padded, point_policy_input

# -- helpers -----------------------------------------------------------------------------


def bits(text: str) -> torch.Tensor:
    return torch.tensor([int(c) for c in text])


def rollout(env: EnvBase, start: TensorDictBase, actions: list) -> TensorDictBase:
    """The trajectory from reset input ``start`` under the given actions, in TorchRL layout."""
    steps, td = [], env.reset(start)
    for action in actions:
        td["action"] = torch.as_tensor(action, dtype=env.action_spec.dtype)
        td = env.step(td)
        steps.append(td.clone())
        td = env.step_mdp(td)
    return torch.stack(steps)


def bitflip_episode(start: str, goal: str, actions: list[int]) -> TensorDictBase:
    env = BitFlipEnv(len(start), max_steps=len(actions))
    return rollout(env, TensorDict(state=bits(start), desired_goal=bits(goal)), actions)


def assert_same(actual: TensorDictBase, expected: TensorDictBase) -> None:
    assert set(actual.keys(True, True)) == set(expected.keys(True, True))
    for key in expected.keys(True, True):
        torch.testing.assert_close(actual[key], expected[key], msg=f"key {key}")


# -- every field, one episode -----------------------------------------------------------


def test_every_field_of_a_back_stepped_episode():
    # 000 -> 100 -> 110 -> 010, goal 111 (truncated): reversed 010 -> 110 -> 100 -> 000.
    env = BitFlipEnv(3)
    out = BackStep(env).back_step(bitflip_episode("000", "111", [0, 1, 0]))
    state = torch.stack([bits("010"), bits("110"), bits("100")])
    next_state = torch.stack([bits("110"), bits("100"), bits("000")])
    goal = bits("000").expand(3, 3)
    no, yes = torch.tensor([[False]] * 3), torch.tensor([[False], [False], [True]])
    expected = TensorDict(
        {
            "state": state,
            "achieved_goal": state,
            "desired_goal": goal,
            "observation": torch.cat([state, goal], -1).float(),
            "step_count": torch.tensor([[0], [1], [2]]),
            "action": torch.tensor([0, 1, 0]),
            "done": no,
            "terminated": no,
            "truncated": no,
            "next": {
                "state": next_state,
                "achieved_goal": next_state,
                "desired_goal": goal,
                "observation": torch.cat([next_state, goal], -1).float(),
                "step_count": torch.tensor([[1], [2], [3]]),
                "reward": torch.tensor([[-1.0], [-1.0], [0.0]]),
                "done": yes,
                "terminated": yes,
                "truncated": no,
            },
        },
        batch_size=[3],
    )
    assert_same(out, expected)


def test_revisiting_the_start_ends_the_reversed_episode_where_it_reaches_it():
    # 00 -> 10 -> 00 -> 01: the reversed trajectory 01 -> 00 already meets g_b = 00.
    out = BackStep(BitFlipEnv(2)).back_step(bitflip_episode("00", "11", [0, 0, 1]))
    torch.testing.assert_close(out["state"], bits("01")[None])
    assert out["next", "terminated"].flatten().tolist() == [True]
    assert out["next", "reward"].flatten().tolist() == [0.0]


def test_uncut_reversed_episodes_keep_the_twins_after_the_goal():
    out = BackStep(BitFlipEnv(2), cut_at_goal=False).back_step(
        bitflip_episode("00", "11", [0, 0, 1])
    )
    assert out["next", "terminated"].flatten().tolist() == [True, False, True]
    assert out["next", "reward"].flatten().tolist() == [0.0, -1.0, 0.0]


# -- segments: several episodes, batches, partial rows, masks ---------------------------


EPISODES = [("000", "110", [0, 1]), ("111", "000", [2, 0, 0]), ("010", "011", [2])]


def several_episodes() -> list[TensorDictBase]:
    """Episodes of different lengths that each end on done (terminated or truncated)."""
    return [bitflip_episode(*episode) for episode in EPISODES]


def separately(episodes: list[TensorDictBase]) -> TensorDictBase:
    step = BackStep(BitFlipEnv(3))
    return torch.cat([step.back_step(episode) for episode in episodes])


def test_episodes_in_a_row_are_back_stepped_as_if_alone():
    episodes = several_episodes()
    out = BackStep(BitFlipEnv(3)).back_step(torch.cat(episodes))
    assert_same(out, separately(episodes))


def test_each_episode_gets_its_own_start_as_goal():
    out = BackStep(BitFlipEnv(3)).back_step(torch.cat(several_episodes()))
    starts = [bits(start) for start, _, actions in EPISODES for _ in actions]
    torch.testing.assert_close(out["desired_goal"], torch.stack(starts))


def test_a_batch_of_rows_is_back_stepped_row_by_row():
    a, b, c = several_episodes()
    rows = torch.stack([torch.cat([a, c]), b])  # [2, 3]
    assert_same(BackStep(BitFlipEnv(3)).back_step(rows), separately([a, c, b]))


def test_padded_steps_under_the_mask_are_dropped():
    a, b, c = several_episodes()
    rows = torch.stack([padded(torch.cat([a, c]), 4), padded(b, 4)])
    out = BackStep(BitFlipEnv(3)).back_step(rows)
    expected = separately([a, c, b])
    expected["collector", "mask"] = torch.ones(expected.shape, dtype=torch.bool)
    assert_same(out, expected)


def test_a_row_starting_mid_episode_takes_its_first_state_as_start():
    episode = bitflip_episode("000", "111", [0, 1, 2])
    out = BackStep(BitFlipEnv(3)).back_step(episode[1:])  # starts at 100
    assert (out["desired_goal"] == bits("100")).all()
    assert out["next", "terminated"].flatten().tolist() == [False, True]


def test_a_row_ending_mid_episode_ends_its_reversed_episode_there():
    episode = bitflip_episode("000", "111", [0, 1, 2])
    out = BackStep(BitFlipEnv(3)).back_step(episode[:2])  # 000 -> 100 -> 110, not done
    torch.testing.assert_close(out["state"], torch.stack([bits("110"), bits("100")]))
    assert out["step_count"].flatten().tolist() == [0, 1]


def test_a_row_padded_before_its_done_ends_its_reversed_episode_at_its_last_step():
    # as TorchRL's split_trajs pads a trajectory that the batch's end cut
    cut = bitflip_episode("000", "111", [0, 1, 2])[:2]  # 000 -> 100 -> 110, not done
    out = BackStep(BitFlipEnv(3)).back_step(padded(cut, 4))
    torch.testing.assert_close(out["state"], torch.stack([bits("110"), bits("100")]))


def test_is_init_starts_a_new_episode_without_a_done():
    a, b = bitflip_episode("000", "111", [0, 1]), bitflip_episode("111", "000", [0, 1])
    a["next", "done"][-1] = False  # a reset the done flag does not show
    row = torch.cat([a, b])
    row["is_init"] = torch.tensor([[True], [False], [True], [False]])
    out = BackStep(BitFlipEnv(3)).back_step(row)
    torch.testing.assert_close(out["desired_goal"][2:], bits("111").expand(2, 3))
    assert out["is_init"].flatten().tolist() == [True, False, True, False]


def test_a_trajectory_without_time_dimension_is_an_error():
    with pytest.raises(ValueError, match="time dimension"):
        BackStep(BitFlipEnv(3)).back_step(bitflip_episode("000", "111", [0])[0])


# -- the history path ------------------------------------------------------------------


def point_episode(actions: list[list[float]]) -> TensorDictBase:
    env = PointEnv(max_steps=len(actions))
    start = TensorDict(state=torch.zeros(2), desired_goal=torch.full((2,), 9.0))
    return rollout(env, start, actions)


def test_history_is_rebuilt_for_reversed_time():
    a0, a1, a2 = [1.0, 0.0, 1.0], [0.0, 2.0, 1.0], [3.0, 0.0, -1.0]
    out = BackStep(PointEnv()).back_step(point_episode([a0, a1, a2]))
    e0, e1, e2, zero = [1.0, 0.0], [0.0, 2.0], [3.0, 0.0], [0.0, 0.0]
    # Reversed steps: ã_2 from s_3, then ã_1 from s_2, then ã_0 from s_1 (most recent first).
    assert out["action_history"].tolist() == [zero + zero, e2 + zero, e1 + e2]
    assert out["next", "action_history"].tolist() == [e2 + zero, e1 + e2, e0 + e1]


def test_back_step_action_comes_from_the_env():
    out = BackStep(PointEnv()).back_step(point_episode([[1.0, 0.0, 1.0], [0.0, 2.0, -1.0]]))
    assert out["action"].tolist() == [[0.0, 2.0, 1.0], [1.0, 0.0, -1.0]]


def test_policy_input_is_rebuilt_from_state_history_and_new_goal():
    out = BackStep(PointEnv()).back_step(point_episode([[1.0, 0.0, 1.0], [0.0, 2.0, 1.0]]))
    for td in (out, out["next"]):
        expected = point_policy_input(td["state"], td["action_history"], td["desired_goal"])
        torch.testing.assert_close(td["observation"], expected)


def test_history_stops_at_the_end_of_its_episode():
    first = point_episode([[1.0, 0.0, 1.0], [0.0, 2.0, 1.0]])
    second = point_episode([[5.0, 5.0, 1.0]])
    out = BackStep(PointEnv()).back_step(torch.cat([first, second]))
    assert out["action_history"][-1].tolist() == [0.0] * 4
    assert out["next", "action_history"][-1].tolist() == [5.0, 5.0, 0.0, 0.0]


def test_reversed_history_point_trajectory_is_a_real_env_trajectory():
    out = BackStep(PointEnv()).back_step(
        point_episode([[1.0, 0.0, 1.0], [0.0, 2.0, 1.0], [3.0, 1.0, -1.0]])
    )
    env = PointEnv(max_steps=3)
    start = TensorDict(state=out["state"][0], desired_goal=out["desired_goal"][0])
    replay = rollout(env, start, out["action"].tolist())
    for key in ("state", "action_history", "observation"):
        torch.testing.assert_close(replay["next", key], out["next", key])


# -- reversed episodes end at their goal ------------------------------------------------

# Two small steps that stay within ε = 0.05 of the start, then two that leave it.
LINGERING = [[0.01, 0.0, 1.0], [0.01, 0.0, 1.0], [1.0, 0.0, 1.0], [1.0, 0.0, 1.0]]


def test_a_trajectory_lingering_near_its_start_is_cut_at_the_first_twin_entering_the_goal():
    out = BackStep(PointEnv()).back_step(point_episode(LINGERING))
    # Reversed: 2.02 -> 1.02 -> 0.02, which is inside ε of s_0 = 0; 0.02 -> 0.01 -> 0 dropped.
    torch.testing.assert_close(out["next", "state"][:, 0], torch.tensor([1.02, 0.02]))
    assert out["next", "terminated"].flatten().tolist() == [False, True]


def test_no_kept_twin_starts_inside_the_goal_of_a_lingering_trajectory():
    out = BackStep(PointEnv()).back_step(point_episode(LINGERING))
    assert not out["terminated"].any()


def test_uncut_twins_of_a_lingering_trajectory_start_inside_the_goal():
    out = BackStep(PointEnv(), cut_at_goal=False).back_step(point_episode(LINGERING))
    assert out.shape == (4,) and out["terminated"].flatten().tolist() == [0, 0, 1, 1]


def test_a_cut_reversed_episode_is_a_real_env_episode_that_ends_at_its_goal():
    out = BackStep(PointEnv()).back_step(point_episode(LINGERING))
    env = PointEnv(max_steps=4)
    start = TensorDict(state=out["state"][0], desired_goal=out["desired_goal"][0])
    replay = rollout(env, start, out["action"].tolist())
    for key in ("state", "action_history", "observation", "step_count", "done"):
        torch.testing.assert_close(replay["next", key], out["next", key])


def test_cutting_keeps_each_of_several_episodes_apart():
    lingering, plain = point_episode(LINGERING), point_episode([[1.0, 0.0, 1.0]] * 2)
    out = BackStep(PointEnv()).back_step(torch.stack([torch.cat([lingering, plain])]))
    assert out["step_count"].flatten().tolist() == [0, 1, 0, 1]
    assert out["next", "done"].flatten().tolist() == [False, True, False, True]


# -- write-time transform and contract -------------------------------------------------


def test_extend_through_the_transform_stores_the_twins():
    episodes = several_episodes()
    replay = TensorDictReplayBuffer(
        storage=LazyTensorStorage(20), transform=BackStep(BitFlipEnv(3))
    )
    replay.extend(torch.cat(episodes))
    assert_same(replay[:].exclude("index"), separately(episodes))


def test_env_without_the_contract_is_an_error_naming_what_is_missing():
    class PlainEnv:
        state_key = "state"

    with pytest.raises(TypeError, match="back_step_action"):
        BackStep(PlainEnv())


# -- property: twins are real env transitions (bit flip) -------------------------------


def random_bitflip_rows(n_bits: int, rows: int, steps: int, seed: int) -> TensorDictBase:
    torch.manual_seed(seed)
    env = BitFlipEnv(n_bits, batch_size=rows, seed=seed)
    return env.rollout(steps, break_when_any_done=False)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    n_bits=st.integers(1, 5),
    rows=st.integers(1, 3),
    steps=st.integers(1, 12),
    seed=st.integers(0, 2**16),
)
def test_every_twin_is_a_real_bitflip_transition(n_bits, rows, steps, seed):
    twins = BackStep(BitFlipEnv(n_bits)).back_step(random_bitflip_rows(n_bits, rows, steps, seed))
    env = BitFlipEnv(n_bits, batch_size=twins.shape)
    given = TensorDict(
        state=twins["state"], desired_goal=twins["desired_goal"], batch_size=twins.shape
    )
    start = env.reset(given)
    stepped = env.step(start.set("action", twins["action"]))["next"]
    assert torch.equal(stepped["state"], twins["next", "state"])
    assert torch.equal(stepped["reward"], twins["next", "reward"])
    assert torch.equal(stepped["terminated"], twins["next", "terminated"])


@settings(max_examples=40, deadline=None)
@given(n_bits=st.integers(2, 5), steps=st.integers(1, 12), seed=st.integers(0, 2**16))
def test_back_stepping_twice_gives_the_original_transitions_back(n_bits, steps, seed):
    trajectory = random_bitflip_rows(n_bits, 1, steps, seed)[0]
    step, uncut = BackStep(BitFlipEnv(n_bits)), BackStep(BitFlipEnv(n_bits), cut_at_goal=False)
    twins = step.back_step(trajectory)
    # Well defined only when no reversed episode meets its goal early (no start revisited),
    # so that neither pass is cut.
    assume(twins.shape == uncut.back_step(trajectory).shape)
    again = step.back_step(twins)
    assume(again.shape == uncut.back_step(twins).shape)
    for key in ("state", ("next", "state"), "action"):
        assert torch.equal(again[key], trajectory[key])


def test_states_recording_their_start_get_the_reversed_episodes_start():
    episode = point_episode([[1.0, 0.0, 1.0], [0.0, 2.0, 1.0]])
    env = PointEnv()
    seen = []
    env.with_episode_start = lambda state, start: seen.append(start) or state
    BackStep(env).back_step(episode)
    last_state = episode["next", "state"][-1]
    assert len(seen) == 2 and all(torch.equal(s, last_state.expand_as(s)) for s in seen)
