"""Table I study, projected: the time of one 10,000-episode run per algorithm on this machine.

    python benchmarks/study_projection.py [--epochs 40] [--num-envs 8] [--physics fused]

Runs ``python train.py task=random_target algo=<a> epochs=<E> task.num_envs=<n> seed=0`` for
ppo, her, ddpg and ber, two at a time (as the 12-run study would run on two cores), reads
each run's ``metrics.csv`` and projects its mean wall time per epoch after the first (which
holds the one-off start-up) to 10,000 episodes. Early episodes mostly run to the 150-period
cap, later ones end at the target, so the projection is an upper bound. Prints a markdown
table and the total for 3 seeds × 4 algorithms, two runs at a time.
"""

from __future__ import annotations

import argparse
import csv
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ALGOS = ("ppo", "her", "ddpg", "ber")
EPISODES = 10_000
SEEDS = 3


def launch(algo: str, args: argparse.Namespace, out: Path) -> subprocess.Popen:
    overrides = [
        "task=random_target",
        f"algo={algo}",
        f"epochs={args.epochs}",
        f"task.num_envs={args.num_envs}",
        f"task.physics={args.physics}",
        "seed=0",
        f"hydra.run.dir={out / algo}",
    ]
    return subprocess.Popen(
        [sys.executable, str(ROOT / "train.py"), *overrides],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )


def seconds_per_epoch(run: Path) -> tuple[float, float]:
    """(mean wall seconds per epoch after the first, mean env steps per epoch)."""
    with open(run / "metrics.csv") as f:
        rows = list(csv.DictReader(f))
    wall = float(rows[-1]["wall_s"]) - float(rows[0]["wall_s"])
    steps = int(rows[-1]["env_steps"]) - int(rows[0]["env_steps"])
    return wall / (len(rows) - 1), steps / (len(rows) - 1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--epochs", type=int, default=40)
    parser.add_argument("--num-envs", type=int, default=8)
    parser.add_argument("--physics", default="fused", choices=("fused", "reference"))
    args = parser.parse_args()
    out = Path(tempfile.mkdtemp(prefix="study_projection_"))
    for pair in (ALGOS[:2], ALGOS[2:]):
        runs = [launch(algo, args, out) for algo in pair]
        for run in runs:
            if run.wait() != 0:
                raise SystemExit(f"a run failed: {run.args}")
    epochs_per_run = EPISODES / args.num_envs
    print(
        f"| algorithm | s/epoch ({args.num_envs} episodes) | periods/epoch "
        f"| projected run, {EPISODES:,} episodes |"
    )
    print("|---|---|---|---|")
    runs = {}
    for algo in ALGOS:
        per_epoch, steps = seconds_per_epoch(out / algo)
        runs[algo] = per_epoch * epochs_per_run
        print(f"| {algo} | {per_epoch:.2f} | {steps:,.0f} | {runs[algo] / 60:.1f} min |")
    total = SEEDS * sum(runs.values()) / 2
    print(f"| all {SEEDS * len(ALGOS)} runs, two at a time | | | **{total / 3600:.2f} h** |")
    print(f"(runs in {out})")


if __name__ == "__main__":
    main()
