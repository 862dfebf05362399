"""Training throughput against Stable-Baselines3: env steps/s and gradient updates/s.

    python benchmarks/training_throughput.py [--episodes 150] [--repeats 3]
        [--snake-episodes 3] [--snake-max-steps 40] [--update-steps 400] [--no-snake] [--profile]

Cases, each at equal work on the same env code:

* DQN on the 8-bit flip: this project's learner (``make_learner``), uniform replay
  (``make_replay``) and trials (``run_trial``) against SB3's ``DQN`` on ``BitFlip-v0``;
* DDPG on the soft snake, fixed target: the same against SB3's ``DDPG`` on ``SoftSnake-v0``.

Both sides: one hidden layer of 256, batch 128, Adam at 1e-3, γ = 0.98, τ = 0.05, one
episode then 16 gradient steps (SB3: ``train_freq=(1, "episode")``, ``gradient_steps=16``,
``learning_starts=0``), every episode but the last followed by updates (ours: every epoch
but the first, ``warmup_epochs=1``), ε annealed 1 → 0.05 over 300 episodes (DQN), Gaussian
action noise σ = 0.2 (DDPG), ``torch.set_num_threads(1)``. A run is a fixed number of
episodes, timed from the first reset to the last update (model construction excluded);
runs alternate ours, SB3, ours, SB3 … and the table gives medians over repeats and the
median of the paired ratios ours/SB3. A second table times gradient steps alone (replay
sample + update from a filled buffer: ours ``learner.update(replay.sample())``, SB3
``model.train``), which separates the learners from the envs.

``--profile`` adds where an epoch of ours goes (trial, replay extend, replay sample, update)
and a cProfile of one DQN run, sorted by own time.
"""

from __future__ import annotations

import argparse
import cProfile
import logging
import os
import platform
import pstats
import statistics
import subprocess
import sys
import time
from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass
from importlib.metadata import version
from unittest import mock

import gymnasium
import numpy as np
import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

import ber_torchrl.envs.gym  # noqa: F401  (registers BitFlip-v0, SoftSnake-v0)
from ber_torchrl import algorithm
from ber_torchrl.algorithm import run_epoch
from ber_torchrl.build import learner_from_config, replay_from_config
from ber_torchrl.config import AlgoConfig, DQNConfig
from ber_torchrl.config.algos import UNIFORM
from ber_torchrl.envs import BitFlipEnv
from ber_torchrl.envs.snake import SoftSnakeEnv
from ber_torchrl.trials import run_trial

N_BITS = 8
UPDATES_PER_EPOCH = 16
EPS_DECAY_EPISODES = 300
COMPILE = False  # --compile: ours runs the loss forward through torch.compile


# -- machine and versions ---------------------------------------------------------------


def environment_header(command: str) -> str:
    """Markdown lines naming the command, CPU, cores, load and package versions."""
    try:
        lscpu = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
        cpu = next(
            line.split(":", 1)[1].strip() for line in lscpu.splitlines() if "Model name" in line
        )
    except (OSError, StopIteration):
        cpu = platform.processor() or "unknown"
    packages = ("torch", "torchrl", "tensordict", "stable_baselines3", "gymnasium", "numpy")
    versions = ", ".join(f"{name} {version(name)}" for name in packages)
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    return "\n".join(
        [
            f"- command: `{command}`",
            f"- machine: {cpu}, {os.cpu_count()} cores; load average at start {load}",
            f"- Python {platform.python_version()}; {versions}",
            f"- torch threads: {torch.get_num_threads()}",
        ]
    )


def markdown_table(header: list[str], rows: list[list[object]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(cell) for cell in row) + " |" for row in rows]
    return "\n".join(lines)


# -- this project's loop (algorithm.run_epoch, timed in place) -------------------------------


