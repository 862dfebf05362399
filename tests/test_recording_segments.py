"""The recording in segments, one per checkpoint (``runlog.run_logger``): a run killed with
SIGKILL leaves every segment up to its last checkpoint readable by ``rerun rrd verify``, its
resume records the rest, each epoch once, under the same recording id, and a resume that
fails before its first checkpoint puts back the segment it wrote over."""

import resource
import shutil
import subprocess
import sys

import pytest
import torch

from ber_torchrl.runlog.recording import recorded_epochs, recording_id
from tests.cli import RUN, files, killed_after, train_cli


def _verifies(path) -> bool:
    """``rerun rrd verify <path>`` (the CLI that rerun-sdk installs) exits 0."""
    command = [sys.executable, "-m", "rerun_cli", "rrd", "verify", str(path)]
    result = subprocess.run(command, capture_output=True, text=True, timeout=120)
    return result.returncode == 0


def _start(path) -> int:
    """The epoch a segment starts at: 0 for run.rrd, N for run.resume<N>.rrd."""
    return 0 if path.name == "run.rrd" else int(path.name[len("run.resume") : -len(".rrd")])


def _segments(run_dir):
    return sorted(run_dir.glob("run*.rrd"), key=_start)


@pytest.fixture(scope="module")
def killed_run(tmp_path_factory):
    """A 40-epoch run checkpointed every 5 epochs, killed with SIGKILL after epoch 21."""
    run_dir = tmp_path_factory.mktemp("killed")
    killed_after(run_dir, 22, "algo=ber", *RUN)
    return run_dir


def _checkpoint_epoch(run_dir) -> int:
    return torch.load(run_dir / "checkpoint.pt", weights_only=False)["loop"]["epoch"]


def test_a_killed_run_leaves_every_segment_before_its_last_checkpoint_verifiable(killed_run):
    checkpoint = _checkpoint_epoch(killed_run)
    before = [path for path in _segments(killed_run) if _start(path) < checkpoint]
    assert [_start(path) for path in before] == list(range(0, checkpoint, 5))
    assert all(_verifies(path) for path in before)


def test_the_resume_of_a_killed_run_records_each_epoch_once_in_verifiable_segments(
    tmp_path, killed_run
):
    run_dir = shutil.copytree(killed_run, tmp_path / "run")
    result = train_cli(None, f"resume={run_dir}")
    assert result.returncode == 0, result.stderr[-2000:]
    segments = _segments(run_dir)
    assert all(_verifies(path) for path in segments)
    epochs = [epoch for path in segments for epoch in recorded_epochs(path, "/train/success")]
    assert epochs == list(range(40))
    assert {recording_id(path) for path in segments} == {recording_id(run_dir / "run.rrd")}


def test_an_extension_that_fails_before_its_checkpoint_leaves_the_recording_as_it_was(tmp_path):
    run_dir = tmp_path / "run"
    assert train_cli(run_dir, "algo=ber", *RUN).returncode == 0
    before = files(run_dir)
    limit = (run_dir / "checkpoint.pt").stat().st_size // 2  # a checkpoint cannot be written

    def small_files():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    result = train_cli(None, f"resume={run_dir}", "epochs=45", preexec_fn=small_files)
    assert result.returncode == 5, result.stderr[-2000:]
    assert files(run_dir) == before
