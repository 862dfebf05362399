"""BackStep, batched, equals the reference back-step of one episode, segment by segment."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDictBase

from ber_torchrl.envs import BitFlipEnv
from ber_torchrl.transforms import BackStep
from ber_torchrl.transforms.back_step import reference_back_step
from tests.fakes import PointEnv

MASK = ("collector", "mask")


def point_env(rows: int) -> PointEnv:
    """PointEnv with a non-trivial time reversal and a state that records its start, so
    that both reach the twins; a wide goal, so that reversed episodes are cut early."""
    env = PointEnv(batch_size=(rows,), eps=0.6, max_steps=5)
    env.time_reversed = lambda state: state * torch.tensor([1.0, -1.0])
    env.with_episode_start = lambda state, start: state + 0.25 * start
    return env


def random_rows(env, steps: int, seed: int) -> TensorDictBase:
    """A row per env of the batch, ``steps`` random steps long, with several episodes (the
    env resets a row after its done), random padding at the end, holes and ``is_init`` cuts."""
    torch.manual_seed(seed)
    trajectory = env.rollout(steps, break_when_any_done=False)
    rows = env.batch_size[0]
    lengths = torch.randint(1, steps + 1, (rows,))
    mask = torch.arange(steps) < lengths.unsqueeze(-1)
    mask &= torch.rand(rows, steps) > 0.1  # holes mid-row
    mask[0, 0] = True  # at least one twin
    trajectory[MASK] = mask
    trajectory["is_init"] = (torch.rand(rows, steps, 1) < 0.1).to(torch.bool)
    return trajectory


def segments(trajectory: TensorDictBase) -> list[TensorDictBase]:
    """The forward episode segments, row by row: cut after a done, at an invalid step (which
    is dropped) and before an ``is_init``."""
    out = []
    for row in trajectory:
        done, valid = row["next", "done"].reshape(-1), row[MASK]
        is_init = row["is_init"].reshape(-1)
        current: list[int] = []
        for t in range(row.shape[0]):
            if current and (not valid[t] or is_init[t]):
                out.append(row[current])
                current = []
            if valid[t]:
                current.append(t)
            if current and done[t]:
                out.append(row[current])
                current = []
        if current:
            out.append(row[current])
    return out


ENVS = {
    "bitflip": lambda rows: BitFlipEnv(4, batch_size=rows),
    "point": point_env,
}
CASES = [
    (name, time_reversal, seed)
    for name in ENVS
    for time_reversal in (False, True)
    for seed in range(4)
]


@pytest.mark.parametrize(("env_name", "time_reversal", "seed"), CASES)
def test_backstep_equals_the_reference_on_each_episode_segment(env_name, time_reversal, seed):
    env = ENVS[env_name](3)
    trajectory = random_rows(env, steps=12, seed=seed)
    produced = BackStep(env, time_reversal=time_reversal).back_step(trajectory)
    expected = torch.cat(
        [reference_back_step(env, segment, time_reversal) for segment in segments(trajectory)]
    )
    assert produced.shape == expected.shape
    for key in expected.keys(True, True):
        assert torch.equal(produced[key], expected[key].to(produced[key].dtype)), key
