"""What ``reproducible=true`` costs: the same short runs with and without it, alternated.

Each round trains each run once as this machine dispatches and once pinned
(``origin.PINNED_DISPATCH``), in alternating order; the table gives each run's median
training time (its ``summary.json`` ``wall_s``, start-up aside) and the ratio pinned/own.

    python benchmarks/pinned_dispatch.py [--rounds 3]
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
from pathlib import Path

from ber_torchrl.validation.cpu_dispatch import train

RUNS = {
    "bitflip_dqn": ["algo=dqn", "task=bitflip", "task.n_bits=8", "epochs=150"],
    "snake_ddpg": [
        "algo=ddpg",
        "task=fixed_target",
        "task.target=[0,0.1]",
        "task.max_steps=10",
        "epochs=30",
    ],
}


def wall(run: list[str], run_dir: Path, pinned: bool) -> float:
    extra = ["eval_episodes=0", *(["reproducible=true"] if pinned else [])]
    train(run, run_dir, {}, extra)
    return json.loads((run_dir / "summary.json").read_text())["wall_s"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    out = Path(tempfile.mkdtemp(prefix="pinned_dispatch_"))
    print(f"pinned_dispatch: {args.rounds} rounds, runs in {out}", flush=True)
    print("| run | own dispatch, s | pinned, s | pinned / own |\n|---|---|---|---|")
    for name, run in RUNS.items():
        times: dict[bool, list[float]] = {False: [], True: []}
        for i in range(args.rounds):
            for pinned in (False, True) if i % 2 == 0 else (True, False):
                times[pinned].append(wall(run, out / f"{name}_{i}_{pinned}", pinned))
        own, pin = statistics.median(times[False]), statistics.median(times[True])
        print(f"| {name} | {own:.1f} | {pin:.1f} | {pin / own:.2f} |", flush=True)


if __name__ == "__main__":
    main()
