"""BitFlipEnv: specs, episode semantics, given starts, seeding and the reversible contract."""

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import check_env_specs

from ber_torchrl.envs import BitFlipEnv, check_reversible
from ber_torchrl.envs.reversible import REQUIRED_KEYS, REQUIRED_METHODS


def _step(env, td, bit):
    td["action"] = torch.full(env.batch_size, bit, dtype=torch.long)
    return env.step(td)["next"]


@pytest.mark.parametrize("batch_size", [(), (5,)])
def test_specs_pass_check_env_specs(batch_size):
    check_env_specs(BitFlipEnv(6, batch_size=batch_size, seed=0))


def test_reaching_the_goal_terminates_with_reward_zero():
    env = BitFlipEnv(4)
    td = env.reset(
        TensorDict(
            {"state": torch.tensor([0, 0, 0, 0]), "desired_goal": torch.tensor([0, 0, 1, 0])}
        )
    )
    out = _step(env, td, 2)
    assert out["reward"].item() == 0.0
    assert out["terminated"].item() and out["done"].item() and not out["truncated"].item()


def test_reward_is_minus_one_while_the_goal_is_not_reached():
    env = BitFlipEnv(4)
    td = env.reset(
        TensorDict(
            {"state": torch.tensor([0, 0, 0, 0]), "desired_goal": torch.tensor([1, 1, 0, 0])}
        )
    )
    out = _step(env, td, 0)
    assert out["reward"].item() == -1.0 and not out["done"].item()


def test_truncated_after_n_steps():
    env = BitFlipEnv(3)
    td = env.reset(
        TensorDict({"state": torch.tensor([0, 0, 0]), "desired_goal": torch.tensor([1, 1, 1])})
    )
    flags = []
    for _ in range(3):
        td = _step(env, td, 0)  # flipping bit 0 back and forth never reaches the goal
        flags.append(td["truncated"].item())
    assert flags == [False, False, True] and not td["terminated"].item()


def test_max_steps_sets_the_truncation_horizon():
    # Flipping bit 0 over and over never reaches a goal two bits away: only truncation ends
    # the episode, after max_steps = 5 steps (not the default n = 3).
    env = BitFlipEnv(3, max_steps=5)
    start = TensorDict({"state": torch.tensor([0, 0, 0]), "desired_goal": torch.tensor([0, 1, 1])})
    rollout = env.rollout(
        10,
        lambda td: td.set("action", torch.tensor(0)),
        auto_reset=False,
        tensordict=env.reset(start),
        break_when_any_done=True,
    )
    truncated, terminated = rollout["next", "truncated"], rollout["next", "terminated"]
    assert rollout.shape[-1] == 5 and truncated[-1].all() and not truncated[:-1].any()
    assert not terminated.any()


def test_given_start_and_goal_are_honoured():
    env = BitFlipEnv(5, batch_size=(2,), seed=3)
    start = torch.tensor([[1, 0, 1, 0, 1], [0, 0, 0, 0, 1]])
    goal = torch.tensor([[0, 0, 0, 0, 0], [1, 1, 1, 1, 1]])
    td = env.reset(TensorDict({"state": start, "desired_goal": goal}, batch_size=[2]))
    assert torch.equal(td["state"], start) and torch.equal(td["desired_goal"], goal)
    assert torch.equal(td["achieved_goal"], start)


def test_partial_reset_draws_a_fresh_start():
    env = BitFlipEnv(16, batch_size=(2,), seed=0)
    td = env.reset()
    again = env.reset(td.clone().set("_reset", torch.tensor([[True], [False]])))
    assert not torch.equal(again["state"][0], td["state"][0])
    assert torch.equal(again["state"][1], td["state"][1])


def test_observation_is_state_concatenated_with_goal():
    env = BitFlipEnv(4, seed=1)
    td = env.reset()
    assert torch.equal(td["observation"], torch.cat([td["state"], td["desired_goal"]]).float())


def test_same_seed_gives_the_same_rollout():
    first = BitFlipEnv(8, batch_size=(3,), seed=7).reset()
    second = BitFlipEnv(8, batch_size=(3,), seed=7).reset()
    third = BitFlipEnv(8, batch_size=(3,), seed=8).reset()
    assert torch.equal(first["state"], second["state"])
    assert not torch.equal(first["state"], third["state"])


def test_compute_reward_equals_the_reward_of_step():
    env = BitFlipEnv(3, batch_size=(64,), seed=2)
    rollout = env.rollout(3, break_when_any_done=False)
    recomputed = env.compute_reward(
        rollout["state"], rollout["action"], rollout["next", "state"], rollout["desired_goal"]
    )
    assert torch.equal(recomputed, rollout["next", "reward"])


def test_back_step_action_undoes_the_step():
    env = BitFlipEnv(6, batch_size=(8,), seed=4)
    td = env.reset()
    td["action"] = env.action_spec.rand()
    transition = env.step(td)
    back = transition["next"].clone()
    back["action"] = env.back_step_action(transition)
    assert torch.equal(env.step(back)["next", "state"], td["state"])


def test_backward_start_swaps_start_and_goal():
    env = BitFlipEnv(6, batch_size=(4,), seed=5)
    td = env.reset()
    swapped = env.reset(env.backward_start(td))
    assert torch.equal(swapped["state"], td["desired_goal"])
    assert torch.equal(swapped["desired_goal"], td["state"])


def test_bitflip_honours_the_reversible_contract():
    env = BitFlipEnv(3)
    assert check_reversible(env) is env


@pytest.mark.parametrize("member", [*REQUIRED_METHODS, *REQUIRED_KEYS])
def test_an_env_missing_a_member_of_the_contract_is_refused_naming_it(member):
    env = BitFlipEnv(3)
    setattr(env, member, None)  # shadows the method or key of the class
    with pytest.raises(TypeError, match=f"missing {member}$"):
        check_reversible(env)


def test_an_env_with_a_history_but_no_history_entry_is_refused():
    class WithHistory(BitFlipEnv):
        history_length = 2

    with pytest.raises(TypeError, match="missing history_entry$"):
        check_reversible(WithHistory(3))


def test_object_without_the_contract_is_named_in_the_error():
    with pytest.raises(TypeError, match="missing back_step_action"):
        check_reversible(object())


@pytest.mark.parametrize(
    "kwargs, key", [({"n_bits": 0}, "n_bits"), ({"n_bits": 3, "max_steps": 0}, "max_steps")]
)
def test_bad_sizes_are_rejected_by_name(kwargs, key):
    with pytest.raises(ValueError, match=key):
        BitFlipEnv(**kwargs)


@pytest.mark.parametrize(
    "action, message",
    [
        (torch.tensor(2.5), "integer bit indices in \\[0, 4\\), got \\[2.5\\]"),
        (torch.tensor(-1), "in \\[0, 4\\), got \\[-1\\]"),
        (torch.tensor(4), "in \\[0, 4\\), got \\[4\\]"),
        (torch.tensor([1, 2]), "of shape \\(\\), got shape \\(2,\\)"),
    ],
)
def test_bad_action_raises_naming_the_argument(action, message):
    env = BitFlipEnv(4, seed=0)
    td = env.reset()
    td["action"] = action
    with pytest.raises(ValueError, match="'action' must be .*" + message):
        env.step(td)
