"""BER's twins beyond the paper's construction (issue 36): time-reversed states, and goals
drawn later along the reversed episode (``algo.ber.twin_goal``)."""

from __future__ import annotations

import torch
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

from ber_torchrl.config import BERConfig
from ber_torchrl.envs import BitFlipEnv
from ber_torchrl.replay import BERReplay, make_backward_replay
from ber_torchrl.replay.schedules import Constant
from ber_torchrl.transforms import BackStep
from tests.fakes import PointEnv

SIGN = torch.tensor([1.0, -1.0])  # the fake's second coordinate plays a velocity


class MovingPoint(PointEnv):
    """PointEnv whose state's second entry is a velocity (negated by time reversal); f records
    the states it read."""

    def time_reversed(self, state):
        return state * SIGN

    def back_step_action(self, transition):
        self.read = (transition["state"].clone(), transition["next", "state"].clone())
        return super().back_step_action(transition)


def walk(env, steps=6, seed=0):
    """One episode of random steps from the origin, goal out of reach (no cut but at s_0)."""
    torch.manual_seed(seed)
    start = TensorDict(state=torch.zeros(2), desired_goal=torch.full((2,), 50.0))
    env.max_steps = steps
    td, out = env.reset(start), []
    for _ in range(steps):
        td["action"] = torch.cat([torch.rand(2) + 0.5, torch.ones(1)])  # distinct states
        td = env.step(td)
        out.append(td.clone())
        td = env.step_mdp(td)
    return torch.stack(out)


def test_time_reversal_sees_both_states_of_every_twin_running_backwards():
    env = MovingPoint()
    episode = walk(env)
    plain = BackStep(env, cut_at_goal=False).back_step(episode)
    reversed_ = BackStep(env, cut_at_goal=False, time_reversal=True).back_step(episode)
    for key in ("state", ("next", "state")):
        torch.testing.assert_close(reversed_[key], plain[key] * SIGN)


def test_without_time_reversal_the_twins_keep_the_forward_states():
    env = MovingPoint()
    episode = walk(env)
    twins = BackStep(env, cut_at_goal=False).back_step(episode)
    torch.testing.assert_close(twins["state"], episode["next", "state"].flip(0))


def test_f_reads_the_time_reversed_states():
    env = MovingPoint()
    episode = walk(env)
    BackStep(env, cut_at_goal=False, time_reversal=True).back_step(episode)
    torch.testing.assert_close(env.read[0], episode["state"].flip(0) * SIGN)
    torch.testing.assert_close(env.read[1], episode["next", "state"].flip(0) * SIGN)


def test_a_future_twin_goal_is_an_achieved_goal_later_along_its_reversed_episode():
    env = MovingPoint()
    episode = walk(env, steps=8)
    twins = BackStep(env, cut_at_goal=False, future_share=1.0).back_step(episode)
    states = episode["state"]  # s_0 … s_7; twin k arrives at s_{7−k}
    for k, goal in enumerate(twins["desired_goal"]):
        later = states[: 8 - k]  # s_{7−k} and the states after it in reversed time
        assert (later == goal).all(-1).any(), f"twin {k}: {goal} is not later along its episode"
    assert not (twins["desired_goal"] == states[0]).all(), "every goal is s_0: not future"


def test_a_future_twin_goal_gets_the_envs_reward_and_goal_test():
    env = MovingPoint()
    twins = BackStep(env, cut_at_goal=False, future_share=1.0).back_step(walk(env, steps=8))
    goal, s_from, s_to = twins["desired_goal"], twins["state"], twins["next", "state"]
    torch.testing.assert_close(
        twins["next", "reward"], env.compute_reward(s_from, twins["action"], s_to, goal)
    )
    assert torch.equal(twins["next", "terminated"], env.goal_reached(s_to, goal))
    assert twins["next", "terminated"][-1], "the last twin arrives at s_0, its only goal"


def test_future_goals_are_drawn_within_the_reversed_episode_that_the_cut_keeps():
    # 00 -> 10 -> 00 -> 01: the reversed episode 01 -> 00 ends at once at g_b = s_0 = 00.
    env = BitFlipEnv(2, max_steps=3)
    td = env.reset(TensorDict(state=torch.tensor([0, 0]), desired_goal=torch.tensor([1, 1])))
    steps = []
    for action in (0, 0, 1):
        td["action"] = torch.tensor(action)
        td = env.step(td)
        steps.append(td.clone())
        td = env.step_mdp(td)
    twins = BackStep(env, future_share=1.0).back_step(torch.stack(steps))
    assert twins.shape[0] == 1 and twins["desired_goal"].tolist() == [[0, 0]]


def test_twin_goal_names_the_share_of_future_goals():
    shares = {
        goal: BERConfig(twin_goal=goal, future_share=0.3).future_goal_share()
        for goal in ("start", "future", "mix")
    }
    assert shares == {"start": 0.0, "future": 1.0, "mix": 0.3}


def test_a_mix_gives_about_its_share_of_twins_a_future_goal():
    env = MovingPoint()
    episodes = torch.stack([walk(env, steps=8, seed=seed) for seed in range(50)])
    twins = BackStep(env, cut_at_goal=False, future_share=0.3).back_step(episodes)
    # a future goal is s_0 w.p. 1/(t+1); the twins' share off s_0 is 0.3·E[t/(t+1)]
    t = torch.arange(8.0)
    expected = 0.3 * (t / (t + 1)).mean().item()
    off_start = (twins["desired_goal"] != 0).any(-1).double().mean().item()
    assert abs(off_start - expected) < 0.06


def _ber(env, **kwargs):
    return BERReplay(
        TensorDictReplayBuffer(storage=LazyTensorStorage(1000)),
        make_backward_replay(env, 1000, cut_at_goal=False, **kwargs),
        Constant(0.5),
    )


def test_twins_top_goal_is_the_share_of_r_bs_twins_on_the_most_common_goal():
    env = MovingPoint()
    start, future = _ber(env), _ber(env, future_share=1.0)
    for seed in range(4):  # every episode starts at the origin
        for ber in (start, future):
            ber.extend(walk(env, steps=8, seed=seed))
    assert start.epoch_figures()["twins_top_goal"] == 1.0
    assert future.epoch_figures()["twins_top_goal"] < 0.5
