"""Paired runs (issue 36, item 3): for a seed, every learner's forward trials start from the
same states with the same goals, whatever backward trials BER runs between them."""

from __future__ import annotations

import pytest
import torch

from ber_torchrl.algorithm import epoch_trials
from ber_torchrl.build import build_parts
from ber_torchrl.envs.protocols import Curriculum
from tests.conftest import make_config


def forward_starts(*overrides: str, epochs: int = 3) -> torch.Tensor:
    """The forward trials' start states and goals, epoch after epoch, as the loop runs them."""
    learner, replay, env = build_parts(make_config(*overrides, "seed=5"))
    starts = []
    for epoch in range(1, epochs + 1):
        replay.set_epoch(epoch)
        if isinstance(env, Curriculum):
            env.set_epoch(epoch)
        trajectory, figures = epoch_trials(env, learner.explore_policy, replay)
        assert figures.get("backward_trials", 0) in (0, env.batch_size.numel())
        starts.append(
            torch.cat([trajectory["state"][..., 0, :], trajectory["desired_goal"][..., 0, :]], -1)
        )
    return torch.stack(starts)


SNAKE = ("task=random_target", "task.max_steps=3", "task.num_envs=2")
FETCH = ("task=fetch_reach", "task.env.max_steps=3", "task.num_envs=2")
BACKWARD_EVERY_EPISODE = "algo.ber.p_trial=1.0"


def test_ddpg_and_ber_see_the_same_forward_starts_and_goals_on_the_snake():
    ddpg = forward_starts("algo=ddpg", *SNAKE)
    ber = forward_starts("algo=ber", BACKWARD_EVERY_EPISODE, *SNAKE)
    assert torch.equal(ddpg, ber)


def test_ddpg_and_ber_see_the_same_forward_starts_and_goals_on_fetch_reach():
    pytest.importorskip("gymnasium_robotics", reason="needs the robotics extra")
    ddpg = forward_starts("algo=ddpg", *FETCH)
    ber = forward_starts("algo=ber", BACKWARD_EVERY_EPISODE, *FETCH)
    assert torch.equal(ddpg, ber)


def test_unpaired_backward_trials_move_fetch_reachs_forward_goals():
    """What ``task.env.paired=false`` (runs saved before the key) does: the backward trials'
    resets draw from the gym's generator, so BER's forward goals differ from epoch 2."""
    pytest.importorskip("gymnasium_robotics", reason="needs the robotics extra")
    ddpg = forward_starts("algo=ddpg", *FETCH, "task.env.paired=false")
    ber = forward_starts("algo=ber", BACKWARD_EVERY_EPISODE, *FETCH, "task.env.paired=false")
    assert torch.equal(ddpg[0], ber[0]) and not torch.equal(ddpg[1:], ber[1:])
