"""Updates per second on a device (issue 23, item 5): DQN and DDPG at batch 256 and 4,096,
eager and with ``algo.compile``.

    python benchmarks/device_updates.py [--device cuda] [--repeats 5] [--updates 100] [--quick]

The learner and replay are the library's (``benchmarks/roofline.py``'s ``ours``: built as a
run builds them, at the study's sizes, hidden [256, 256], the replay filled with exploring
trials), with the env, and so the networks and replays, on ``--device``. The candidates are
timed in alternated rounds: a round times ``--updates`` updates of each in turn, closed by
a synchronisation of the device, so a cell is the median over ``--repeats`` rounds of
updates per second. ``compiled / eager`` is the median of the per-round ratios. The first
compiled update (the compilation) is in the untimed warm-up. ``--quick`` is a smoke run.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import time
from collections.abc import Callable

import torch
from roofline import SETTINGS, Algo, header, learner_config, ours

from ber_torchrl.envs import BitFlipEnv, SoftSnakeEnv

N_BITS, SNAKE_STEPS = 8, 20
ALGOS = (
    Algo("DQN, bit flip", "dqn", "uniform", "bitflip"),
    Algo("DDPG, snake", "ddpg", "uniform", "snake"),
)
BATCHES = (256, 4096)


def make_env(task: str, device: str):
    if task == "bitflip":
        return BitFlipEnv(N_BITS, device=device)
    return SoftSnakeEnv(task="fixed_target", max_steps=SNAKE_STEPS, device=device)


def candidate(algo: Algo, batch: int, compile: bool, device: str, trials: int) -> Callable:
    config = dataclasses.replace(learner_config(algo, SETTINGS[0]), batch_size=batch)
    config = dataclasses.replace(config, compile=compile)
    learner, replay = ours(make_env(algo.task, device), config, trials)
    return lambda: learner.update(replay.sample())


def timed(fns: dict, updates: int, repeats: int, warmup: int, sync: Callable) -> dict:
    for fn in fns.values():
        for _ in range(warmup):
            fn()
    sync()
    seconds: dict = {key: [] for key in fns}
    for round_ in range(repeats):
        for key, fn in fns.items():
            start = time.perf_counter()
            for _ in range(updates):
                fn()
            sync()
            seconds[key].append((time.perf_counter() - start) / updates)
        print(f"  round {round_ + 1}/{repeats}", file=sys.stderr)
    return seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    parser.add_argument("--repeats", type=int, default=5, help="alternated rounds")
    parser.add_argument("--updates", type=int, default=100, help="updates per candidate per round")
    parser.add_argument("--warmup", type=int, default=10, help="untimed updates per candidate")
    parser.add_argument("--no-compile", action="store_true", help="eager candidates alone")
    parser.add_argument("--quick", action="store_true", help="a smoke run: 2 rounds of 3 updates")
    args = parser.parse_args()
    if args.quick:
        args.repeats, args.updates, args.warmup = 2, 3, 2
    torch.set_num_threads(1)
    device = torch.device(args.device)
    sync = (lambda: torch.cuda.synchronize(device)) if device.type == "cuda" else (lambda: None)
    compiles = (False,) if args.no_compile else (False, True)
    trials = {"bitflip": 20 if args.quick else 200, "snake": 2 if args.quick else 10}
    fns = {
        (algo.title, batch, compile): candidate(
            algo, batch, compile, args.device, trials[algo.task]
        )
        for algo in ALGOS
        for batch in BATCHES
        for compile in compiles
    }
    started = header("python benchmarks/device_updates.py " + " ".join(sys.argv[1:]))
    seconds = timed(fns, args.updates, args.repeats, args.warmup, sync)
    name = torch.cuda.get_device_name(device) if device.type == "cuda" else "CPU, one thread"
    print(started)
    print(f"- device: {device} ({name})\n")
    print("| algorithm | batch | eager, updates/s | compiled, updates/s | compiled / eager |")
    print("|---|---|---|---|---|")
    for algo in ALGOS:
        for batch in BATCHES:
            eager = seconds[(algo.title, batch, False)]
            cells = [f"{1 / statistics.median(eager):,.0f}", "n/a", "n/a"]
            if not args.no_compile:
                compiled = seconds[(algo.title, batch, True)]
                ratio = statistics.median(e / c for e, c in zip(eager, compiled, strict=True))
                cells[1:] = [f"{1 / statistics.median(compiled):,.0f}", f"{ratio:.2f}"]
            print(f"| {algo.title} | {batch:,} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
