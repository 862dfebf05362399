"""Convergence study of the snake simulator: step size dt, segments N and regularisation v_reg.

Quantity: the COM displacement |X̄(5T) − X̄(0)| after five actuation periods, float64, for
a fixed set of action sequences (straight c = ±1, steering biases, and random actions drawn
with a seeded generator, one new action per period). Writes markdown tables to
``docs/results/snake/convergence.md``.

    python -m ber_torchrl.validation.snake_convergence [--out docs/results/snake] [--wiring ...]
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import torch

from ber_torchrl.envs.physics.params import DEFAULT_WIRING, WIRINGS
from ber_torchrl.envs.physics.pneumatic import PneumaticParams, simulate_period

PERIODS = 5
SEED = 0
N_RANDOM = 12
DT_GRID = (1 / 10, 1 / 20, 1 / 25, 1 / 40, 1 / 50, 1 / 80, 1 / 100, 1 / 200)
TOLERANCE = 0.005  # relative change of D when dt is halved
ABS_TOLERANCE = 1e-3  # m: 1/30 of the goal radius ε


def action_sequences(n_random: int = N_RANDOM, seed: int = SEED) -> torch.Tensor:
    """[periods, B, 3] actions in kPa / sign: five fixed settings, then random ones."""
    fixed = torch.tensor(
        [
            [0.0, 0.0, 1.0],
            [0.0, 0.0, -1.0],
            [276.0, 0.0, 1.0],
            [0.0, -138.0, -1.0],
            [200.0, 200.0, 1.0],
        ],
        dtype=torch.float64,
    )
    g = torch.Generator().manual_seed(seed)
    rand = torch.rand(PERIODS, n_random, 3, generator=g, dtype=torch.float64) * 2 - 1
    rand[..., :2] *= 276.0
    rand[..., 2] = torch.where(rand[..., 2] >= 0, 1.0, -1.0)
    return torch.cat([fixed.expand(PERIODS, -1, -1), rand], dim=1)


def displacement(actions: torch.Tensor, dt: float, params: PneumaticParams) -> torch.Tensor:
    """|X̄(5T) − X̄(0)| [B] from rest at the origin, one action per period."""
    batch = actions.shape[1]
    pose = torch.zeros(batch, 3, dtype=torch.float64)
    velocity = torch.zeros_like(pose)
    previous = torch.zeros(batch, 2, dtype=torch.float64)
    for action in actions:
        out = simulate_period(action[:, :2], previous, action[:, 2], pose, velocity, dt, params)
        pose, velocity, previous = out.pose[-1], out.velocity[-1], action[:, :2]
    return torch.linalg.vector_norm(pose[:, :2], dim=-1)


def dt_table(
    actions: torch.Tensor, params: PneumaticParams
) -> tuple[str, float | None, float | None]:
    """The dt table, the largest dt within TOLERANCE and the largest within ABS_TOLERANCE."""
    rows = [
        "| dt (s) | median D (m) | max rel. change when dt is halved | max abs. change (mm) |",
        "|---|---|---|---|",
    ]
    chosen = chosen_abs = None
    for dt in DT_GRID:
        try:
            d, d_half = displacement(actions, dt, params), displacement(actions, dt / 2, params)
        except FloatingPointError as error:
            rows.append(f"| {dt:.4f} | unstable | {error} | |")
            continue
        change = float(((d - d_half).abs() / d_half).max())
        absolute = 1e3 * float((d - d_half).abs().max())
        rows.append(
            f"| {dt:.4f} | {float(d.median()):.5f} | {100 * change:.3f} % | {absolute:.3f} |"
        )
        if chosen is None and change < TOLERANCE:
            chosen = dt
        if chosen_abs is None and absolute < 1e3 * ABS_TOLERANCE:
            chosen_abs = dt
    return "\n".join(rows), chosen, chosen_abs


def sensitivity_table(actions: torch.Tensor, dt: float, name: str, values, base) -> str:
    reference = displacement(actions, dt, dataclasses.replace(base, **{name: values[-1]}))
    rows = [f"| {name} | median D (m) | max rel. difference to {name} = {values[-1]} |"]
    rows.append("|---|---|---|")
    for value in values:
        d = displacement(actions, dt, dataclasses.replace(base, **{name: value}))
        change = float(((d - reference).abs() / reference).max())
        rows.append(f"| {value} | {float(d.median()):.5f} | {100 * change:.2f} % |")
    return "\n".join(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("docs/results/snake"))
    parser.add_argument("--wiring", choices=sorted(WIRINGS), default=DEFAULT_WIRING)
    args = parser.parse_args()
    torch.set_num_threads(1)
    params = PneumaticParams(wiring=WIRINGS[args.wiring])
    actions = action_sequences()
    table, chosen, chosen_abs = dt_table(actions, params)
    fine = 1 / 200
    segments = sensitivity_table(actions, fine, "segments_per_section", (2, 4, 8, 16), params)
    v_reg = sensitivity_table(actions, fine, "v_reg", (0.01, 0.005, 0.0025, 0.00125), params)
    text = "\n\n".join(
        [
            "# Convergence of the snake simulator",
            f"Command: `python -m ber_torchrl.validation.snake_convergence --wiring {args.wiring}`",
            f"D = COM displacement after {PERIODS} periods, {actions.shape[1]} action sequences "
            f"(5 fixed, {N_RANDOM} random, seed {SEED}), float64, RK4, `{args.wiring}` robot "
            f"(N = {params.body.n_segments}, v_reg = {params.v_reg} m/s).",
            "## Step size",
            table,
            f"The largest dt with a relative change below {100 * TOLERANCE:.1f} %: "
            f"**{chosen if chosen is None else round(chosen, 4)} s**; with an absolute change "
            f"below {1e3 * ABS_TOLERANCE:.0f} mm (1/30 of the goal radius ε): "
            f"**{chosen_abs if chosen_abs is None else round(chosen_abs, 4)} s**.",
            f"## Segments per section (dt = {fine} s)",
            segments,
            f"## Friction regularisation speed v_reg (dt = {fine} s)",
            v_reg,
        ]
    )
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "convergence.md").write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
