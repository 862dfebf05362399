"""HER on a gymnasium goal task end to end, ours against Stable-Baselines3's, alternated.

    python benchmarks/goal_her_speed.py [--task fetch_reach] [--epochs 20] [--repeats 2]
        [--seed 0] [overrides ...]

Each round runs ours, then SB3's, then MuJoCo alone, in this process: ours is the real run of
``python train.py algo=her task=<task> epochs=<epochs>`` (``training.train`` on the config
that command composes, Rerun off), SB3's is ``sb3_goal_her.train`` at the same settings
(its DDPG + ``HerReplayBuffer``, the same updates per episode). Both end with the greedy
test of ``eval_episodes`` episodes. MuJoCo alone is the task's ``mj_step`` of a whole env
step (``n_substeps`` substeps) in a loop, the ceiling of any rollout on one core.

The phases are timed in place (wrapped, not profiled): physics (``mujoco.mj_step``),
gymnasium's own Python of a step around it (the gymnasium-robotics env under its
``TimeLimit``), our ``GoalGymEnv`` step about that (numpy to TensorDict, the goal test), the
rest of the rollout (policy, TorchRL's ``EnvBase.step``, the trajectory, the replay's
``extend``; SB3: ``collect_rollouts``' own), HER's sampling (ours: the replay's ``sample``;
SB3: ``HerReplayBuffer.sample``), the update, and the rest (the test, logs, checkpoints).
Tables: medians over rounds; a ratio is the median of the per-round ratios.
"""

from __future__ import annotations

import argparse
import csv
import statistics
import sys
import tempfile
import time
from collections import defaultdict
from contextlib import ExitStack
from pathlib import Path
from unittest import mock

import gymnasium
import mujoco
import torch
from sb3_goal_her import make_env, settings, task_config
from sb3_goal_her import train as train_sb3
from training_throughput import Phases, environment_header, markdown_table

from ber_torchrl import training
from ber_torchrl.envs.goal_gym import GoalGymEnv
from ber_torchrl.replay.base import SingleBufferReplay

GYM_STEP = (gymnasium.wrappers.TimeLimit, "step")  # the outermost wrapper gymnasium.make adds


def _timed(stack: ExitStack, phases: Phases, name: str, owner, attribute: str) -> None:
    """``owner.attribute`` timed under ``name`` while ``stack`` is open."""
    stack.enter_context(
        mock.patch.object(owner, attribute, phases.timed(name, getattr(owner, attribute)))
    )


def _rollout(stack: ExitStack, phases: Phases, owner, attribute: str, steps: tuple) -> None:
    """``owner.attribute`` timed as the rollout, and within it alone each of ``steps``
    (name, owner, attribute): the final test and the envs' making step them too."""
    rollout = getattr(owner, attribute)

    def timed_rollout(*args, **kwargs):
        with ExitStack() as inner:
            for name, step_owner, step_attribute in steps:
                _timed(inner, phases, name, step_owner, step_attribute)
            return rollout(*args, **kwargs)

    stack.enter_context(mock.patch.object(owner, attribute, phases.timed("rollout", timed_rollout)))


def _counted(phases: Phases, name: str, fn):
    """``fn``, timed, its calls counted under ``name + " calls"``."""
    timed = phases.timed(name, fn)

    def call(*args, **kwargs):
        phases.seconds[name + " calls"] += 1
        return timed(*args, **kwargs)

    return call


def run_ours(config) -> dict[str, float]:
    """``training.train`` of ``config`` in a fresh directory, its phases timed."""
    phases = Phases()
    with tempfile.TemporaryDirectory() as run_dir, ExitStack() as stack:
        steps = (
            ("physics", mujoco, "mj_step"),
            ("gymnasium step", *GYM_STEP),
            ("env step", GoalGymEnv, "_step"),
        )
        _rollout(stack, phases, training, "epoch_trials", steps)
        _timed(stack, phases, "updates", training, "_optimise")
        sample = _counted(phases, "her sample", SingleBufferReplay.sample)
        stack.enter_context(mock.patch.object(SingleBufferReplay, "sample", sample))
        start = time.perf_counter()
        training.train(config, Path(run_dir), bar=False)
        wall = time.perf_counter() - start
        with open(Path(run_dir) / "metrics.csv") as file:
            last = list(csv.DictReader(file))[-1]
    s = phases.seconds
    return {
        "wall": wall,
        "loop": float(last["wall_s"]),
        "env steps": int(last["env_steps"]),
        "updates": s["her sample calls"],
        "rollout": s["rollout"],
        "physics": s["physics"],
        "gymnasium": s["gymnasium step"] - s["physics"],
        "env wrapper": s["env step"] - s["gymnasium step"],
        "rollout rest": s["rollout"] - s["env step"],
        "her sample": s["her sample"],
        "update": s["updates"] - s["her sample"],
        "other": wall - s["rollout"] - s["updates"],
    }


