"""100,000 random-action periods of the soft snake, batched: no NaN/inf, bounded speeds.

    python benchmarks/physics_endurance.py [--periods 100000] [--batch 256] [--seed 0]

Prints a markdown table: periods simulated, non-finite states, the largest COM speed and
angular speed (spin, |dθ̄/dt|) seen, and the wall time. The test suite runs the same check
at 640 periods.
"""

from __future__ import annotations

import argparse
import math
import time

import torch
from torchrl.envs.utils import RandomPolicy

from ber_torchrl.envs.snake import SoftSnakeEnv


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--periods", type=int, default=100_000)
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--physics", default="fused", choices=("fused", "reference"))
    args = parser.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(args.seed)
    steps = math.ceil(args.periods / args.batch)
    env = SoftSnakeEnv(batch_size=args.batch, max_steps=steps, seed=args.seed, physics=args.physics)
    policy = RandomPolicy(env.action_spec)
    td = env.reset()
    non_finite, max_speed, max_spin = 0, 0.0, 0.0
    start = time.perf_counter()
    for _ in range(steps):
        td = env.step(policy(td))["next"]
        state = td["state"]
        non_finite += int((~torch.isfinite(state)).any(-1).sum())
        max_speed = max(max_speed, torch.linalg.vector_norm(state[:, 3:5], dim=-1).max().item())
        max_spin = max(max_spin, state[:, 5].abs().max().item())
    wall = time.perf_counter() - start
    print(
        "| periods | batch | non-finite states | max COM speed (m/s) | max spin (rad/s) "
        "| wall (s) |"
    )
    print("|---|---|---|---|---|---|")
    print(
        f"| {steps * args.batch:,} | {args.batch} | {non_finite} | {max_speed:.4f} | "
        f"{max_spin:.4f} | {wall:.0f} |"
    )


if __name__ == "__main__":
    main()
