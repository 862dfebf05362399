"""The fused kernel's output, pinned to the bit, and the same on every x86-64 CPU.

``python train.py branch=<run> branch_epoch=N`` replays a run's first epochs and refuses to go
on when a metric differs, so a kernel change that moves one ulp breaks every archived run.
``fused_replay.json`` holds the end states (``float.hex``) of the inputs below. It was made
once, when the kernel's sin and cos became :mod:`trig`'s (issue 33: the C library's differ
by CPU), by ``python -m tests.physics.test_fused_replay > tests/physics/fused_replay.json``;
a change that needs new values is a change of the physics, and the archived runs stop
replaying.
"""

import json
import os
import subprocess
import sys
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


def all_end_states() -> dict[str, list[list[str]]]:
    return {case: _hex(end_states(*CASES[case])) for case in CASES}


#: Ways another CPU would compile or dispatch: glibc without its AVX2 and FMA variants of the
#: maths functions (the names since glibc 2.33, then those before), numba for other targets.
DISPATCH = {
    "glibc_without_avx2_fma": {
        "GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX2,-FMA,-AVX2_Usable,-FMA_Usable"
    },
    "numba_generic": {"NUMBA_CPU_NAME": "generic"},
    "numba_haswell": {"NUMBA_CPU_NAME": "haswell"},
}


@pytest.mark.parametrize("case", CASES)
def test_end_states_are_bit_identical_to_the_fixture(case):
    expected = json.loads(FIXTURE.read_text())[case]
    assert _hex(end_states(*CASES[case])) == expected


@pytest.mark.parametrize("dispatch", DISPATCH)
def test_end_states_do_not_depend_on_the_cpu(dispatch):
    command = [sys.executable, "-m", "tests.physics.test_fused_replay"]
    root = Path(__file__).parents[2]
    env = {**os.environ, **DISPATCH[dispatch], "PYTHONPATH": str(root)}
    out = subprocess.run(command, cwd=root, env=env, capture_output=True, text=True, check=True)
    assert json.loads(out.stdout) == json.loads(FIXTURE.read_text())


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


if __name__ == "__main__":
    print(json.dumps(all_end_states(), indent=1))