def run_sb3(config, seed: int) -> dict[str, float]:
    """``sb3_goal_her.train`` at ``config``'s settings, its phases timed."""
    from stable_baselines3 import HerReplayBuffer
    from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
    from stable_baselines3.td3.td3 import TD3

    phases = Phases()
    episodes = config.epochs * config.task.num_envs
    with tempfile.TemporaryDirectory() as out, ExitStack() as stack:
        steps = (("physics", mujoco, "mj_step"), ("gymnasium step", *GYM_STEP))
        _rollout(stack, phases, OffPolicyAlgorithm, "collect_rollouts", steps)
        _timed(stack, phases, "updates", TD3, "train")  # SB3's DDPG is its TD3
        sample = _counted(phases, "her sample", HerReplayBuffer.sample)
        stack.enter_context(mock.patch.object(HerReplayBuffer, "sample", sample))
        start = time.perf_counter()
        summary = train_sb3(config, settings(config), seed, episodes, Path(out))
        wall = time.perf_counter() - start
    s = phases.seconds
    return {
        "wall": wall,
        "loop": summary["wall_s"],
        "env steps": summary["env_steps"],
        "updates": s["her sample calls"],
        "rollout": s["rollout"],
        "physics": s["physics"],
        "gymnasium": s["gymnasium step"] - s["physics"],
        "env wrapper": 0.0,  # SB3 steps the gymnasium env as it is (its EndAtGoal aside)
        "rollout rest": s["rollout"] - s["gymnasium step"],
        "her sample": s["her sample"],
        "update": s["updates"] - s["her sample"],
        "other": wall - s["rollout"] - s["updates"],
    }


def physics_rate(env: dict, steps: int = 2000) -> float:
    """Env steps per second of the task's physics alone: ``mj_step`` of ``n_substeps``."""
    made = make_env(env).unwrapped
    made.reset(seed=0)
    model, data, substeps = made.model, made.data, getattr(made, "n_substeps", 1)
    start = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(model, data, nstep=substeps)
    return steps / (time.perf_counter() - start)


PHASES = ("physics", "gymnasium", "env wrapper", "rollout rest", "her sample", "update", "other")


def tables(runs: dict[str, list[dict]], ceiling: list[float]) -> str:
    ours, sb3 = runs["ours"], runs["sb3"]

    def median(rows, key, scale=1.0):
        return statistics.median(row[key] * scale for row in rows)

    def ratio(key, per=None):
        values = [
            (b[key] / (b[per] or 1)) / (a[key] / (a[per] or 1)) if per else b[key] / a[key]
            for a, b in zip(ours, sb3, strict=True)
        ]
        return f"{statistics.median(values):.2f}x"

    rate = {side: [r["env steps"] / r["rollout"] for r in rows] for side, rows in runs.items()}
    speed = [
        [
            "whole run (s)",
            f"{median(ours, 'wall'):.1f}",
            f"{median(sb3, 'wall'):.1f}",
            ratio("wall"),
        ],
        [
            "training loop (s; no setup, no test)",
            f"{median(ours, 'loop'):.1f}",
            f"{median(sb3, 'loop'):.1f}",
            ratio("loop"),
        ],
        [
            "rollout per env step (ms)",
            *(f"{statistics.median(1e3 / x for x in rate[side]):.2f}" for side in runs),
            ratio("rollout", "env steps"),
        ],
        [
            "rollout env steps/s",
            *(f"{statistics.median(rate[side]):.0f}" for side in runs),
            f"MuJoCo alone: {statistics.median(ceiling):.0f}",
        ],
    ]
    per_update = {
        side: [(r["her sample"] + r["update"]) / max(r["updates"], 1) * 1e3 for r in rows]
        for side, rows in runs.items()
    }
    speed.append(
        [
            "sample + update per update (ms)",
            *(f"{statistics.median(per_update[side]):.2f}" for side in runs),
            f"{statistics.median(b / a for a, b in zip(*per_update.values(), strict=True)):.2f}x",
        ]
    )
    speed.append(
        [
            "env steps, updates",
            *(f"{r[0]['env steps']:.0f}, {r[0]['updates']:.0f}" for r in runs.values()),
            "",
        ]
    )
    header = ["", "ours", "SB3", "SB3 / ours (> 1: ours faster)"]
    where = [
        [
            name,
            *(
                f"{median(rows, name):.1f} ({median(rows, name) / median(rows, 'wall'):.0%})"
                for rows in runs.values()
            ),
        ]
        for name in PHASES
    ]
    return (
        markdown_table(header, speed)
        + "\n\nWhere the time goes (s, share of the whole run):\n\n"
        + markdown_table(["phase", "ours", "SB3"], where)
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--task", default="fetch_reach", help="a gymnasium goal task")
    parser.add_argument("--epochs", type=int, default=20, help="as train.py's epochs=")
    parser.add_argument("--repeats", type=int, default=2, help="alternated rounds")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("overrides", nargs="*", help="more train.py overrides (task.*, algo.*)")
    args = parser.parse_args(argv)
    overrides = [f"epochs={args.epochs}", f"seed={args.seed}", "rerun.enabled=false"]
    config = task_config(args.task, [*overrides, *args.overrides])
    torch.set_num_threads(config.threads)
    command = "python benchmarks/goal_her_speed.py " + " ".join(argv or sys.argv[1:])
    print(environment_header(command), flush=True)
    runs: dict[str, list[dict]] = defaultdict(list)
    ceiling: list[float] = []
    for round_ in range(args.repeats):
        runs["ours"].append(run_ours(config))
        runs["sb3"].append(run_sb3(config, args.seed))
        ceiling.append(physics_rate(config.task.env))
        print(
            f"round {round_ + 1}/{args.repeats}: ours {runs['ours'][-1]['wall']:.1f} s, "
            f"SB3 {runs['sb3'][-1]['wall']:.1f} s, MuJoCo alone {ceiling[-1]:.0f} steps/s",
            flush=True,
        )
    print(f"\n{args.task}, {args.epochs} epochs of {config.task.num_envs} episodes:\n")
    print(tables(runs, ceiling))
    return 0


if __name__ == "__main__":
    sys.exit(main())
