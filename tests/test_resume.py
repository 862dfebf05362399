"""Nothing lost, nothing silent: checkpoints, resume, determinism and guarded numerics."""

import csv
import math
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from ber_torchrl.checkpoint import CheckpointError, read_checkpoint
from ber_torchrl.training import NumericsError, train

ROOT = Path(__file__).resolve().parents[1]
RUN = ["task.n_bits=3", "epochs=40", "checkpoint_every=5", "eval_episodes=5", "threads=1"]


def _train_cli(run_dir, *overrides, wait=True):
    command = [sys.executable, "train.py", *overrides, f"hydra.run.dir={run_dir}"]
    if not wait:
        return subprocess.Popen(
            command, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
        )
    return subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=300)


def _metrics(run_dir):
    """metrics.csv without the wall clock, the one column that may differ."""
    with (run_dir / "metrics.csv").open() as f:
        return [{k: v for k, v in row.items() if k != "wall_s"} for row in csv.DictReader(f)]


def _snapshot(run_dir):
    return {p.name: p.read_bytes() for p in sorted(run_dir.iterdir()) if p.is_file()}


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("finished")
    result = _train_cli(run_dir, "algo=ber", *RUN)
    assert result.returncode == 0, result.stderr[-2000:]
    return run_dir


@pytest.mark.parametrize("algo", ["ber", "ber_her"])
def test_killed_run_resumes_to_the_uninterrupted_result(tmp_path, finished_run, algo):
    reference = finished_run
    if algo != "ber":
        reference = tmp_path / "reference"
        assert _train_cli(reference, f"algo={algo}", *RUN).returncode == 0
    run_dir = tmp_path / "killed"
    process = _train_cli(run_dir, f"algo={algo}", *RUN, wait=False)
    metrics = run_dir / "metrics.csv"
    while not (metrics.is_file() and len(metrics.read_text().splitlines()) > 22):
        assert process.poll() is None, "the run ended before it could be killed"
        time.sleep(0.05)
    process.kill()
    process.wait()
    assert not (run_dir / "summary.json").exists()
    result = _train_cli(run_dir, f"algo={algo}", *RUN, "resume=auto")
    assert result.returncode == 0, result.stderr[-2000:]
    resumed = _metrics(run_dir)
    assert [int(row["epoch"]) for row in resumed] == list(range(40))  # each epoch once
    assert resumed == _metrics(reference)


def test_same_config_and_seed_give_identical_metrics(tmp_path, config_factory):
    config = config_factory("algo=ber_her", *RUN[:2], "eval_episodes=0", "rerun.enabled=false")
    train(config, tmp_path / "a")
    train(config, tmp_path / "b")
    assert _metrics(tmp_path / "a") == _metrics(tmp_path / "b")


def test_finished_run_directory_is_refused_without_resume_or_overwrite(finished_run):
    before = _snapshot(finished_run)
    result = _train_cli(finished_run, "algo=ber", *RUN)
    assert result.returncode == 2 and "already holds a finished run" in result.stderr
    assert _snapshot(finished_run) == before


def test_resume_of_a_finished_run_does_nothing(finished_run):
    before = _snapshot(finished_run)
    result = _train_cli(finished_run, "algo=ber", *RUN, "resume=auto")
    assert result.returncode == 0 and "finished already" in result.stdout
    assert _snapshot(finished_run) == before


def test_overwrite_starts_afresh(tmp_path):
    run_dir = tmp_path / "run"
    assert _train_cli(run_dir, *RUN[:2], "epochs=3", "eval_episodes=0").returncode == 0
    result = _train_cli(run_dir, *RUN[:2], "epochs=4", "eval_episodes=0", "overwrite=true")
    assert result.returncode == 0 and len(_metrics(run_dir)) == 4


@pytest.mark.parametrize(
    "override, key",
    [
        ("algo=dqn", "algo.name"),
        ("algo.hidden_sizes=[64]", "algo.hidden_sizes"),
        ("task.n_bits=4", "task.n_bits"),
    ],
)
def test_mismatched_checkpoint_is_refused_and_the_run_left_untouched(
    tmp_path, finished_run, override, key
):
    run_dir = tmp_path / "copy"
    run_dir.mkdir()
    for name, data in _snapshot(finished_run).items():
        (run_dir / name).write_bytes(data)
    (run_dir / "summary.json").unlink()  # a stopped run
    before = _snapshot(run_dir)
    result = _train_cli(run_dir, "algo=ber", *RUN, override, f"resume={run_dir}")
    assert result.returncode == 2 and key in result.stderr
    assert _snapshot(run_dir) == before


