"""Stable-Baselines3's DDPG + ``HerReplayBuffer`` on a gymnasium goal task, as the outside
reference of the robotics study (``sweeps/robotics.sh``, ``docs/results/robotics/``).

    python benchmarks/sb3_goal_her.py --task fetch_reach --seed 0 --epochs 100 --out DIR

It runs at this project's settings for the task by construction: the learner's settings are
read from the config that ``python train.py algo=her task=<task>`` composes (network, batch,
γ, τ, learning rate, noise, warm-up, HER's relabelled share, conf/tuning/<task>.yaml), and
the env is the task's own gymnasium id and arguments, ending where it first reaches its goal
as ``GoalGymEnv`` does. Updates come as ours do: ``algo.updates_per_epoch`` per
``task.num_envs`` episodes, so SB3 takes that many divided by ``num_envs`` after each episode.
SB3's DDPG has one learning rate for both networks: ``algo.lr`` (the task's tuning sets
``algo.ddpg.actor_lr`` equal to it).

Writes into DIR ``episodes.csv`` (each training episode's env steps, success and wall time,
in order), ``summary.json`` (the budget, wall time, first episode and env step at which the
moving success over the last 50 episodes reaches 90 %, and the greedy test success over
``eval_episodes`` episodes) and ``settings.json`` (what SB3 was given).
"""

from __future__ import annotations

import argparse
import csv
import importlib
import json
import sys
import time
from collections import deque
from pathlib import Path

import gymnasium
import numpy as np
import torch
from hydra import compose, initialize_config_dir

from ber_torchrl.config import register_configs, validate
from ber_torchrl.episodes import EPISODE_WINDOW

ROOT = Path(__file__).resolve().parents[1]
LEVEL = 0.9


class EndAtGoal(gymnasium.Wrapper):
    """Terminates an episode where it first reaches its goal, as every env here does, and
    writes that under ``info["is_success"]``. The goal test is ours (``GoalGymEnv``): the
    env's sparse reward at least that of the goal reached exactly, since the envs name their
    own flag differently (FetchReach ``is_success``, PointMaze ``success``)."""

    def step(self, action):
        observation, reward, terminated, truncated, info = super().step(action)
        goal, rewarded = observation["desired_goal"], self.unwrapped.compute_reward
        reached = rewarded(observation["achieved_goal"], goal, info) >= rewarded(goal, goal, info)
        info = {**info, "is_success": float(reached)}
        return observation, reward, terminated or bool(reached), truncated, info


def task_config(task: str, overrides: list[str]):
    """The validated config of ``python train.py algo=her task=<task> <overrides>``."""
    register_configs()
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return validate(compose("config", [f"task={task}", "algo=her", *overrides]))


def make_env(env: dict) -> gymnasium.Env:
    importlib.import_module(env["register"])
    made = gymnasium.make(env["env_id"], **(env.get("gym_kwargs") or {}))
    return EndAtGoal(made)


def settings(config) -> dict:
    """SB3's DDPG arguments from the task's learner settings."""
    algo, task = config.algo, config.task
    per_episode = algo.updates_per_epoch // task.num_envs
    return {
        "learning_rate": algo.lr,
        "buffer_size": algo.buffer_size,
        "learning_starts": algo.warmup_epochs * task.num_envs * task.env["max_steps"],
        "batch_size": algo.batch_size,
        "tau": algo.tau,
        "gamma": algo.gamma,
        "train_freq": [1, "episode"],
        "gradient_steps": per_episode,
        "policy_kwargs": {"net_arch": list(algo.hidden_sizes)},
        "noise_sigma": algo.ddpg.noise_sigma,
        "n_sampled_goal": round(algo.her.ratio / (1 - algo.her.ratio)),  # 0.8 → 4
        "goal_selection_strategy": algo.her.strategy,
    }


