"""A run directory: the files a run writes there, by name, and the one process that owns it.

A run writes its marker, ``run.json``, before any other file (:func:`write_marker`): a folder
without it holds no run of a version that writes one, and its files are the user's, however
they are named. In a run's directory, everything else is the user's: ``overwrite=true``
removes only the files named here (:func:`clear_run_files`), and a write goes to a temporary
file that is renamed over the old one or removed (:func:`write_atomically`), so a failed write
leaves the previous file whole. A run holds :class:`RunLock` for its lifetime, so two
processes never write into one directory. Nothing here imports torch: the launcher uses it
before torch loads.
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
import re
import socket
import time
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

CONFIG_NAME = "config.yaml"
METRICS_NAME = "metrics.csv"
SUMMARY_NAME = "summary.json"
CHECKPOINT_NAME = "checkpoint.pt"
SNAPSHOT_DIR = "snapshots"
LOCK_NAME = "run.lock"
#: TorchRL's loggers' folder (``runlog.loggers``): every file under it is the run's.
LOGGERS_DIR = "loggers"
MARKER_NAME = "run.json"
#: What the marker holds: which program made the run, so that a user's own run.json is not it.
MARKER = {"made_by": "ber_torchrl train.py"}
#: The files whose presence says a run has started in a directory.
RUN_FILES = (MARKER_NAME, CONFIG_NAME, METRICS_NAME, SUMMARY_NAME, CHECKPOINT_NAME)
#: Every name a run writes at the top of its directory: its files, their temporary files
#: (:func:`write_atomically`), where it was made (``origin.json``), the recording and its resumed
#: pieces (``run.resume<epoch>.rrd``).
_OWN_FILE = re.compile(
    r"(run|config|metrics|summary|checkpoint|origin)\.tmp|origin\.json|run\.rrd|run\.resume\d+\.rrd"
)
#: A snapshot (:func:`snapshot_name`; the epoch its group) and its temporary file.
_OWN_SNAPSHOT = re.compile(r"epoch(\d{5,})\.(pt|tmp)")


def snapshot_name(epoch: int) -> str:
    """The file of the snapshot taken before ``epoch``, under :data:`SNAPSHOT_DIR`."""
    return f"epoch{epoch:05d}.pt"


def snapshot_epoch(name: str) -> int | None:
    """The epoch of a snapshot file named by :func:`snapshot_name`; None for another name
    (``epoch_best_manual.pt``, a user's)."""
    match = _OWN_SNAPSHOT.fullmatch(name)
    return int(match[1]) if match and name.endswith(".pt") else None


def run_files(run_dir: Path) -> list[Path]:
    """The files in ``run_dir`` that a run wrote (by their names), in order."""
    run_dir = Path(run_dir)
    top = [p for p in run_dir.iterdir() if p.is_file()] if run_dir.is_dir() else []
    own = [p for p in top if p.name in RUN_FILES or _OWN_FILE.fullmatch(p.name)]
    snapshots = run_dir / SNAPSHOT_DIR
    if snapshots.is_dir():
        own += [p for p in snapshots.iterdir() if p.is_file() and _OWN_SNAPSHOT.fullmatch(p.name)]
    loggers = run_dir / LOGGERS_DIR
    if loggers.is_dir():
        own += [p for p in loggers.rglob("*") if p.is_file() or p.is_symlink()]
    return sorted(own)


def clear_run_files(run_dir: Path) -> tuple[list[str], list[str]]:
    """Remove the run's own files (:func:`run_files`) from ``run_dir``; return the names
    removed and the names of the files kept (anything else, the user's)."""
    run_dir = Path(run_dir)
    removed = []
    for path in run_files(run_dir):
        path.unlink()
        removed.append(str(path.relative_to(run_dir)))
    for folder in (run_dir / SNAPSHOT_DIR, run_dir / LOGGERS_DIR):
        remove_empty_dirs(folder)
    kept = sorted(
        str(p.relative_to(run_dir))
        for p in run_dir.rglob("*")
        if p.is_file() and p.name != LOCK_NAME
    )
    return removed, kept


def remove_empty_dirs(folder: Path) -> None:
    """Remove ``folder`` and the folders under it that hold no file, deepest first."""
    if not folder.is_dir() or folder.is_symlink():
        return
    for sub in sorted((p for p in folder.rglob("*") if p.is_dir()), reverse=True):
        if not sub.is_symlink() and not any(sub.iterdir()):
            sub.rmdir()
    if not any(folder.iterdir()):
        folder.rmdir()


def write_marker(run_dir: Path) -> Path:
    """Mark ``run_dir`` as a run's (:data:`MARKER`), before the run writes anything else."""
    return write_text_atomically(Path(run_dir) / MARKER_NAME, json.dumps(MARKER) + "\n")


def has_marker(run_dir: Path) -> bool:
    """``run_dir`` holds this project's marker (not merely a file of its name)."""
    try:
        return json.loads((Path(run_dir) / MARKER_NAME).read_text()) == MARKER
    except (OSError, ValueError):
        return False


#: OSError numbers of a write that the disk or the user refused, not a bug.
_WRITE_ERRNOS = {
    errno.ENOSPC,
    errno.EDQUOT,
    errno.EFBIG,
    errno.EROFS,
    errno.EACCES,
    errno.EPERM,
    errno.EIO,
}


def is_write_failure(error: BaseException) -> bool:
    """A write the disk or the user refused (:data:`_WRITE_ERRNOS`)."""
    return isinstance(error, OSError) and error.errno in _WRITE_ERRNOS


class _KeepsWriteError:
    """A file whose writes keep the OSError they raise: a writer such as torch's zip writer
    reports a failed write as a RuntimeError of its own, which would hide a full disk."""

    def __init__(self, file: BinaryIO) -> None:
        self.file, self.error = file, None

    def write(self, data: bytes) -> int:
        try:
            return self.file.write(data)
        except OSError as error:
            self.error = error
            raise

    def __getattr__(self, name: str):
        return getattr(self.file, name)


def write_atomically(path: Path, write: Callable[[BinaryIO], None]) -> Path:
    """Write ``path`` through ``<name>.tmp``: fsync, then rename over the old file. A write
    that fails (disk full, quota, file-size limit, permissions) removes its temporary file
    and leaves the old file as it was, then raises the disk's OSError, naming the file."""
    path = Path(path)
    tmp = path.with_suffix(".tmp")
    f = None
    try:
        with tmp.open("wb") as raw:
            f = _KeepsWriteError(raw)
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException as error:
        tmp.unlink(missing_ok=True)
        error = f.error if f is not None and f.error is not None else error
        if isinstance(error, OSError) and error.errno and not error.filename:  # name the file
            raise OSError(error.errno, error.strerror, str(tmp)) from error
        raise error
    return path


def write_text_atomically(path: Path, text: str) -> Path:
    """:func:`write_atomically` for text."""
    return write_atomically(path, lambda f: f.write(text.encode()))


class RunDirInUse(RuntimeError):
    """Another live process owns the run directory; the message names it."""


def _in_use(run_dir: Path, lock_path: Path) -> RunDirInUse:
    try:
        owner = lock_path.read_text().strip() or "an unknown process"
    except OSError:
        owner = "an unknown process"
    return RunDirInUse(
        f"{run_dir} is in use by another run ({owner}); wait for it to end or choose another "
        "directory"
    )


class RunLock:
    """An exclusive ``flock`` on ``run_dir/run.lock``, held while the run lives.

    The lock file names its owner (``PID <pid> on <host>``). The kernel drops the lock when
    its process dies, however it dies, so a lock file left by a killed run is not obeyed: the
    next run takes it over (:attr:`took_over` names the dead owner). Released, the file is
    removed; a run that finds the file replaced under it (a racing release) tries again.
    """

    _held: dict[Path, RunLock] = {}  # this process's locks, by directory

    def __init__(self, run_dir: Path) -> None:
        self.run_dir = Path(run_dir).absolute()
        self.path = self.run_dir / LOCK_NAME
        self.took_over: str | None = None
        self._fd: int | None = None

    def acquire(self) -> RunLock:
        """Take the lock, or raise :class:`RunDirInUse` naming the live owner."""
        tries = 0
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                tries += 1
                if tries == 5:  # not a passing probe (check_not_in_use): a live owner
                    raise _in_use(self.run_dir, self.path) from None
                time.sleep(0.02)
                continue
            try:
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)  # released and removed by its owner meanwhile: lock the new file
        self._fd = fd
        RunLock._held[self.run_dir] = self
        previous = os.read(fd, 4096).decode(errors="replace").strip()
        self.took_over = previous or None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"PID {os.getpid()} on {socket.gethostname()}\n".encode(), 0)
        return self

    def release(self) -> None:
        """Remove the lock file and drop the lock (idempotent)."""
        if self._fd is None:
            return
        RunLock._held.pop(self.run_dir, None)
        self.path.unlink(missing_ok=True)
        os.close(self._fd)
        self._fd = None

    def __enter__(self) -> RunLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()


def check_not_in_use(run_dir: Path) -> None:
    """Raise :class:`RunDirInUse` if another live process holds ``run_dir``'s lock (this
    process's own lock does not count); leave no trace either way."""
    run_dir = Path(run_dir).absolute()
    path = run_dir / LOCK_NAME
    if run_dir in RunLock._held or not path.is_file():
        return
    try:
        fd = os.open(path, os.O_RDONLY)
    except FileNotFoundError:
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        raise _in_use(run_dir, path) from None
    finally:
        os.close(fd)
