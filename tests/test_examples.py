"""examples/ber_ddpg.py, Algorithm 1 in one file, runs as a user runs it."""

import subprocess
import sys

from tests.cli import ROOT


def test_the_ber_ddpg_example_trains_and_prints_its_success_curve():
    command = [sys.executable, "examples/ber_ddpg.py", "--epochs", "10", "--envs", "2"]
    command += ["--max-steps", "4", "--updates", "2"]
    result = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    # P_{t,b} counts episodes: 0.5 exp(-0.002 * 20) after 10 epochs of 2
    assert result.stdout.splitlines() == ["epoch 10: success 0.00 (last 10 epochs), P_tb 0.480"]