class Phases:
    """Wall time per named phase of an epoch."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = defaultdict(float)

    def timed(self, name: str, fn: Callable) -> Callable:
        """``fn``, its time added to ``seconds[name]`` at each call."""

        def call(*args, **kwargs):
            start = time.perf_counter()
            out = fn(*args, **kwargs)
            self.seconds[name] += time.perf_counter() - start
            return out

        return call


def algo_config(base: str) -> AlgoConfig:
    return AlgoConfig(
        compile=COMPILE,
        name=base,
        base=base,
        replay={"_target_": UNIFORM},
        hidden_sizes=[256],
        batch_size=128,
        updates_per_epoch=UPDATES_PER_EPOCH,
        warmup_epochs=1,
        dqn=DQNConfig(eps_decay_epochs=EPS_DECAY_EPISODES),
    )


def run_ours(env, base: str, episodes: int, seed: int) -> dict[str, float]:
    """``episodes`` epochs of Algorithm 1 with uniform replay: ``algorithm.run_epoch``, the
    loop's own epoch, with its trials, replay and learner calls timed in place."""
    torch.manual_seed(seed)
    env.set_seed(seed)
    algo = algo_config(base)
    learner = learner_from_config(env, algo, episodes)
    replay = replay_from_config(env, algo, seed, learner.advantage)
    phases, steps = Phases(), 0
    replay.extend = phases.timed("replay extend", replay.extend)
    replay.sample = phases.timed("replay sample", replay.sample)
    learner.update = phases.timed("learner.update", learner.update)
    start = time.perf_counter()
    with mock.patch.object(algorithm, "run_trial", phases.timed("trial (run_trial)", run_trial)):
        for epoch in range(episodes):
            _, figures, _ = run_epoch(
                epoch,
                env,
                learner,
                replay,
                warmup_epochs=algo.warmup_epochs,
                updates_per_epoch=algo.updates_per_epoch,
                backward_rows=algo.ber.backward_rows,
            )
            steps += figures["env_steps"]
    wall = time.perf_counter() - start
    return {
        "wall_s": wall,
        "epochs": episodes,
        "steps": steps,
        "updates": learner.updates,
        **phases.seconds,
    }


# -- Stable-Baselines3 --------------------------------------------------------------------


