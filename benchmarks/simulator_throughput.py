"""Simulated actuation periods per wall-second of the snake simulator, against batch size.

One period = one env step: a random action (Eqs. 9-11) integrated at the converged step for
B robots at once, under ``torch.set_num_threads(1)``, by today's two paths:

* ``reference``: :func:`pneumatic.simulate_period`, torch eager, float32, with its per-step
  stability check (the path before issue 13, kept as the tested reference);
* ``fused``: :func:`fused.fused_period`, the numba kernel the env uses by default (float64
  inside, float32 out, stability proved once per (dt, robot) by ``check_step_size``).

The two alternate in rounds so that load from other processes hits both; the ratio is the
median of the per-round ratios. Then the targets of issues 23 and 35 through
``SoftSnakeEnv.step``, at B = 1, 10 (the study's) and 256: the env step alternates with the
kernel alone, so that the env's share is measured under the same load, and with the env's torch
step before issue 35 (a frozen copy, here only). The float64 ``solve_ivp`` oracle of the tests
(DOP853, rtol 1e-10) runs one robot at a time. ``--write`` replaces the generated head of the
"Simulator throughput" section of docs/benchmarks.md (up to its first subsection).

    python benchmarks/simulator_throughput.py [--seconds 6] [--rounds 3] [--write]
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import os
import platform
import re
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch
import torchrl
from tensordict import TensorDict, TensorDictBase

from ber_torchrl.envs.partial_steps import keep_unstepped, on_rows, stepped_rows
from ber_torchrl.envs.physics.fused import PERIODS
from ber_torchrl.envs.physics.pneumatic import PneumaticParams
from ber_torchrl.envs.snake import TASK_DEFAULTS, SoftSnakeEnv, wave_direction
from ber_torchrl.envs.snake_state import STATE_DIM, make_state, motion, start_com

DEFAULT_DT = TASK_DEFAULTS.dt

ROOT = Path(__file__).resolve().parents[1]
BATCHES = (1, 4, 16, 64, 256)
SECTION = "## Simulator throughput"
# Issues 23 and 35: periods/s through SoftSnakeEnv.step, one thread.
TARGETS = {1: 2_000, 256: 20_000}
ENV_BATCHES = (1, 10, 256)  # and the study's B = 10


def _load_oracle():
    path = ROOT / "tests" / "physics" / "serpentine_oracle.py"
    spec = importlib.util.spec_from_file_location("serpentine_oracle", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def physics_step(batch: int, params: PneumaticParams, physics: str):
    """One period of ``batch`` robots under random actions, by ``physics``; a closure."""
    g = torch.Generator().manual_seed(0)
    state, previous = torch.zeros(batch, 6), torch.zeros(batch, 2)
    period = PERIODS[physics]

    def one_period():
        nonlocal state, previous
        action = torch.rand(batch, 3, generator=g) * 2 - 1
        b_a = action[:, :2] * params.b_m
        c = torch.where(action[:, 2] >= 0, 1.0, -1.0)
        state, previous = period(b_a, previous, c, state, DEFAULT_DT, params), b_a

    return one_period


class TorchStepSnakeEnv(SoftSnakeEnv):
    """The env with its step as it was before issue 35 (at e023ba4): the bookkeeping in torch
    ops, ~75 a step. Frozen here, for the alternation only."""

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict["action"]
        if tuple(action.shape) != (*self.batch_size, 3):
            raise ValueError(f"'action' must have shape {(*self.batch_size, 3)}")
        low, high = torch.aminmax(action)
        if not (math.isfinite(low) and math.isfinite(high)):
            raise ValueError("'action' contains NaN or inf")
        action = action.to(self.dtype).clamp(-1.0, 1.0)
        state, goal = tensordict[self.state_key], tensordict[self.goal_key]
        history, rows = tensordict[self.history_key], stepped_rows(self, tensordict)
        b_m = self.params.b_m
        moved = on_rows(
            rows,
            PERIODS[self.physics],
            action[..., :2].reshape(-1, 2) * b_m,
            history[..., :2].reshape(-1, 2) * b_m,
            wave_direction(action).reshape(-1),
            motion(state.reshape(-1, STATE_DIM)),
            dt=self.dt,
            params=self.params,
        )
        next_state = make_state(moved.reshape(*self.batch_size, -1), start_com(state))
        next_history = torch.cat([self.history_entry(action), history[..., :2]], dim=-1)
        step_count = tensordict["step_count"] + 1
        reward, terminated, target = self._outcome(next_state, goal)
        truncated = (step_count >= self.max_steps) & ~terminated
        observation = torch.cat([target, next_history], dim=-1)
        out = self._observe(next_state, goal, next_history, step_count, observation)
        out.update(reward=reward, terminated=terminated, truncated=truncated)
        out["done"] = terminated | truncated
        out = TensorDict(out, batch_size=self.batch_size, device=self.device)
        return keep_unstepped(tensordict, out, rows)


def env_step(batch: int, env_class: type[SoftSnakeEnv] = SoftSnakeEnv):
    """One ``env_class.step`` (the fused physics plus TensorDict bookkeeping) under
    ``torch.no_grad``, as ``trials.run_trials`` steps it; a closure."""
    env = env_class(batch_size=batch, max_steps=10**9)
    td = env.reset()
    g = torch.Generator().manual_seed(0)

    def one_step():
        nonlocal td
        with torch.no_grad():
            td["action"] = torch.rand(batch, 3, generator=g) * 2 - 1
            td = env.step(td)["next"]

    return one_step


def alternated(fns: dict, batch: int, seconds: float, rounds: int) -> dict:
    """Periods per wall-second of each closure, alternating them in ``rounds`` rounds of
    ``seconds / rounds`` each: {name: [rate per round]}."""
    for fn in fns.values():
        fn()  # warm-up (numba loads its cached kernel)
    rates = {name: [] for name in fns}
    for _ in range(rounds):
        for name, fn in fns.items():
            done, start = 0, time.perf_counter()
            while time.perf_counter() - start < seconds / rounds:
                fn()
                done += 1
            rates[name].append(done * batch / (time.perf_counter() - start))
    return rates


def oracle_rate(seconds: float, params: PneumaticParams) -> float:
    oracle = _load_oracle()
    rng = np.random.default_rng(0)

    def one_period():
        b = rng.uniform(-params.b_m, params.b_m, size=4)
        oracle.oracle_period(b[:2], b[2:], 1.0 if b[0] >= 0 else -1.0, params)

    return statistics.median(alternated({"oracle": one_period}, 1, seconds, 1)["oracle"])


def machine() -> str:
    cpu = platform.processor() or "unknown CPU"
    if Path("/proc/cpuinfo").exists():
        found = re.search(r"model name\s*:\s*(.*)", Path("/proc/cpuinfo").read_text())
        cpu = found.group(1) if found else cpu
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    return (
        f"{cpu}, {os.cpu_count()} cores (load average {load} at the start); Python "
        f"{sys.version.split()[0]}, torch {torch.__version__}, torchrl {torchrl.__version__}"
    )


def _ratio(rates: dict, over: str, under: str) -> float:
    return statistics.median(a / b for a, b in zip(rates[over], rates[under], strict=True))


def _target(batch: int, rate: float) -> str:
    target = TARGETS.get(batch)
    return "–" if target is None else f"{target:,}: {'met' if rate >= target else 'missed'}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=6.0, help="timing budget per cell")
    parser.add_argument("--rounds", type=int, default=3, help="alternations per cell")
    parser.add_argument("--write", action="store_true", help="update docs/benchmarks.md")
    args = parser.parse_args()
    torch.set_num_threads(1)
    params = PneumaticParams()
    header = machine()
    kernels = [
        "| batch B | reference (torch eager) | fused (numba) | fused / reference |",
        "|---|---|---|---|",
    ]
    for batch in BATCHES:
        fns = {p: physics_step(batch, params, p) for p in PERIODS}
        rates = alternated(fns, batch, args.seconds, args.rounds)
        ref, fused = (statistics.median(rates[p]) for p in ("reference", "fused"))
        ratio = _ratio(rates, "fused", "reference")
        kernels.append(f"| {batch} | {ref:,.0f} | {fused:,.0f} | **{ratio:,.0f}x** |")
        print(kernels[-1], flush=True)
    env = [
        "| batch B | fused kernel alone | torch step (before) | `SoftSnakeEnv.step` "
        "| env / kernel | env / before | target (env) |",
        "|---|---|---|---|---|---|---|",
    ]
    for batch in ENV_BATCHES:
        fns = {
            "kernel": physics_step(batch, params, "fused"),
            "before": env_step(batch, TorchStepSnakeEnv),
            "env": env_step(batch),
        }
        rates = alternated(fns, batch, args.seconds, args.rounds)
        kernel, before, stepped = (statistics.median(rates[k]) for k in fns)
        ratios = f"{_ratio(rates, 'env', 'kernel'):.2f} | **{_ratio(rates, 'env', 'before'):.2f}x**"
        cells = f"{kernel:,.0f} | {before:,.0f} | {stepped:,.0f} | {ratios}"
        env.append(f"| {batch} | {cells} | {_target(batch, stepped)} |")
        print(env[-1], flush=True)
    oracle = oracle_rate(args.seconds, params)
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    text = "\n".join(
        [
            SECTION,
            "",
            "Command: `python benchmarks/simulator_throughput.py --seconds "
            f"{args.seconds:g} --rounds {args.rounds} --write`",
            "",
            f"Machine: {header}; one thread; load average {load} at the end.",
            "",
            f"RK4 at dt = {DEFAULT_DT} s ({round(params.period / DEFAULT_DT)} steps per period), "
            f"N = {params.body.n_segments} segments, random actions (seed 0). Reference = "
            "`simulate_period`, torch eager float32 with the per-step stability check (the "
            "path before issue 13); fused = `fused_period`, the numba kernel (float64 inside), "
            "the env's default. Cells: periods per wall-second, median of "
            f"{args.rounds} alternated rounds; the ratio is the median of the per-round "
            f"ratios. Oracle (float64 `solve_ivp`, DOP853, rtol 1e-10, one robot): "
            f"{oracle:.2f} periods/s.",
            "",
            *kernels,
            "",
            "Through the env (issues 23 and 35's targets; under `torch.no_grad`, as the trials "
            "step it), alternated with the kernel alone (a float32 state, as the env's) and "
            "with the env's torch step before issue 35 (`TorchStepSnakeEnv`, frozen in the "
            "benchmark); env / before is the median of the per-round ratios:",
            "",
            *env,
            "",
        ]
    )
    text += "\n"  # a blank line before the hand-written subsections
    print(text)
    if args.write:
        path = ROOT / "docs" / "benchmarks.md"
        old = path.read_text() if path.exists() else "# Benchmarks\n\n"
        # Replace our generated head (up to the next heading) and keep everything else.
        pattern = re.compile(re.escape(SECTION) + r".*?(?=^#{2,3} |\Z)", re.S | re.M)
        new = (
            pattern.sub(lambda _: text, old)
            if pattern.search(old)
            else old.rstrip() + "\n\n" + text
        )
        path.write_text(new)


if __name__ == "__main__":
    main()
