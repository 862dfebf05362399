"""A run's own kinds of failure: each one line for its user (``launch.Exit`` gives each its
exit code), told apart from a bug, whose traceback matters instead."""

from __future__ import annotations

import torch

from ber_torchrl.algorithm import NumericsError  # Algorithm 1's own: a NaN or inf
from ber_torchrl.run_directory import is_write_failure


class WriteFailed(RuntimeError):
    """A write into the run directory failed (disk full, quota, permissions); the message
    names the file and says what on disk is intact."""


class OutOfMemory(RuntimeError):
    """A buffer or batch could not be allocated; the message names the sizes to lower."""


class BranchFailed(RuntimeError):
    """A branch whose replay of its parent differs from the parent, or whose settings the
    parent's state does not fit; the message says where."""


def is_out_of_memory(error: BaseException) -> bool:
    """torch's CPU and CUDA allocation failures, and Python's own."""
    if isinstance(error, MemoryError | torch.OutOfMemoryError):
        return True
    return isinstance(error, RuntimeError) and "can't allocate memory" in str(error)


def is_bug(error: BaseException) -> bool:
    """An exception nobody foresaw: not a stop, a NaN, a failed branch, a refused write or a
    full memory."""
    if not isinstance(error, Exception) or isinstance(error, NumericsError | BranchFailed):
        return False
    return not (is_write_failure(error) or is_out_of_memory(error))


def run_failure(
    error: BaseException, epoch: int, sizes: str, committed: bool, last: str
) -> BaseException:
    """What a run raises for ``error`` at ``epoch``: :class:`WriteFailed` or
    :class:`OutOfMemory` (naming the ``sizes`` to lower), else ``error`` itself, noting
    ``last`` (where the last checkpoint is); ``committed``: the run's config.yaml and summary
    are its own (else they are as they were)."""
    if is_write_failure(error):
        where = error.filename or "a file of the run"
        intact = "" if committed else "summary.json and config.yaml are as they were; "
        return WriteFailed(
            f"could not write {where}: {error.strerror}; its temporary file is removed, "
            f"{intact}{last}"
        )
    if is_out_of_memory(error):
        return OutOfMemory(f"out of memory at epoch {epoch} ({sizes}): lower them; {last}")
    if isinstance(error, Exception):
        error.add_note(last)
    return error
