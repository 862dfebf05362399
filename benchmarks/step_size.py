"""RK4's step size for both wirings: the stability check at several dt, and the error against
a fine step.

    python benchmarks/step_size.py [--robots 64] [--periods 8]

Per wiring (``task.robot.wirings``: ``per_actuator``, the default, and ``per_section``): whether
:func:`fused.check_step_size` passes at dt = 1/25, 1/20, 1/16 and 1/12 s (``--robots`` ×
``--periods`` periods of extreme actions); then, with the fused kernel in float64, the COM
and heading errors after 10 random-action periods (64 robots, seed 0) at dt = 0.04 and 0.02 s
against dt = 0.005 s, and the fastest steady turn (constant extreme biases, last of 10
periods, dt = 0.04 s). Prints markdown tables.
"""

from __future__ import annotations

import argparse
import math

import torch

from ber_torchrl.envs.physics.fused import check_step_size, fused_period
from ber_torchrl.envs.physics.params import WIRINGS
from ber_torchrl.envs.physics.pneumatic import PneumaticParams


def run(params: PneumaticParams, actions: list[torch.Tensor], dt: float) -> tuple:
    """End state after the given actions [B, 3] per period, and the heading change of the
    last period."""
    state = torch.zeros(actions[0].shape[0], 6, dtype=torch.float64)
    previous = torch.zeros(actions[0].shape[0], 2, dtype=torch.float64)
    for action in actions:
        start = state[:, 2].clone()
        b_a = action[:, :2] * params.b_m
        c = torch.where(action[:, 2] >= 0, 1.0, -1.0).double()
        state, previous = fused_period(b_a, previous, c, state, dt, params), b_a
    return state, state[:, 2] - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, default=64)
    parser.add_argument("--periods", type=int, default=8)
    args = parser.parse_args()
    torch.set_num_threads(1)
    steps = (1 / 25, 1 / 20, 1 / 16, 1 / 12)
    print("| wiring | " + " | ".join(f"dt = {dt:.4g} s" for dt in steps) + " |")
    print("|---|" + "---|" * len(steps))
    for name, wiring in WIRINGS.items():
        cells = []
        for dt in steps:
            try:
                check_step_size(dt, PneumaticParams(wiring=wiring), args.periods, args.robots)
                cells.append("stable")
            except FloatingPointError as error:
                cells.append(
                    "unstable (" + str(error).split("perturbations ")[1].split(" ")[0] + ")"
                )
        print(f"| {name} | " + " | ".join(cells) + " |")

    g = torch.Generator().manual_seed(0)
    random = [torch.rand(64, 3, generator=g, dtype=torch.float64) * 2 - 1 for _ in range(10)]
    corners = torch.tensor([[1, 1], [1, -1], [-1, 1], [-1, -1], [1, 0], [0, 1], [-1, 0], [0, -1]])
    waves = torch.tensor([1.0] * 8 + [-1.0] * 8).unsqueeze(-1)
    steady = [torch.cat([corners.repeat(2, 1).double(), waves.double()], -1)] * 10
    print(
        "\n| wiring | dt (s) | max COM error (mm) | median COM travel (mm) "
        "| max heading error (°) | max heading turned (°) | fastest steady turn (°/s) |"
    )
    print("|---|---|---|---|---|---|---|")
    for name, wiring in WIRINGS.items():
        params = PneumaticParams(wiring=wiring)
        fine = run(params, random, 0.005)[0]
        turn = math.degrees(run(params, steady, 0.04)[1].abs().max().item() / params.period)
        for dt in (0.04, 0.02):
            end = run(params, random, dt)[0]
            com = 1e3 * (end[:, :2] - fine[:, :2]).norm(dim=-1).max().item()
            travel = 1e3 * fine[:, :2].norm(dim=-1).median().item()
            heading = math.degrees((end[:, 2] - fine[:, 2]).abs().max().item())
            turned = math.degrees(fine[:, 2].abs().max().item())
            cells = f"{com:.2f} | {travel:.1f} | {heading:.2f} | {turned:.0f} | {turn:.1f}"
            print(f"| {name} | {dt} | {cells} |")


if __name__ == "__main__":
    main()
