"""Table I study, projected: the time of one 10,000-episode run per algorithm on this machine.

    python benchmarks/study_projection.py [--epochs 40] [--num-envs 8] [--physics fused]

Runs ``python train.py task=random_target algo=<a> epochs=<E> task.num_envs=<n> seed=0`` for
ppo, her, ddpg and ber, two at a time (as the 12-run study would run on two cores), reads
each run's ``metrics.csv`` and projects its mean wall time per epoch after the first (which
holds the one-off start-up) to 10,000 episodes. The warm-up epochs only run trials, so they
tell how much of an epoch the trials (physics, policy, TensorDict) take. Early episodes
mostly run to the 150-period cap, later ones end at the target, so the projection is an
upper bound. Prints a markdown table and the total for 3 seeds × 4 algorithms, two at a time.
"""

from __future__ import annotations

import argparse
import csv
import subprocess
import sys
import tempfile
from pathlib import Path

from omegaconf import OmegaConf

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


def epoch_times(run: Path) -> tuple[float, float | None, float]:
    """(wall s per epoch after the first, of it the trials alone, periods per epoch).

    The trials alone are the mean of the warm-up epochs after the first (no updates yet);
    None where the run has fewer than two warm-up epochs (PPO updates from epoch 0).
    """
    with open(run / "metrics.csv") as f:
        rows = list(csv.DictReader(f))
    wall = [float(row["wall_s"]) for row in rows]
    warmup = OmegaConf.load(run / "config.yaml").algo.warmup_epochs
    per_epoch = (wall[-1] - wall[0]) / (len(rows) - 1)
    trials = (wall[warmup - 1] - wall[0]) / (warmup - 1) if warmup >= 2 else None
    periods = (int(rows[-1]["env_steps"]) - int(rows[0]["env_steps"])) / (len(rows) - 1)
    return per_epoch, trials, periods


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
        f"| algorithm | s/epoch ({args.num_envs} episodes) | of it trials (warm-up epochs) "
        f"| periods/epoch | projected run, {EPISODES:,} episodes |"
    )
    print("|---|---|---|---|---|")
    runs = {}
    for algo in ALGOS:
        per_epoch, trials, periods = epoch_times(out / algo)
        runs[algo] = per_epoch * epochs_per_run
        share = "–" if trials is None else f"{trials:.2f} ({100 * trials / per_epoch:.0f} %)"
        cells = f"{per_epoch:.2f} | {share} | {periods:,.0f} | {runs[algo] / 60:.0f} min"
        print(f"| {algo} | {cells} |")
    total = SEEDS * sum(runs.values()) / 2
    print(f"| all {SEEDS * len(ALGOS)} runs, two at a time | | | | **{total / 3600:.1f} h** |")
    print(f"(runs in {out})")


if __name__ == "__main__":
    main()
