"""Sample efficiency against Stable-Baselines3 on the bit flip: episodes and seconds to 90 %.

    python benchmarks/sample_efficiency.py [--bits 8] [--seeds 0 1 2] [--episodes 500]
        [--eps-decay 300] [--methods sb3_her her ber] [--runs-dir DIR]

Methods, all DQN with one hidden layer of 256, batch 128, Adam at 1e-3, γ = 0.98,
τ = 0.05, 16 gradient steps after each episode, ε annealed 1 → 0.05 linearly over 300
episodes (``--eps-decay``; the project's default ``algo.dqn.eps_decay_epochs``):

* ``sb3_her``: SB3's ``DQN`` with ``HerReplayBuffer`` (``future``, 4 sampled goals = a
  relabelled share of 0.8) on ``BitFlip-v0``; stopped once the 90 % window is reached;
* ``her``, ``ber``: this project's ``algo=her`` / ``algo=ber`` through
  ``ber_torchrl.training.train`` (what ``python train.py algo=... task=bitflip
  task.n_bits=N seed=S epochs=E`` runs), read back from ``metrics.csv``.

Success is the forward episode reaching its goal; the score is the first episode at which
the mean over the last 50 episodes is ≥ 0.9 (``epochs_to_90`` of ``summary.json``, + 1),
and the wall-seconds and env steps until then. BER's backward trials are env steps too and
are counted in the "all episodes" column. A run that does not get there within
``--episodes`` shows "> E". Methods alternate within each seed.
"""

from __future__ import annotations

import argparse
import csv
import logging
import math
import statistics
import sys
import tempfile
import time
from collections import deque
from pathlib import Path

import gymnasium
import torch
from hydra import compose, initialize_config_dir
from training_throughput import (  # a sibling script: benchmarks/ is on sys.path as its folder
    environment_header,
    make_sb3,
    markdown_table,
    sb3_episode_callback,
)

import ber_torchrl.envs.gym  # noqa: F401  (registers BitFlip-v0)
from ber_torchrl.config import register_configs, validate
from ber_torchrl.episodes import EPISODE_WINDOW
from ber_torchrl.training import train

ROOT = Path(__file__).resolve().parents[1]
TARGET = 0.9


def run_sb3_her(n_bits: int, seed: int, episodes: int, eps_decay: int) -> dict:
    """SB3 DQN + HER until the 50-episode success mean reaches 90 % or ``episodes`` run out."""
    from stable_baselines3 import HerReplayBuffer

    window: deque[float] = deque(maxlen=EPISODE_WINDOW)
    reached: dict = {}

    def on_episode(count: int, info: dict) -> bool:
        window.append(float(info["is_success"]))
        if len(window) == EPISODE_WINDOW and sum(window) / EPISODE_WINDOW >= TARGET and not reached:
            reached.update(
                episodes=count,
                all_episodes=count,
                wall_s=time.perf_counter() - start,
                env_steps=model.num_timesteps,
            )
        return bool(reached)

    callback = sb3_episode_callback(episodes, on_episode)
    model = make_sb3(
        "dqn",
        gymnasium.make("BitFlip-v0", n_bits=n_bits),
        seed,
        callback,
        eps_decay=eps_decay,
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs={
            "n_sampled_goal": 4,
            "goal_selection_strategy": "future",
            "copy_info_dict": False,  # the bit flip's reward needs no info
        },
    )
    start = time.perf_counter()
    model.learn(total_timesteps=10**9, callback=callback)
    final = sum(window) / len(window) if window else 0.0
    return {**reached, "final": final} if reached else {"episodes": None, "final": final}


def compose_config(overrides: list[str]):
    """The validated config that ``python train.py <overrides>`` would run."""
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return validate(compose(config_name="config", overrides=overrides))