def sb3_episode_callback(episodes: int, on_episode: Callable[[int, dict], bool] | None = None):
    """A callback stopping SB3's ``learn`` after ``episodes`` episodes.

    ``on_episode(count, info)`` runs at each episode's end; returning True stops early.
    ``callback.count`` is the number of finished episodes.
    """
    from stable_baselines3.common.callbacks import BaseCallback

    class EpisodeCallback(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.count = 0

        def _on_step(self) -> bool:
            stop = False
            for done, info in zip(self.locals["dones"], self.locals["infos"], strict=True):
                if done:
                    self.count += 1
                    if on_episode is not None:
                        stop = on_episode(self.count, info) or stop
            return self.count < episodes and not stop

    return EpisodeCallback()


def linear_epsilon(episode: int, decay: int = EPS_DECAY_EPISODES) -> float:
    """Ours: ε from 1 to 0.05 linearly over ``decay`` epochs (EGreedyModule)."""
    return max(0.05, 1.0 - (1.0 - 0.05) * episode / decay)


def make_sb3(
    base: str,
    env: gymnasium.Env,
    seed: int,
    callback=None,
    eps_decay: int = EPS_DECAY_EPISODES,
    **kwargs,
):
    """SB3's DQN or DDPG at this project's hyperparameters.

    DQN: ε follows ours per *episode* (``callback.count``, over ``eps_decay`` episodes),
    not SB3's per-step fraction.
    """
    import stable_baselines3 as sb3
    from stable_baselines3.common.noise import NormalActionNoise

    common = {
        "learning_rate": 1e-3,
        "buffer_size": 1_000_000,
        "learning_starts": 0,
        "batch_size": 128,
        "tau": 0.05,
        "gamma": 0.98,
        "train_freq": (1, "episode"),
        "gradient_steps": UPDATES_PER_EPOCH,
        "policy_kwargs": {"net_arch": [256]},
        "device": "cpu",
        "seed": seed,
        "verbose": 0,
    }
    if base == "dqn":
        model = sb3.DQN("MultiInputPolicy", env, target_update_interval=1, **common, **kwargs)
        if callback is not None:
            model.exploration_schedule = lambda _progress: linear_epsilon(callback.count, eps_decay)
        return model
    noise = NormalActionNoise(np.zeros(3), 0.2 * np.ones(3))
    return sb3.DDPG("MultiInputPolicy", env, action_noise=noise, **common, **kwargs)


def run_sb3(env_id: str, env_kwargs: dict, base: str, episodes: int, seed: int) -> dict:
    callback = sb3_episode_callback(episodes)
    model = make_sb3(base, gymnasium.make(env_id, **env_kwargs), seed, callback)
    start = time.perf_counter()
    model.learn(total_timesteps=10**9, callback=callback)
    wall = time.perf_counter() - start
    return {"wall_s": wall, "steps": model.num_timesteps, "updates": model._n_updates}


# -- gradient steps alone, from a filled buffer ------------------------------------------


def updates_only_ours(env, base: str, fill: int, updates: int) -> float:
    """Seconds per gradient step (replay sample + ``learner.update``) after ``fill`` trials."""
    algo = algo_config(base)
    learner = learner_from_config(env, algo, fill)
    replay = replay_from_config(env, algo, 0, learner.advantage)
    with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
        for _ in range(fill):
            replay.extend(run_trial(env, learner.explore_policy))
    for _ in range(10):
        learner.update(replay.sample())
    start = time.perf_counter()
    for _ in range(updates):
        learner.update(replay.sample())
    return (time.perf_counter() - start) / updates


def updates_only_sb3(env_id: str, env_kwargs: dict, base: str, fill: int, updates: int) -> float:
    """Seconds per gradient step of SB3's ``train`` after ``fill`` episodes."""
    callback = sb3_episode_callback(fill)
    model = make_sb3(base, gymnasium.make(env_id, **env_kwargs), 0, callback)
    model.learn(total_timesteps=10**9, callback=callback)
    model.train(gradient_steps=10, batch_size=128)
    start = time.perf_counter()
    model.train(gradient_steps=updates, batch_size=128)
    return (time.perf_counter() - start) / updates


# -- the cases ------------------------------------------------------------------------------


@dataclass
class Case:
    """One comparison: the TorchRL env and the same env through gymnasium."""

    name: str
    base: str  # dqn | ddpg
    make_env: Callable[[], object]  # the TorchRL env
    gym_id: str
    gym_kwargs: dict
    episodes: int  # per timed run
    fill: int  # trials in the buffer before timing gradient steps alone

    def ours(self, episodes: int, seed: int) -> dict:
        return run_ours(self.make_env(), self.base, episodes, seed)

    def sb3(self, episodes: int, seed: int) -> dict:
        return run_sb3(self.gym_id, self.gym_kwargs, self.base, episodes, seed)

    def ours_updates(self, updates: int) -> float:
        return updates_only_ours(self.make_env(), self.base, self.fill, updates)

    def sb3_updates(self, updates: int) -> float:
        return updates_only_sb3(self.gym_id, self.gym_kwargs, self.base, self.fill, updates)


def cases(args) -> list[Case]:
    out = [
        Case(
            name=f"DQN, bit flip n={N_BITS}",
            base="dqn",
            make_env=lambda: BitFlipEnv(N_BITS),
            gym_id="BitFlip-v0",
            gym_kwargs={"n_bits": N_BITS},
            episodes=args.episodes,
            fill=20,
        )
    ]
    if not args.no_snake:
        steps = args.snake_max_steps
        out.append(
            Case(
                name=f"DDPG, snake fixed target ({steps} periods/episode)",
                base="ddpg",
                make_env=lambda: SoftSnakeEnv(task="fixed_target", max_steps=steps),
                gym_id="SoftSnake-v0",
                gym_kwargs={"task": "fixed_target", "max_steps": steps},
                episodes=args.snake_episodes,
                fill=1,
            )
        )
    return out


def rates(result: dict) -> tuple[float, float]:
    return result["steps"] / result["wall_s"], result["updates"] / result["wall_s"]


def benchmark(case: Case, repeats: int) -> tuple[list[object], dict]:
    """Alternating timed runs of ours and SB3; one row of the main table."""
    case.ours(3, 0), case.sb3(3, 0)  # warm-up: first-call costs
    results: dict[str, list[dict]] = {"ours": [], "sb3": []}
    for repeat in range(repeats):
        for side in ("ours", "sb3"):  # alternating A, B, A, B …
            results[side].append(getattr(case, side)(case.episodes, repeat))
            print(f"  {case.name} {side} repeat {repeat}: {results[side][-1]}", file=sys.stderr)
    med = {
        side: [statistics.median(rates(r)[i] for r in runs) for i in (0, 1)]
        for side, runs in results.items()
    }
    paired = [rates(a)[0] / rates(b)[0] for a, b in zip(*results.values(), strict=True)]
    count = {
        key: {side: statistics.median(r[key] for r in runs) for side, runs in results.items()}
        for key in ("steps", "updates")
    }
    row = [
        case.name,
        case.episodes,
        f"{count['steps']['ours']:.0f} / {count['steps']['sb3']:.0f}",
        f"{count['updates']['ours']:.0f} / {count['updates']['sb3']:.0f}",
        f"{med['ours'][0]:.0f}",
        f"{med['sb3'][0]:.0f}",
        f"{med['ours'][1]:.0f}",
        f"{med['sb3'][1]:.0f}",
        _ratio(paired),
    ]
    return row, results


def benchmark_updates(case: Case, repeats: int, updates: int) -> list[object]:
    """Alternating timings of gradient steps alone; one row of the second table."""
    seconds: dict[str, list[float]] = {"ours": [], "sb3": []}
    for _ in range(repeats):
        seconds["ours"].append(case.ours_updates(updates))
        seconds["sb3"].append(case.sb3_updates(updates))
    paired = [b / a for a, b in zip(seconds["ours"], seconds["sb3"], strict=True)]
    ours, sb3 = (1e3 * statistics.median(v) for v in seconds.values())
    return [case.name, updates, f"{ours:.2f}", f"{sb3:.2f}", _ratio(paired)]


def _ratio(values: list[float]) -> str:
    return f"**{statistics.median(values):.2f}** ({min(values):.2f}–{max(values):.2f})"


def phase_table(name: str, runs: list[dict]) -> str:
    """Milliseconds per epoch and share of the wall time of each phase of ours."""
    keys = ["trial (run_trial)", "replay extend", "replay sample", "learner.update"]
    wall = sum(r["wall_s"] for r in runs)
    epochs = sum(r["epochs"] for r in runs)
    seconds = {key: sum(r.get(key, 0.0) for r in runs) for key in keys}
    seconds["rest of the loop"] = wall - sum(seconds.values())
    rows = [
        [key, f"{1e3 * value / epochs:.2f}", f"{100 * value / wall:.1f} %"]
        for key, value in seconds.items()
    ]
    return f"Where an epoch of ours goes ({name}):\n\n" + markdown_table(
        ["phase", "ms per epoch", "share of wall"], rows
    )


def profile_dqn(episodes: int) -> str:
    profiler = cProfile.Profile()
    env = BitFlipEnv(N_BITS)
    profiler.enable()
    run_ours(env, "dqn", episodes, 0)
    profiler.disable()
    stats = pstats.Stats(profiler)
    stats.sort_stats("tottime")
    total = stats.total_tt  # type: ignore[attr-defined]
    rows = []
    for func, (_, calls, tottime, cumtime, _) in sorted(
        stats.stats.items(),  # type: ignore[attr-defined]
        key=lambda item: -item[1][2],
    )[:20]:
        where = f"{os.path.basename(func[0])}:{func[1]} {func[2]}"
        rows.append(
            [
                f"`{where}`",
                calls,
                f"{100 * tottime / total:.1f} %",
                f"{100 * cumtime / total:.1f} %",
            ]
        )
    return f"cProfile of one DQN run ({episodes} epochs), top 20 by own time:\n\n" + markdown_table(
        ["function", "calls", "own time", "cumulative"], rows
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=150, help="bit-flip episodes per run")
    parser.add_argument("--repeats", type=int, default=3, help="alternating pairs of runs")
    parser.add_argument("--snake-episodes", type=int, default=3, help="snake episodes per run")
    parser.add_argument("--snake-max-steps", type=int, default=40, help="periods per snake episode")
    parser.add_argument("--update-steps", type=int, default=400, help="steps per update timing")
    parser.add_argument("--no-snake", action="store_true", help="skip the DDPG/snake case")
    parser.add_argument("--profile", action="store_true", help="add the phase table and cProfile")
    parser.add_argument("--compile", action="store_true", help="ours with algo.compile=true")
    args = parser.parse_args()
    global COMPILE
    COMPILE = args.compile
    torch.set_num_threads(1)
    logging.getLogger("torchrl").setLevel(logging.WARNING)

    print("## Training throughput vs Stable-Baselines3\n")
    print(environment_header("python " + " ".join(sys.argv)) + "\n")
    rows, all_results = [], {}
    all_cases = cases(args)
    for case in all_cases:
        row, results = benchmark(case, args.repeats)
        rows.append(row)
        all_results[case.name] = results
    header = [
        "case",
        "episodes/run",
        "env steps ours / SB3",
        "updates ours / SB3",
        "steps/s ours",
        "steps/s SB3",
        "updates/s ours",
        "updates/s SB3",
        "ratio ours/SB3 (min–max)",
    ]
    print(markdown_table(header, rows))
    print(
        f"\nGradient steps alone (replay sample + update, from a filled buffer; "
        f"{args.update_steps} steps per timing, {args.repeats} alternating pairs):\n"
    )
    update_rows = [benchmark_updates(case, args.repeats, args.update_steps) for case in all_cases]
    print(
        markdown_table(
            ["case", "steps/timing", "ms/step ours", "ms/step SB3", "speed ratio ours/SB3"],
            update_rows,
        )
    )
    print(f"\nload average at end {', '.join(f'{x:.1f}' for x in os.getloadavg())}")
    if args.profile:
        for name, results in all_results.items():
            print("\n" + phase_table(name, results["ours"]))
        print("\n" + profile_dqn(args.episodes))


if __name__ == "__main__":
    main()
