"""A run directory: one owner at a time, and only the run's own files are the run's."""

import errno
import io
import os
import resource
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from ber_torchrl.run_directory import (
    LOCK_NAME,
    RunDirInUse,
    RunLock,
    check_not_in_use,
    clear_run_files,
    has_marker,
    run_files,
    write_atomically,
    write_marker,
)

RUN_OWN = [
    "run.json",
    "run.tmp",
    "config.yaml",
    "metrics.csv",
    "summary.json",
    "origin.json",
    "checkpoint.pt",
    "checkpoint.tmp",
    "run.rrd",
    "run.resume40.rrd",
    "snapshots/epoch00100.pt",
    "snapshots/epoch00100.tmp",
    "loggers/tensorboard/events.out.tfevents.1797936241.host.10786.0",
    "loggers/csv/scalars/train/success.csv",
]
FOREIGN = ["run_colleague.rrd", "draft.tmp", "notes.txt", "snapshots/epoch_best_manual.pt"]


def _fill(run_dir, names):
    for name in names:
        (run_dir / name).parent.mkdir(parents=True, exist_ok=True)
        (run_dir / name).write_text(name)


def test_run_files_are_the_runs_own_names_only(tmp_path):
    _fill(tmp_path, RUN_OWN + FOREIGN)
    assert [str(p.relative_to(tmp_path)) for p in run_files(tmp_path)] == sorted(RUN_OWN)


def test_clearing_removes_the_runs_files_and_names_what_it_kept(tmp_path):
    _fill(tmp_path, RUN_OWN + FOREIGN)
    removed, kept = clear_run_files(tmp_path)
    assert removed == sorted(RUN_OWN) and kept == sorted(FOREIGN)
    assert all((tmp_path / name).read_text() == name for name in FOREIGN)


def test_a_second_lock_on_a_directory_is_refused_while_the_first_is_held(tmp_path):
    with RunLock(tmp_path):
        with pytest.raises(RunDirInUse, match=f"PID {os.getpid()} on"):
            RunLock(tmp_path).acquire()
        check_not_in_use(tmp_path)  # this process's own lock does not count
    RunLock(tmp_path).acquire().release()


def test_another_process_sees_the_directory_in_use(tmp_path):
    probe = "from ber_torchrl.run_directory import check_not_in_use; import sys; "
    probe += "check_not_in_use(sys.argv[1])"
    with RunLock(tmp_path):
        held = subprocess.run([sys.executable, "-c", probe, str(tmp_path)], capture_output=True)
    free = subprocess.run([sys.executable, "-c", probe, str(tmp_path)], capture_output=True)
    assert b"RunDirInUse" in held.stderr and free.returncode == 0


def test_a_released_lock_leaves_no_file(tmp_path):
    RunLock(tmp_path).acquire().release()
    assert not (tmp_path / LOCK_NAME).exists()


def test_a_lock_left_by_a_dead_process_is_taken_over_naming_it(tmp_path):
    code = "from ber_torchrl.run_directory import RunLock; import os, sys; "
    code += "RunLock(sys.argv[1]).acquire(); os._exit(0)"  # dies holding it, file left
    subprocess.run([sys.executable, "-c", code, str(tmp_path)], check=True)
    assert (tmp_path / LOCK_NAME).is_file()
    lock = RunLock(tmp_path).acquire()
    assert lock.took_over is not None and lock.took_over.startswith("PID ")
    lock.release()


def test_a_failed_write_keeps_the_old_file_and_removes_its_temporary(tmp_path):
    path = tmp_path / "checkpoint.pt"
    path.write_bytes(b"old")

    def dies_half_way(f):
        f.write(b"half")
        raise OSError(28, "No space left on device")

    with pytest.raises(OSError, match="No space"):
        write_atomically(path, dies_half_way)
    assert path.read_bytes() == b"old" and not path.with_suffix(".tmp").exists()


def test_a_users_own_run_json_is_not_the_runs_marker(tmp_path):
    (tmp_path / "run.json").write_text('{"name": "my experiment"}')
    assert not has_marker(tmp_path)
    write_marker(tmp_path)
    assert has_marker(tmp_path)


def _file_size_limit(monkeypatch):
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    resource.setrlimit(resource.RLIMIT_FSIZE, (100_000, hard))
    return lambda: resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))


class _FullDisk(io.FileIO):
    def write(self, data):
        raise OSError(errno.ENOSPC, "No space left on device")


def _full_disk(monkeypatch):
    monkeypatch.setattr(Path, "open", lambda path, mode="r", *a, **k: _FullDisk(path, mode))
    return monkeypatch.undo


@pytest.mark.parametrize(
    "disk, number", [(_file_size_limit, errno.EFBIG), (_full_disk, errno.ENOSPC)], ids=str
)
def test_a_torch_save_the_disk_cuts_short_raises_the_disks_error_naming_the_file(
    tmp_path, monkeypatch, disk, number
):
    restore = disk(monkeypatch)
    try:
        with pytest.raises(OSError) as raised:  # torch's writer would say RuntimeError
            write_atomically(tmp_path / "c.pt", lambda f: torch.save(torch.zeros(100_000), f))
    finally:
        restore()
    assert raised.value.errno == number and raised.value.filename == str(tmp_path / "c.tmp")
    assert not any(tmp_path.iterdir())