def run_ours(
    algo: str, n_bits: int, seed: int, episodes: int, eps_decay: int, runs_dir: Path
) -> dict:
    """``train.py algo=<algo>`` for ``episodes`` epochs; the 90 % point from metrics.csv."""
    run_dir = runs_dir / f"n{n_bits}" / algo / f"seed{seed}"
    config = compose_config(
        [
            f"algo={algo}",
            "task=bitflip",
            f"task.n_bits={n_bits}",
            f"seed={seed}",
            f"epochs={episodes}",
            f"algo.dqn.eps_decay_epochs={eps_decay}",
            "eval_episodes=0",
            "rerun.enabled=false",
            f"checkpoint_every={episodes + 1}",  # only the final checkpoint, after the clock
        ]
    )
    train(config, run_dir)
    with open(run_dir / "metrics.csv", newline="") as file:
        rows = list(csv.DictReader(file))
    backward = 0
    for row in rows:
        backward += not math.isnan(float(row.get("backward_success") or "nan"))
        if int(row["epoch"]) >= EPISODE_WINDOW - 1 and float(row["success_mean50"]) >= TARGET:
            return {
                "final": float(rows[-1]["success_mean50"]),
                "episodes": int(row["epoch"]) + 1,
                "all_episodes": int(row["epoch"]) + 1 + backward,
                "wall_s": float(row["wall_s"]),
                "env_steps": int(row["env_steps"]),
            }
    return {"episodes": None, "final": float(rows[-1]["success_mean50"])}


def summarise(method: str, n_bits: int, results: list[dict], budget: int) -> list[object]:
    """One table row: median (min–max) over seeds of each figure; '> E' for misses."""
    reached = [r for r in results if r["episodes"] is not None]

    def cell(key: str, fmt: str) -> str:
        values = [r[key] for r in reached]
        if not values:
            return "—"
        text = f"{statistics.median(values):{fmt}} ({min(values):{fmt}}–{max(values):{fmt}})"
        return text if len(values) > 1 else f"{values[0]:{fmt}}"

    per_seed = " / ".join(
        str(r["episodes"]) if r["episodes"] is not None else f"> {budget}" for r in results
    )
    return [
        method,
        n_bits,
        f"{len(reached)}/{len(results)}",
        per_seed,
        cell("episodes", ".0f"),
        cell("all_episodes", ".0f"),
        cell("env_steps", ".0f"),
        cell("wall_s", ".1f"),
        " / ".join(f"{r['final']:.2f}" for r in results),
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bits", type=int, nargs="+", default=[8], help="n of the bit flip")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--episodes", type=int, default=500, help="episode budget per run")
    parser.add_argument(
        "--methods", nargs="+", default=["sb3_her", "her", "ber"], choices=["sb3_her", "her", "ber"]
    )
    parser.add_argument(
        "--eps-decay", type=int, default=300, help="episodes over which ε anneals (default 300)"
    )
    parser.add_argument("--runs-dir", type=Path, default=None, help="keep our runs here")
    args = parser.parse_args()
    torch.set_num_threads(1)
    logging.getLogger("torchrl").setLevel(logging.WARNING)
    register_configs()
    runs_dir = args.runs_dir or Path(tempfile.mkdtemp(prefix="sample_efficiency_"))

    print("## Sample efficiency vs Stable-Baselines3\n")
    print(environment_header("python " + " ".join(sys.argv)) + "\n")
    results: dict[tuple[str, int], list[dict]] = {}
    for n_bits in args.bits:
        for seed in args.seeds:
            for method in args.methods:  # alternating methods within a seed
                if method == "sb3_her":
                    result = run_sb3_her(n_bits, seed, args.episodes, args.eps_decay)
                else:
                    result = run_ours(method, n_bits, seed, args.episodes, args.eps_decay, runs_dir)
                print(f"  n={n_bits} seed={seed} {method}: {result}", file=sys.stderr)
                results.setdefault((method, n_bits), []).append(result)
    header = [
        "method",
        "n",
        "reached 90 %",
        "episodes per seed",
        "episodes to 90 %",
        "all episodes (incl. backward)",
        "env steps",
        "wall-s to 90 %",
        "final success (50-ep. mean)",
    ]
    rows = [summarise(m, n, r, args.episodes) for (m, n), r in results.items()]
    print(markdown_table(header, rows))
    print("\nmedian (min–max) over the seeds that reached 90 %")
    print(f"our runs: {runs_dir}")


if __name__ == "__main__":
    main()
