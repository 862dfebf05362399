"""An epoch's trials on the snake against P_b: every row simulated, or the drawn rows alone.

    python benchmarks/backward_trials.py [--epochs 6] [--rounds 3] [--num-envs 8]

B snakes (``random_target``, the 150-period cap) run a forward trial from fresh starts under
DDPG's exploring policy, untrained, so that every episode runs to the cap; then, where P_b's
draw names a row, a backward trial from the goals (Algorithm 1, line 19), by two paths on
the same draws:

* ``masked``: every row of the batch, the rows not drawn masked out afterwards (the loop
  before issue 23, item 3);
* ``drawn rows``: ``run_trial(..., rows)``, the rows not drawn left out of every step (the
  loop after it).

One thread. Each epoch runs by both paths back to back, in alternating order, so that load
from other processes hits both alike; a cell is the median over the rounds of the mean wall
time of an epoch's trials, and the ratio the median of the rounds' ratios.
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from ber_torchrl.build import learner_from_config
from ber_torchrl.config import AlgoConfig
from ber_torchrl.envs.snake import SoftSnakeEnv
from ber_torchrl.trials import run_trial

P_BACKWARD = (0.1, 0.5, 1.0)
PATHS = ("masked", "drawn rows")


def epoch_seconds(env: SoftSnakeEnv, policy, rows: torch.Tensor, path: str) -> float:
    """Wall seconds of one epoch's trials by ``path``, ``rows`` ([B] bool) P_b's draw."""
    start = time.perf_counter()
    forward = run_trial(env, policy)
    if rows.any():
        back = env.backward_start(forward[..., 0])
        run_trial(env, policy, back, rows if path == "drawn rows" else None)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--epochs", type=int, default=6, help="epochs per path, P_b and round")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--num-envs", type=int, default=8)
    args = parser.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    env = SoftSnakeEnv(batch_size=args.num_envs, task="random_target", seed=0)
    policy = learner_from_config(env, AlgoConfig(name="ddpg"), 1).explore_policy
    generator = torch.Generator().manual_seed(0)
    draws = {p: torch.rand(args.epochs, args.num_envs, generator=generator) < p for p in P_BACKWARD}
    times = {(p, path): [] for p in P_BACKWARD for path in PATHS}
    with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
        run_trial(env, policy)  # the kernel's compilation, outside the timing
        for _ in range(args.rounds):
            for p in P_BACKWARD:
                seconds = dict.fromkeys(PATHS, 0.0)
                for epoch, rows in enumerate(draws[p]):
                    for path in PATHS if epoch % 2 == 0 else PATHS[::-1]:
                        seconds[path] += epoch_seconds(env, policy, rows, path)
                for path in PATHS:
                    times[p, path].append(seconds[path] / args.epochs)
    b = args.num_envs
    print(
        f"| P_b | rows simulated per epoch, masked → drawn rows (B = {b}) "
        "| masked, ms per epoch | drawn rows, ms per epoch | drawn rows / masked |"
    )
    print("|---|---|---|---|---|")
    for p in P_BACKWARD:
        any_drawn = draws[p].any(-1).float().mean().item()
        drawn = draws[p].sum(-1).float().mean().item()
        masked, rows = (times[p, path] for path in PATHS)
        ratio = statistics.median(r / m for m, r in zip(masked, rows, strict=True))
        cells = [f"{b * (1 + any_drawn):.1f} → {b + drawn:.1f}"]
        cells += [f"{1e3 * statistics.median(t):.0f}" for t in (masked, rows)]
        print(f"| {p} | {' | '.join(cells)} | {ratio:.2f} |")


if __name__ == "__main__":
    main()
