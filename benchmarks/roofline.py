"""Roofline of one gradient update: ours against SB3, plain PyTorch and the arithmetic alone.

    python benchmarks/roofline.py [--repeats 15] [--updates 50] [--quick] [--profile]

Two settings: the study's (hidden [256, 256], batch 256, ``conf/tuning/fixed_target.yaml``)
and the SB3 comparison's (one hidden layer of 256, batch 128, as
``benchmarks/training_throughput.py``). One table per algorithm: DQN on the 8-bit flip;
DDPG, TD3 and SAC on the soft snake (fixed target); and BER's R_f + R_b draw under DDPG
(``algo=ber``'s replay at epoch 1, P_{t,b} ≈ 0.5). Rows, in ms per gradient update:

* ours: ``learner.update(replay.sample())``, the library's learner (``learner_from_config``) on
  a minibatch of its replay (``replay_from_config``), as ``algorithm.run_epoch`` does it;
* SB3: ``model.train(gradient_steps=1, batch_size=B)`` of ``DQN``/``DDPG``/``TD3``/``SAC``
  on the same env through gymnasium (DQN: plus the Polyak step that SB3 takes in
  ``_on_step``, as ours takes one per update); n/a for BER, which SB3 does not have;
* plain (``roofline_plain.py``): the same layer sizes, the same fused Adam and the same loss
  maths written directly in torch (DQN: double-DQN target, MSE, Polyak; DDPG/TD3: critic MSE
  backward + step, actor −Q backward + step, Polyak; SAC: twin critics, tanh-Gaussian actor,
  learned α), sampling a preallocated tensor buffer of the same transitions with ``torch.randint``;
* arithmetic: plain's forward and backward passes alone, on one fixed batch (no sampling,
  no optimiser step, no target update).

Every candidate is built and its buffer filled first (the same number of trials on each
side: ours with its exploring policy, SB3 with its random warm-up actions; plain copies
ours' transitions), then all of them are timed in rounds: a round times ``--updates``
updates of each candidate in turn, and a table cell is the median over ``--repeats``
rounds. Ratios are t_row / t_ours per round, median (min–max) over the rounds: > 1 means
ours is faster. The BER table is followed by its difference to DDPG's, also per round, in
the whole update and in the draw alone (``replay.sample()``; the tensor buffers' sample).
One thread (``torch.set_num_threads(1)``). ``--profile`` adds where our update's time goes
(phases) and a cProfile of it, per algorithm, in the study's setting; ``--quick`` is a
smoke run (2 rounds of 3 updates, small buffers).
"""

from __future__ import annotations

import argparse
import cProfile
import dataclasses
import itertools
import logging
import os
import pstats
import statistics
import sys
import time
from collections.abc import Callable
from contextlib import ExitStack
from dataclasses import dataclass, field
from functools import partial
from importlib.metadata import PackageNotFoundError
from importlib.util import find_spec
from unittest import mock

import gymnasium
import numpy as np
import torch
from roofline_plain import PLAIN, plain_sampler  # a sibling module, as below
from torchrl.envs.utils import ExplorationType, set_exploration_type
from training_throughput import (  # a sibling script: benchmarks/ is on sys.path as its folder
    N_BITS,
    Phases,
    _ratio,
    algo_config,
    environment_header,
    markdown_table,
    sb3_episode_callback,
)

from ber_torchrl.build import learner_from_config, replay_from_config
from ber_torchrl.config import AlgoConfig
from ber_torchrl.envs import BitFlipEnv
from ber_torchrl.envs.snake import SoftSnakeEnv
from ber_torchrl.learners import Learner
from ber_torchrl.replay.base import Replay
from ber_torchrl.trials import run_trial

SNAKE_STEPS = 40  # periods per snake trial, as training_throughput's default
ROWS = ("ours", "SB3", "plain", "arithmetic")
ROW_NAMES = {
    "ours": "ours: `learner.update(replay.sample())`",
    "SB3": "SB3: `train(gradient_steps=1)`",
    "plain": "plain PyTorch: tensor buffer + update",
    "arithmetic": "arithmetic alone: forward + backward",
}


