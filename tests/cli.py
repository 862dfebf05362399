"""Running train.py as a user does, and reading what it left in a run directory."""

from __future__ import annotations

import csv
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: A small bit-flip run: 40 epochs, checkpointed every 5.
RUN = ["task.n_bits=3", "epochs=40", "checkpoint_every=5", "eval_episodes=5", "threads=1"]


def train_cli(run_dir, *overrides, wait=True, **popen):
    """``python train.py <overrides> hydra.run.dir=<run_dir>``: its result, or the process."""
    command = [sys.executable, "train.py", *overrides]
    if run_dir is not None:
        command.append(f"hydra.run.dir={run_dir}")
    if not wait:
        return subprocess.Popen(
            command, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **popen
        )
    return subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=300, **popen)


def killed_after(run_dir, rows, *overrides):
    """``train_cli(run_dir, *overrides)`` killed with SIGKILL once metrics.csv holds more than
    ``rows`` lines (the header and ``rows`` epochs); the process, ended."""
    process = train_cli(run_dir, *overrides, wait=False)
    path = Path(run_dir) / "metrics.csv"
    while not (path.is_file() and len(path.read_text().splitlines()) > rows):
        assert process.poll() is None, "the run ended before it could be killed"
        time.sleep(0.05)
    process.kill()
    process.wait()
    return process


def finished_run(run_dir, *overrides):
    """``run_dir`` after a run of ``overrides`` there (no recording) that finished."""
    result = train_cli(run_dir, *overrides, "rerun.enabled=false")
    assert result.returncode == 0, result.stderr[-2000:]
    return run_dir


def metrics(run_dir):
    """metrics.csv without the wall clock, the one column that may differ."""
    with (Path(run_dir) / "metrics.csv").open() as f:
        return [{k: v for k, v in row.items() if k != "wall_s"} for row in csv.DictReader(f)]


def files(run_dir):
    """Every file under ``run_dir`` (snapshots too) and its bytes."""
    run_dir = Path(run_dir)
    return {
        str(p.relative_to(run_dir)): p.read_bytes()
        for p in sorted(run_dir.rglob("*"))
        if p.is_file()
    }


def benchmark(script: str, *args: str) -> subprocess.CompletedProcess:
    """``python benchmarks/<script> <args>`` from the repository root, its output captured."""
    command = [sys.executable, f"benchmarks/{script}", *args]
    return subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=120)