def test_corrupted_checkpoint_is_refused_and_the_run_left_untouched(tmp_path):
    run_dir = tmp_path / "corrupt"
    run_dir.mkdir()
    (run_dir / "checkpoint.pt").write_bytes(b"not a checkpoint")
    (run_dir / "metrics.csv").write_text("epoch\n0\n")
    before = _snapshot(run_dir)
    result = _train_cli(run_dir, *RUN, f"resume={run_dir}")
    assert result.returncode == 2 and "unreadable checkpoint" in result.stderr
    assert "Traceback" not in result.stderr and _snapshot(run_dir) == before


def test_checkpoint_is_written_atomically(finished_run, config_factory):
    assert not list(finished_run.glob("*.tmp"))
    state = read_checkpoint(finished_run, config_factory("algo=ber", *RUN))
    assert state["loop"]["epoch"] == 40 and state["replay"]["backward_replay"]["data"] is not None


def test_missing_checkpoint_names_the_directory(tmp_path, config_factory):
    with pytest.raises(CheckpointError, match="no checkpoint.pt"):
        read_checkpoint(tmp_path, config_factory())


def test_resume_of_a_missing_run_is_refused_without_creating_it(tmp_path):
    missing = tmp_path / "no_such_run"
    result = subprocess.run(
        [sys.executable, "train.py", f"resume={missing}"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 2 and not missing.exists()
    assert (
        result.stderr.strip() == f"error: resume: {missing} holds no checkpoint.pt to resume from"
    )


def test_non_finite_observation_stops_the_run_naming_epoch_and_quantity(
    tmp_path, config_factory, monkeypatch
):
    import ber_torchrl.envs.bitflip as bitflip

    monkeypatch.setattr(
        bitflip,
        "bitflip_policy_input",
        lambda s, g: torch.full((*s.shape[:-1], 2 * s.shape[-1]), math.nan),
    )
    with pytest.raises(NumericsError, match="epoch 0: non-finite observation"):
        train(config_factory(*RUN[:1], "rerun.enabled=false"), tmp_path)


def test_non_finite_loss_stops_the_run_naming_epoch_and_quantity(
    tmp_path, config_factory, monkeypatch
):
    from ber_torchrl.learners.base import Learner

    monkeypatch.setattr(Learner, "update", lambda self, batch: {"loss": torch.tensor(math.inf)})
    with pytest.raises(NumericsError, match="epoch 1: non-finite loss"):
        train(config_factory(*RUN[:1], "rerun.enabled=false"), tmp_path)


def test_sigterm_stops_at_an_epoch_boundary_with_a_checkpoint(tmp_path, config_factory):
    import signal

    run_dir = tmp_path / "stopped"
    process = _train_cli(run_dir, "algo=ber", *RUN, "checkpoint_every=1000", wait=False)
    metrics = run_dir / "metrics.csv"
    while not (metrics.is_file() and len(metrics.read_text().splitlines()) > 5):
        assert process.poll() is None, "the run ended before it could be stopped"
        time.sleep(0.05)
    process.send_signal(signal.SIGTERM)
    assert process.wait(timeout=120) == 0
    state = read_checkpoint(run_dir, config_factory("algo=ber", *RUN))
    assert state["loop"]["epoch"] == len(_metrics(run_dir)) < 40
    assert not (run_dir / "summary.json").exists()


def test_resumed_td3_keeps_the_phase_of_its_delayed_policy_update(tmp_path, config_factory):
    # 3 updates per epoch and a delay of 2: the phase after an epoch is odd, not 0.
    run = ["algo=td3", "task=fixed_target", "task.num_envs=2", "task.max_steps=4"]
    run += ["algo.updates_per_epoch=3", "algo.warmup_epochs=1", "eval_episodes=0"]
    run += ["rerun.enabled=false"]
    train(config_factory(*run, "epochs=4"), tmp_path / "whole", "whole")
    train(config_factory(*run, "epochs=2"), tmp_path / "split", "split")
    train(config_factory(*run, "epochs=4"), tmp_path / "split", "split", resume=True)
    assert _metrics(tmp_path / "split") == _metrics(tmp_path / "whole")