# -- what is measured ---------------------------------------------------------------------


@dataclass(frozen=True)
class Setting:
    """Network and batch sizes (and the learner settings that go with them)."""

    label: str
    hidden_sizes: tuple[int, ...]
    batch_size: int
    overrides: dict = field(default_factory=dict)  # more AlgoConfig fields
    actor_lr: float | None = None  # the actor's learning rate of DDPG, TD3 and SAC (None: theirs)


SETTINGS = (
    Setting(
        "study [256, 256], batch 256",
        (256, 256),
        256,
        {"gamma": 0.99, "tau": 0.005},
        actor_lr=1e-4,
    ),
    Setting("SB3 comparison [256], batch 128", (256,), 128),
)


@dataclass(frozen=True)
class Task:
    make_env: Callable[[], object]  # the TorchRL env
    gym_id: str  # the same env for SB3
    gym_kwargs: dict
    trials: int  # trials in every buffer before timing


def tasks(quick: bool) -> dict[str, Task]:
    snake = {"task": "fixed_target", "max_steps": SNAKE_STEPS}
    return {
        "bitflip": Task(
            lambda: BitFlipEnv(N_BITS), "BitFlip-v0", {"n_bits": N_BITS}, 20 if quick else 200
        ),
        "snake": Task(lambda: SoftSnakeEnv(**snake), "SoftSnake-v0", snake, 2 if quick else 10),
    }


@dataclass(frozen=True)
class Algo:
    title: str
    base: str  # dqn | ddpg | td3 | sac
    replay: str  # uniform | ber: a builder of ber_torchrl.build_replays
    task: str  # a key of tasks()


DDPG = Algo("DDPG, snake", "ddpg", "uniform", "snake")
BER = Algo("BER's R_f + R_b draw (DDPG, snake)", "ddpg", "ber", "snake")  # against DDPG's
ALGOS = (  # BER next to DDPG: their rows are timed close together, which their ratios need
    Algo(f"DQN, bit flip n={N_BITS}", "dqn", "uniform", "bitflip"),
    DDPG,
    BER,
    Algo("TD3, snake", "td3", "uniform", "snake"),
    Algo("SAC, snake", "sac", "uniform", "snake"),
)


def learner_config(algo: Algo, setting: Setting) -> AlgoConfig:
    config = dataclasses.replace(
        algo_config(algo.base),
        replay={"_target_": f"ber_torchrl.build_replays.{algo.replay}"},
        hidden_sizes=list(setting.hidden_sizes),
        batch_size=setting.batch_size,
        **setting.overrides,
    )
    if setting.actor_lr is None:
        return config
    actors = {name: getattr(config, name) for name in ("ddpg", "td3", "sac")}
    actors = {name: dataclasses.replace(c, actor_lr=setting.actor_lr) for name, c in actors.items()}
    return dataclasses.replace(config, **actors)


# -- ours ----------------------------------------------------------------------------------


def ours(env, config: AlgoConfig, trials: int) -> tuple[Learner, Replay]:
    """The library's learner and replay as a run builds them (minibatches of the entries the
    update reads), the replay filled with ``trials`` trials of the exploring policy (at the
    start of training: ε = 1, full noise) and set to epoch 1."""
    torch.manual_seed(0)
    learner = learner_from_config(env, config, trials)
    replay = replay_from_config(env, config, 0, learner.advantage, learner.in_keys)  # as a run
    with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
        for _ in range(trials):
            replay.extend(run_trial(env, learner.explore_policy))
    replay.set_epoch(1)
    return learner, replay


# -- Stable-Baselines3 ----------------------------------------------------------------------


