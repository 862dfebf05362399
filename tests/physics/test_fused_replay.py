"""The fused kernel's output, pinned to the bit: archived runs are replayed bit for bit.

``python train.py branch=<run> branch_epoch=N`` replays a run's first epochs and refuses to go
on when a metric differs, so a kernel change that moves one ulp breaks every archived run.
``fused_replay.json`` holds the end states (``float.hex``) that the kernel of issue 13 gave for
the inputs below, on x86-64 Linux (glibc's libm, FMA). It must not be regenerated: a change
that needs new values is a change of the physics, and the archived runs stop replaying.
"""

import json
from pathlib import Path

import pytest
import torch

from ber_torchrl.envs.physics.fused import fused_period
from ber_torchrl.envs.physics.params import WIRINGS
from ber_torchrl.envs.physics.pneumatic import PneumaticParams

FIXTURE = Path(__file__).with_name("fused_replay.json")
PERIODS, BATCH = 3, 4
#: name: (robot, dtype, dt). N = 48 segments but for the last two (55 and 24), whose sums
#: take the kernel's remainder paths.
CASES = {
    "per_actuator": ({}, torch.float64, 0.04),
    "per_actuator_float32": ({}, torch.float32, 0.04),
    "per_section": ({"wiring": WIRINGS["per_section"]}, torch.float64, 0.04),
    "forward_backward_friction": ({"mu_f": 0.1, "mu_b": 0.4}, torch.float64, 0.02),
    "sections_11_by_5": (
        {"wiring": WIRINGS["per_actuator"][:11], "segments_per_section": 5},
        torch.float64,
        0.02,
    ),
    "segments_24": ({"segments_per_section": 2}, torch.float64, 0.02),
}


def _grid(b: int, i: int, step: int, levels: int) -> float:
    """A value in [−1, 1] from integers only, so that the inputs are the same everywhere."""
    return ((step * b + 2 * i + 3) % levels - levels // 2) / (levels // 2)


def end_states(
    robot: dict,
    dtype: torch.dtype,
    dt: float,
    rows: range | list[int] = range(BATCH),
    strided: bool = False,
) -> torch.Tensor:
    """The state of robots ``rows`` after ``PERIODS`` periods of fixed actions (biases at
    ±b_m, 0 and between, both wave directions) from small poses and velocities; ``strided``:
    handed over as the env does, the first six columns of its [B, 8] state."""
    params = PneumaticParams(**robot)

    def grid(step: int, levels: int, scale: float, width: int, shift: int = 0) -> torch.Tensor:
        cells = [[scale * _grid(b + shift, i, step, levels) for i in range(width)] for b in rows]
        return torch.tensor(cells, dtype=dtype)

    state, b_a_pre = grid(7, 11, 0.05, 6), grid(5, 9, params.b_m, 2)
    for p in range(PERIODS):
        b_a = grid(3, 9, params.b_m, 2, shift=p)
        c = torch.tensor([1.0 if (b + p) % 2 == 0 else -1.0 for b in rows], dtype=dtype)
        if strided:
            state = torch.cat([state, torch.zeros_like(state[:, :2])], dim=-1)[:, :6]
        state = fused_period(b_a, b_a_pre, c, state, dt, params)
        b_a_pre = b_a
    return state


def _hex(state: torch.Tensor) -> list[list[str]]:
    return [[float(x).hex() for x in row] for row in state.tolist()]


@pytest.mark.parametrize("case", CASES)
def test_end_states_are_bit_identical_to_the_archived_kernel(case):
    expected = json.loads(FIXTURE.read_text())[case]
    assert _hex(end_states(*CASES[case])) == expected


def test_the_envs_strided_state_moves_as_a_contiguous_one():
    # numba compiles a kernel per input layout: the env's must give the archived numbers too.
    expected = json.loads(FIXTURE.read_text())["per_actuator_float32"]
    assert _hex(end_states(*CASES["per_actuator_float32"], strided=True)) == expected


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_a_robot_moves_the_same_alone_and_in_a_batch(dtype):
    robot, _, dt = CASES["per_actuator"]
    batch = end_states(robot, dtype, dt, rows=range(9))
    for b in range(9):
        assert torch.equal(end_states(robot, dtype, dt, rows=[b])[0], batch[b])