def train(config, given: dict, seed: int, episodes: int, out: Path) -> dict:
    """SB3 DDPG + HER for ``episodes`` episodes; each one's figures into ``episodes.csv``."""
    from stable_baselines3 import DDPG, HerReplayBuffer
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.noise import NormalActionNoise

    env = make_env(config.task.env)
    size = env.action_space.shape[-1]
    kwargs = {k: v for k, v in given.items() if k not in ("noise_sigma", "n_sampled_goal")}
    kwargs.pop("goal_selection_strategy")
    model = DDPG(
        "MultiInputPolicy",
        env,
        action_noise=NormalActionNoise(np.zeros(size), given["noise_sigma"] * np.ones(size)),
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs={
            "n_sampled_goal": given["n_sampled_goal"],
            "goal_selection_strategy": given["goal_selection_strategy"],
        },
        **{**kwargs, "train_freq": tuple(kwargs["train_freq"])},
        device="cpu",
        seed=seed,
        verbose=0,
    )
    window: deque[float] = deque(maxlen=EPISODE_WINDOW)
    rows: list[dict] = []
    start = time.perf_counter()

    class Episodes(BaseCallback):
        def _on_step(self) -> bool:
            for done, info in zip(self.locals["dones"], self.locals["infos"], strict=True):
                if done:
                    window.append(float(info["is_success"]))
                    rows.append(
                        {
                            "episode": len(rows) + 1,
                            "env_steps": self.num_timesteps,
                            "success": int(info["is_success"]),
                            "success_mean50": sum(window) / len(window),
                            "wall_s": round(time.perf_counter() - start, 3),
                        }
                    )
                    if len(rows) % 50 == 0:
                        print(f"sb3_her seed {seed}: episode {len(rows)}/{episodes}", flush=True)
            return len(rows) < episodes

    model.learn(total_timesteps=10**9, callback=Episodes())
    wall = time.perf_counter() - start
    with open(out / "episodes.csv", "w", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    reached = next(
        (r for r in rows if r["episode"] >= EPISODE_WINDOW and r["success_mean50"] >= LEVEL), None
    )
    return {
        "task": config.task.name,
        "seed": seed,
        "episodes": len(rows),
        "env_steps": model.num_timesteps,
        "wall_s": wall,
        "final_success_mean50": rows[-1]["success_mean50"],
        "episodes_to_90": reached and reached["episode"],
        "env_steps_to_90": reached and reached["env_steps"],
        "eval_success": test(model, env, config.eval_episodes),
    }


def test(model, env: gymnasium.Env, episodes: int) -> float:
    """The greedy policy's success over ``episodes`` fresh episodes."""
    successes = 0
    for _ in range(episodes):
        observation, _ = env.reset()
        done, info = False, {"is_success": 0.0}
        while not done:
            action, _ = model.predict(observation, deterministic=True)
            observation, _, terminated, truncated, info = env.step(action)
            done = terminated or truncated
        successes += bool(info["is_success"])
    return successes / max(episodes, 1)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--task", required=True, help="a gymnasium goal task: fetch_reach, …")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--epochs", type=int, required=True, help="as train.py's epochs=")
    parser.add_argument("--out", type=Path, required=True, help="a directory not yet there")
    parser.add_argument("overrides", nargs="*", help="more train.py overrides (task.*, algo.*)")
    args = parser.parse_args(argv)
    config = task_config(args.task, args.overrides)
    if "env_id" not in config.task.env:
        parser.error(f"--task {args.task}: not a gymnasium goal task (no task.env.env_id)")
    if args.out.exists():
        parser.error(f"--out {args.out}: exists already; choose another directory")
    given = settings(config)
    torch.set_num_threads(config.threads)  # as train.py: small networks run fastest on one
    episodes = args.epochs * config.task.num_envs
    print(f"sb3_her on {args.task}, seed {args.seed}, {episodes} episodes, into {args.out}")
    partial = args.out.with_name(args.out.name + ".partial")
    partial.mkdir(parents=True, exist_ok=True)
    (partial / "settings.json").write_text(json.dumps(given, indent=2) + "\n")
    summary = train(config, given, args.seed, episodes, partial)
    (partial / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    partial.rename(args.out)  # complete or absent: a killed run leaves only the .partial
    print(
        f"done: {summary['episodes']} episodes, {summary['env_steps']} env steps in "
        f"{summary['wall_s']:.0f} s, moving success {summary['final_success_mean50']:.2f}, "
        f"test success {summary['eval_success']:.2f}; files in {args.out}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