def sb3_update(base: str, task: Task, config: AlgoConfig) -> Callable[[], object]:
    """SB3's ``train(gradient_steps=1)`` after ``task.trials`` episodes of collection alone
    (``learning_starts`` beyond them: random actions, no training)."""
    import stable_baselines3 as sb3
    from stable_baselines3.common.noise import NormalActionNoise
    from stable_baselines3.common.utils import polyak_update

    extra: dict = {"dqn": {"target_update_interval": 1}, "sac": {}}.get(base, {})
    if base in ("ddpg", "td3"):
        act_dim = gymnasium.make(task.gym_id, **task.gym_kwargs).action_space.shape[0]
        sigma = getattr(config, base).noise_sigma * np.ones(act_dim)
        extra = {"action_noise": NormalActionNoise(np.zeros(act_dim), sigma)}
    if base == "td3":
        extra["policy_delay"] = config.td3.policy_delay
    kind = {"dqn": sb3.DQN, "ddpg": sb3.DDPG, "td3": sb3.TD3, "sac": sb3.SAC}[base]
    model = kind(
        "MultiInputPolicy",
        gymnasium.make(task.gym_id, **task.gym_kwargs),
        learning_rate=config.lr,
        buffer_size=config.buffer_size,
        learning_starts=10**9,
        batch_size=config.batch_size,
        tau=config.tau,
        gamma=config.gamma,
        train_freq=(1, "episode"),
        gradient_steps=1,
        policy_kwargs={"net_arch": list(config.hidden_sizes)},
        device="cpu",
        seed=0,
        verbose=0,
        **extra,
    )
    model.learn(total_timesteps=10**9, callback=sb3_episode_callback(task.trials))
    train = partial(model.train, gradient_steps=1, batch_size=config.batch_size)
    if base != "dqn":
        return train
    q, q_target = list(model.q_net.parameters()), list(model.q_net_target.parameters())

    def update() -> None:  # DQN's Polyak step is in SB3's _on_step, once per env step
        train()
        polyak_update(q, q_target, model.tau)

    return update


# -- one table's candidates -----------------------------------------------------------------


@dataclass
class Case:
    """The candidates of one algorithm in one setting, built and filled."""

    learner: Learner
    replay: Replay
    updates: dict[str, Callable[[], object] | None]  # row -> one update; None: n/a
    draws: dict[str, Callable[[], object]]  # "ours draw", "plain draw": the minibatch alone


def build(algo: Algo, setting: Setting, task: Task, with_sb3: bool) -> Case:
    env = task.make_env()
    config = learner_config(algo, setting)
    learner, replay = ours(env, config, task.trials)
    torch.manual_seed(0)
    plain = PLAIN[algo.base](env, config)
    sampler = plain_sampler(replay, plain.input_keys)
    fixed = sampler.sample(config.batch_size)
    sb3 = with_sb3 and algo.replay == "uniform"  # SB3 has no BER
    updates = {
        "ours": lambda: learner.update(replay.sample()),
        "SB3": sb3_update(algo.base, task, config) if sb3 else None,
        "plain": lambda: plain.step(sampler.sample(config.batch_size)),
        "arithmetic": lambda: plain.step(fixed, optimize=False),
    }
    draws = {"ours draw": replay.sample, "plain draw": partial(sampler.sample, config.batch_size)}
    return Case(learner, replay, updates, draws)


# -- timing ---------------------------------------------------------------------------------


def alternated(fns: dict, updates: int, repeats: int, warmup: int) -> dict[object, list[float]]:
    """Seconds per update of each closure: ``repeats`` rounds, each timing ``updates`` calls
    of every closure in turn (after ``warmup`` calls of each)."""
    for fn in fns.values():
        for _ in range(warmup):
            fn()
    seconds: dict[object, list[float]] = {key: [] for key in fns}
    for round_ in range(repeats):
        start_round = time.perf_counter()
        for key, fn in fns.items():
            start = time.perf_counter()
            for _ in range(updates):
                fn()
            seconds[key].append((time.perf_counter() - start) / updates)
        took = time.perf_counter() - start_round
        print(f"  round {round_ + 1}/{repeats}: {took:.1f} s", file=sys.stderr)
    return seconds


def per_round(times: list[float], reference: list[float], op) -> list[float]:
    return [op(a, b) for a, b in zip(times, reference, strict=True)]


