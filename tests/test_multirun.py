"""Seed sweeps run through Hydra's joblib launcher and submitit's local executor."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("launcher", ["joblib", "submitit_local"])
def test_seed_sweep_writes_one_run_per_seed_and_reports_progress(tmp_path, launcher):
    result = subprocess.run(
        [
            sys.executable,
            "train.py",
            "-m",
            f"hydra/launcher={launcher}",
            "algo=dqn",
            "task=bitflip",
            "seed=0,1",
            "epochs=3",
            "task.n_bits=3",
            "eval_episodes=2",
            f"hydra.sweep.dir={tmp_path}",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    summaries = sorted(p.parent.name for p in tmp_path.glob("*/summary.json"))
    assert summaries == ["bitflip_dqn_seed0_0", "bitflip_dqn_seed1_1"]
    # submitit's jobs write where Slurm's would, into their log files
    logs = [p.read_text() for p in tmp_path.glob(".submitit/*/*_log.out")]
    output = result.stdout if launcher == "joblib" else "".join(logs)
    assert output.count(": epoch 3/3 (100 %)") == 2  # progress lines, not bars
    assert output.count("done: 3 epochs") == 2


def test_rerun_sweep_with_resume_auto_skips_its_finished_jobs(tmp_path):
    command = [
        sys.executable,
        "train.py",
        "-m",
        "seed=0,1",
        "epochs=3",
        "task.n_bits=3",
        "eval_episodes=2",
        "resume=auto",
        f"hydra.sweep.dir={tmp_path}",
    ]
    first = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert first.returncode == 0, first.stderr[-2000:]
    before = {p: p.read_bytes() for p in tmp_path.glob("*/metrics.csv")}
    again = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0 and again.stdout.count("finished already") == 2
    assert {p: p.read_bytes() for p in tmp_path.glob("*/metrics.csv")} == before
