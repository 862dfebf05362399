"""Simulated actuation periods per wall-second of the snake simulator, against batch size.

One period = one env step: the pneumatic field of a random action (Eqs. 9-11) integrated by
:func:`pneumatic.simulate_period` at the converged step (float32, RK4, stability check
included), for B robots at once, eager and with ``compile=True`` (timed after the compile),
under ``torch.set_num_threads(1)`` and ``(2)``. The float64
``solve_ivp`` oracle of the tests (DOP853, rtol 1e-10) runs one robot at a time; the ratio
column is our rate over the oracle's. ``--write`` replaces the "Simulator throughput"
section of docs/benchmarks.md.

    python benchmarks/simulator_throughput.py [--seconds 2] [--write]
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import platform
import re
import sys
import time
from pathlib import Path

import numpy as np
import torch
import torchrl

from ber_torchrl.envs.physics.pneumatic import PneumaticParams, simulate_period
from ber_torchrl.envs.snake import TASK_DEFAULTS, SoftSnakeEnv

DEFAULT_DT = TASK_DEFAULTS.dt

ROOT = Path(__file__).resolve().parents[1]
BATCHES = (1, 4, 16, 64, 256)
SECTION = "## Simulator throughput"
NOTE = (
    "Compiled = `simulate(..., compile=True)` / `SoftSnakeEnv(compile_physics=True)`, timed "
    "after its one-off compile (~10-20 s per batch size). Small tensors on two cores: one "
    "thread is faster at every batch size, and two threads collapse when the machine is "
    "shared (see the load average); train with `torch.set_num_threads(1)` and the compiled "
    "simulator."
)


def _load_oracle():
    path = ROOT / "tests" / "physics" / "serpentine_oracle.py"
    spec = importlib.util.spec_from_file_location("serpentine_oracle", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def physics_rate(
    batch: int, seconds: float, params: PneumaticParams, compile: bool
) -> tuple[float, float]:
    """Periods per second of :func:`simulate_period` on ``batch`` robots, random actions."""
    g = torch.Generator().manual_seed(0)
    pose, velocity = torch.zeros(batch, 3), torch.zeros(batch, 3)
    previous = torch.zeros(batch, 2)

    def one_period():
        nonlocal pose, velocity, previous
        action = torch.rand(batch, 3, generator=g) * 2 - 1
        b_a = action[:, :2] * params.b_m
        c = torch.where(action[:, 2] >= 0, 1.0, -1.0)
        out = simulate_period(b_a, previous, c, pose, velocity, DEFAULT_DT, params, compile)
        pose, velocity, previous = out.pose[-1], out.velocity[-1], b_a

    return _rate(one_period, batch, seconds)


def env_rate(batch: int, seconds: float) -> tuple[float, float]:
    """Periods per second of ``SoftSnakeEnv.step`` (physics plus TensorDict bookkeeping)."""
    env = SoftSnakeEnv(batch_size=batch, max_steps=10**9)
    td = env.reset()
    g = torch.Generator().manual_seed(0)

    def one_step():
        nonlocal td
        td["action"] = torch.rand(batch, 3, generator=g) * 2 - 1
        td = env.step(td)["next"]

    return _rate(one_step, batch, seconds)


def oracle_rate(seconds: float, params: PneumaticParams) -> tuple[float, float]:
    oracle = _load_oracle()
    rng = np.random.default_rng(0)

    def one_period():
        b = rng.uniform(-params.b_m, params.b_m, size=4)
        oracle.oracle_period(b[:2], b[2:], 1.0 if b[0] >= 0 else -1.0, params)

    return _rate(one_period, 1, seconds)


def _rate(fn, batch: int, seconds: float) -> tuple[float, float]:
    """(periods per wall-second, periods per CPU-second of this process)."""
    fn()  # warm-up (and compile)
    done, start, cpu = 0, time.perf_counter(), time.process_time()
    while time.perf_counter() - start < seconds:
        fn()
        done += 1
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    return done * batch / wall, done * batch / cpu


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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0, help="timing budget per cell")
    parser.add_argument("--write", action="store_true", help="update docs/benchmarks.md")
    args = parser.parse_args()
    params = PneumaticParams()
    header = machine()
    rates = {}
    # One compiled graph per batch size (and thread setting) must fit in dynamo's cache.
    torch._dynamo.config.cache_size_limit = 64
    for threads in (1, 2):
        torch.set_num_threads(threads)
        for batch in BATCHES:
            for compile in (False, True):
                rates[threads, batch, compile] = physics_rate(batch, args.seconds, params, compile)
        rates[threads, "env", False] = env_rate(64, args.seconds)
    oracle = oracle_rate(args.seconds, params)

    rows = [
        "| batch B | eager, 1 thread | eager, 2 threads | compiled, 1 thread "
        "| compiled, 2 threads | best / oracle |",
        "|---|---|---|---|---|---|",
    ]

    def cell(rate: tuple[float, float]) -> str:
        return f"{rate[0]:,.0f} ({rate[1]:,.0f})"

    for batch in BATCHES:
        cells = [rates[t, batch, c] for c in (False, True) for t in (1, 2)]
        best = max(wall for wall, _ in cells)
        rows.append(f"| {batch} | {' | '.join(map(cell, cells))} | {best / oracle[0]:,.0f}x |")
    one, two = rates[1, "env", False], rates[2, "env", False]
    rows.append(
        f"| 64, `SoftSnakeEnv.step` (eager) | {cell(one)} | {cell(two)} | – | – "
        f"| {max(one[0], two[0]) / oracle[0]:,.0f}x |"
    )
    text = "\n".join(
        [
            SECTION,
            "",
            "Command: `python benchmarks/simulator_throughput.py --seconds "
            f"{args.seconds:g} --write`",
            "",
            f"Machine: {header}.",
            "",
            f"Float32, RK4 at dt = {DEFAULT_DT} s ({round(params.period / DEFAULT_DT)} steps per "
            f"period), N = {params.body.n_segments} segments, random actions, stability check "
            f"included. Oracle (float64 `solve_ivp`, DOP853, rtol 1e-10, one robot): "
            f"{oracle[0]:.2f} periods/s. Cells: periods per wall-second (per CPU-second of the "
            "benchmark process in brackets — the two differ when the machine is shared).",
            "",
            *rows,
            "",
            NOTE,
            "",
        ]
    )
    print(text)
    if args.write:
        path = ROOT / "docs" / "benchmarks.md"
        old = path.read_text() if path.exists() else "# Benchmarks\n\n"
        # Replace our section (up to the next "## " heading) and keep everyone else's.
        pattern = re.compile(re.escape(SECTION) + r".*?(?=^## |\Z)", re.S | re.M)
        new = (
            pattern.sub(lambda _: text, old)
            if pattern.search(old)
            else old.rstrip() + "\n\n" + text
        )
        path.write_text(new)


if __name__ == "__main__":
    main()