def table(algo: Algo, seconds: dict) -> str:
    """ms per update (median over rounds) and t_row / t_ours of each row, per setting."""
    header = ["row"]
    for setting in SETTINGS:
        header += [f"{setting.label}: ms", "t / t_ours"]
    rows = []
    for row in ROWS:
        cells = [ROW_NAMES[row]]
        for setting in SETTINGS:
            times = seconds.get((setting.label, algo.title, row))
            if times is None:
                cells += ["n/a", ""]
                continue
            base = seconds[setting.label, algo.title, "ours"]
            ratio = "1" if row == "ours" else _ratio(per_round(times, base, float.__truediv__))
            cells += [f"{1e3 * statistics.median(times):.2f}", ratio]
        rows.append(cells)
    return markdown_table(header, rows)


def extra_draw(seconds: dict) -> str:
    """BER's draw against uniform replay (the BER table against DDPG's), paired per round:
    in the whole update and in the draw alone (``replay.sample()``, the tensor buffers')."""
    rows = []
    for setting, side in itertools.product(SETTINGS, ("ours", "plain")):
        ber, uniform = (seconds[setting.label, algo.title, side] for algo in (BER, DDPG))
        draw_ber, draw_uniform = (
            seconds[setting.label, algo.title, f"{side} draw"] for algo in (BER, DDPG)
        )
        difference = statistics.median(per_round(ber, uniform, float.__sub__))
        rows.append(
            [
                setting.label,
                side,
                f"{1e3 * difference:+.2f}",
                _ratio(per_round(ber, uniform, float.__truediv__)),
                f"{1e3 * statistics.median(draw_uniform):.2f}",
                f"{1e3 * statistics.median(draw_ber):.2f}",
                _ratio(per_round(draw_ber, draw_uniform, float.__truediv__)),
            ]
        )
    header = [
        "setting",
        "side",
        "update: BER − uniform, ms",
        "update: t_BER / t_uniform",
        "draw alone, uniform: ms",
        "draw alone, BER: ms",
        "draw: t_BER / t_uniform",
    ]
    return (
        "BER's R_f + R_b draw against uniform replay (this table against DDPG's; the draw "
        "alone: `replay.sample()`, the tensor buffers' `sample`):\n\n"
        + markdown_table(header, rows)
    )


# -- where our update goes ------------------------------------------------------------------


def phase_table(cases: dict[str, Case], updates: int) -> str:
    """ms per update of each phase of ours: the replay's sample, the loss forward (the
    learner's direct one where it has it), the backward, Adam, the target update, the rest
    of ``Learner.update``."""
    columns = {}
    for title, case in cases.items():
        learner, phases = case.learner, Phases()
        timed = {
            "replay sample": (case.replay, "sample"),
            "loss forward": (learner, "direct") if learner.direct else (learner.loss, "forward"),
            "backward": (torch.autograd, "backward"),
            "Adam step": (learner.optimizer, "step"),
            "target update": (learner.target_updater, "step"),
        }
        with ExitStack() as patches:
            for name, (owner, attribute) in timed.items():
                wrapped = phases.timed(name, getattr(owner, attribute))
                patches.enter_context(mock.patch.object(owner, attribute, wrapped))
            start = time.perf_counter()
            for _ in range(updates):
                case.updates["ours"]()
            total = time.perf_counter() - start
        ms = {name: 1e3 * phases.seconds[name] / updates for name in timed}
        ms["rest of update"] = 1e3 * total / updates - sum(ms.values())
        ms["total"] = 1e3 * total / updates
        columns[title] = ms
    rows = [[name] + [f"{column[name]:.2f}" for column in columns.values()] for name in ms]
    return markdown_table(["ms per update", *columns], rows)


