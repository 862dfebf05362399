"""Steering of the snake (paper Fig. 3F): COM paths, speed and turning rate against the biases.

Each setting holds one action (b_{a,1}, b_{a,2}, c) for ``--periods`` periods from the default
start. Speed = COM path length (period-to-period) over the last ``periods − 5`` periods / their
duration (the first five settle the gait; a turning robot's chord would understate it);
turning rate = change of θ̄ over the same periods / duration.

    python -m ber_torchrl.validation.snake_steering [--periods 30] [--wiring per_actuator]
"""

from __future__ import annotations

import argparse
import itertools
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import torch  # noqa: E402

from ber_torchrl.envs.physics import PneumaticParams  # noqa: E402
from ber_torchrl.envs.physics.params import DEFAULT_WIRING, WIRINGS  # noqa: E402
from ber_torchrl.envs.snake import SoftSnakeEnv  # noqa: E402
from ber_torchrl.envs.snake_state import heading  # noqa: E402

SETTLE = 5
LEVELS = (-1.0, -0.5, 0.0, 0.5, 1.0)
SHOWN = ((0.0, 0.0, 1.0), (0.5, 0.0, 1.0), (1.0, 0.0, 1.0), (-1.0, 0.0, 1.0), (0.0, 1.0, 1.0))


def run(actions: torch.Tensor, periods: int, params: PneumaticParams) -> torch.Tensor:
    """States [periods + 1, B, 8] under constant normalised actions [B, 3]."""
    env = SoftSnakeEnv(batch_size=actions.shape[0], max_steps=periods, params=params)
    td = env.reset()
    states = [td["state"]]
    for _ in range(periods):
        td["action"] = actions
        td = env.step(td)["next"]
        states.append(td["state"])
    return torch.stack(states)


def heading_changes(
    params: PneumaticParams, batch: int = 256, periods: int = 10, seed: int = 0
) -> torch.Tensor:
    """|Δθ̄| per period (rad) under uniform random actions, new each period."""
    env = SoftSnakeEnv(batch_size=batch, max_steps=periods, params=params)
    g = torch.Generator().manual_seed(seed)
    td = env.reset()
    changes = []
    for _ in range(periods):
        td["action"] = torch.rand(batch, 3, generator=g) * 2 - 1
        nxt = env.step(td)["next"]
        changes.append((heading(nxt["state"]) - heading(td["state"])).abs())
        td = nxt
    return torch.cat(changes)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--periods", type=int, default=30)
    parser.add_argument("--out", type=Path, default=Path("docs/results/snake"))
    parser.add_argument("--wiring", choices=sorted(WIRINGS), default=DEFAULT_WIRING)
    args = parser.parse_args()
    torch.set_num_threads(1)
    params = PneumaticParams(wiring=WIRINGS[args.wiring])
    grid = torch.tensor(list(itertools.product(LEVELS, LEVELS, (1.0, -1.0))))
    states = run(grid, args.periods, params)
    b_m = params.b_m
    duration = args.periods - SETTLE
    steps = torch.linalg.vector_norm(states[SETTLE + 1 :, :, :2] - states[SETTLE:-1, :, :2], dim=-1)
    speed = steps.sum(0) / duration
    turn = (states[-1, :, 2] - states[SETTLE, :, 2]) / duration

    rows = [
        "| b_a1 (kPa) | b_a2 (kPa) | c | speed (mm/s) | turning rate (deg/s) |",
        "|---|---|---|---|---|",
    ]
    for (b1, b2, c), v, w in zip(grid.tolist(), speed.tolist(), turn.tolist(), strict=True):
        rows.append(
            f"| {b1 * b_m:.0f} | {b2 * b_m:.0f} | {c:+.0f} | {1e3 * v:.2f} | {w * 57.2958:+.2f} |"
        )

    args.out.mkdir(parents=True, exist_ok=True)
    fig, (paths, rates) = plt.subplots(1, 2, figsize=(11, 4.5))
    for setting in SHOWN:
        i = next(j for j, row in enumerate(grid.tolist()) if tuple(row) == setting)
        label = f"b_a1={setting[0] * b_m:.0f}, b_a2={setting[1] * b_m:.0f}, c={setting[2]:+.0f}"
        paths.plot(states[:, i, 0], states[:, i, 1], label=label)
    paths.set(xlabel="x (m)", ylabel="y (m)", title=f"COM paths, {args.periods} periods")
    paths.axis("equal")
    paths.legend(fontsize=7)
    for b2 in LEVELS:
        mask = (grid[:, 1] == b2) & (grid[:, 2] == 1.0)
        rates.plot(grid[mask, 0] * b_m, turn[mask] * 57.2958, "o-", label=f"b_a2={b2 * b_m:.0f}")
    rates.set(xlabel="b_a1 (kPa)", ylabel="turning rate (deg/s)", title="turning rate, c = +1")
    rates.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(args.out / "steering.png", dpi=120)

    straight = (grid[:, 0] == 0) & (grid[:, 1] == 0)
    dtheta = heading_changes(params) * 57.2958
    fastest = turn.abs().argmax()
    q50, q95 = torch.quantile(dtheta, torch.tensor([0.5, 0.95])).tolist()
    text = "\n".join(
        [
            "# Steering (Fig. 3F)",
            "",
            "Command: `python -m ber_torchrl.validation.snake_steering "
            f"--periods {args.periods} --wiring {args.wiring}`",
            "",
            f"Robot: the `{args.wiring}` wiring (`ber_torchrl.envs.physics.params.WIRINGS`).",
            "",
            "Zero-bias (straight) speed: "
            + ", ".join(
                f"c = {c:+.0f}: {1e3 * v:.2f} mm/s, {57.2958 * w:+.2f} deg/s"
                for c, v, w in zip(
                    grid[straight, 2].tolist(),
                    speed[straight].tolist(),
                    turn[straight].tolist(),
                    strict=True,
                )
            )
            + ". Figure: `steering.png`.",
            "",
            f"Fastest turn under a constant bias: {57.2958 * turn[fastest].abs():.2f} deg/s "
            f"(b_a1 = {grid[fastest, 0] * b_m:.0f} kPa, b_a2 = {grid[fastest, 1] * b_m:.0f} kPa, "
            f"c = {grid[fastest, 2]:+.0f}); fastest speed {1e3 * speed.max():.2f} mm/s.",
            "",
            "Under uniform random actions, new each period "
            "(256 robots × 10 periods, generator seed 0) |Δθ̄| per period has median "
            f"{q50:.2f} deg, 95th percentile {q95:.2f} deg, max {dtheta.max():.2f} deg.",
            "",
            *rows,
        ]
    )
    (args.out / "steering.md").write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