def profile_table(case: Case, updates: int, top: int) -> str:
    """cProfile of ``updates`` of our updates, the ``top`` functions by own time."""
    profiler = cProfile.Profile()
    profiler.enable()
    for _ in range(updates):
        case.updates["ours"]()
    profiler.disable()
    stats = pstats.Stats(profiler)
    total = stats.total_tt  # type: ignore[attr-defined]
    items = sorted(stats.stats.items(), key=lambda item: -item[1][2])  # type: ignore[attr-defined]
    rows = [
        [
            f"`{os.path.basename(where[0])}:{where[1]} {where[2]}`",
            f"{calls / updates:.0f}",
            f"{100 * own / total:.1f} %",
            f"{100 * cumulative / total:.1f} %",
        ]
        for where, (_, calls, own, cumulative, _) in items[:top]
    ]
    return markdown_table(["function", "calls per update", "own time", "cumulative"], rows)


# -- the run --------------------------------------------------------------------------------


def header(command: str) -> str:
    try:
        return environment_header(command)
    except PackageNotFoundError:  # it names SB3's version
        return "\n".join(
            [
                f"- command: `{command}`",
                f"- machine: {os.cpu_count()} cores; torch {torch.__version__}",
                f"- torch threads: {torch.get_num_threads()}",
                "- stable_baselines3 not installed (`pip install -e '.[bench]'`): no SB3 rows",
            ]
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15, help="alternated rounds")
    parser.add_argument("--updates", type=int, default=50, help="updates per candidate per round")
    parser.add_argument("--warmup", type=int, default=20, help="untimed updates per candidate")
    parser.add_argument("--quick", action="store_true", help="a smoke run: 2 rounds of 3 updates")
    parser.add_argument("--profile", action="store_true", help="add where our update goes")
    parser.add_argument("--profile-updates", type=int, default=300, help="updates per profile")
    args = parser.parse_args()
    if args.quick:
        args.repeats, args.updates, args.warmup, args.profile_updates = 2, 3, 1, 5
    started = time.perf_counter()
    torch.set_num_threads(1)
    logging.getLogger("torchrl").setLevel(logging.WARNING)
    with_sb3 = find_spec("stable_baselines3") is not None

    print("## Roofline of one gradient update\n")
    print(header("python " + " ".join(sys.argv)) + "\n")
    all_tasks = tasks(args.quick)
    print(
        f"Each cell: ms per gradient update, median of {args.repeats} alternated rounds of "
        f"{args.updates} updates per candidate ({args.warmup} untimed first); t / t_ours: the "
        "median (min–max) of the per-round ratios, > 1 means ours is faster. Buffers: "
        + ", ".join(f"{name} {task.trials} trials" for name, task in all_tasks.items())
        + f" (snake: {SNAKE_STEPS} periods each) per side: ours with its exploring policy, "
        "SB3 with its random warm-up actions, plain with a copy of ours' transitions; rows:\n"
    )
    for row in ROWS:
        print(f"- {ROW_NAMES[row]}")
    print()

    cases, fns = {}, {}
    for setting in SETTINGS:
        for algo in ALGOS:
            print(f"  building {algo.title}, {setting.label}", file=sys.stderr)
            case = build(algo, setting, all_tasks[algo.task], with_sb3)
            cases[setting.label, algo.title] = case
            timed = case.updates | (case.draws if algo in (DDPG, BER) else {})
            for row, fn in timed.items():
                if fn is not None:
                    fns[setting.label, algo.title, row] = fn
    print(f"  built in {time.perf_counter() - started:.0f} s; timing", file=sys.stderr)
    seconds = alternated(fns, args.updates, args.repeats, args.warmup)

    for algo in ALGOS:
        print(f"### {algo.title}\n")
        print(table(algo, seconds) + "\n")
        if algo is BER:
            print(extra_draw(seconds) + "\n")

    if args.profile:
        study = SETTINGS[0].label
        study_cases = {algo.title: cases[study, algo.title] for algo in ALGOS}
        print(f"### Where our update goes ({study}, {args.profile_updates} updates)\n")
        print(phase_table(study_cases, args.profile_updates) + "\n")
        for title, case in study_cases.items():
            print(f"cProfile of our update, {title}, top 12 by own time:\n")
            print(profile_table(case, args.profile_updates, 12) + "\n")

    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    print(f"Load average at the end {load}; {time.perf_counter() - started:.0f} s in all.")


if __name__ == "__main__":
    main()
