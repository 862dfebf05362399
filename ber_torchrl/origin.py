"""Where a run was made: the machine and the versions its bits depend on (issue 33).

A run is deterministic on one machine. Its bits depend on the fused kernel (the same on
every x86-64 CPU since issue 33: :mod:`envs.physics.trig`), on the libraries' versions, and on
the CPU's instruction set, by which torch (``ATEN_CPU_CAPABILITY``) and MKL pick their
kernels, unless ``reproducible=true`` pins them (:func:`pin_dispatch`). ``origin.json``
records them when a run is made, and again when it is resumed where they differ; a branch,
which replays its parent, is refused before any work where a record of the epochs it
replays differs from here (:func:`replay_obstacle`). Torch-free: it is checked with the
config.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import sys
from importlib import metadata
from pathlib import Path
from typing import Any

from ber_torchrl.config import ConfigError
from ber_torchrl.envs.physics.kernel_version import kernel_digest

ORIGIN_NAME = "origin.json"
#: The libraries whose versions a run's bits depend on.
PACKAGES = ("torch", "torchrl", "tensordict", "numba", "numpy")
#: The CPU flags by which torch, MKL and oneDNN choose their kernels (x86-64).
ISA_FLAGS = (
    "sse4_2",
    "avx",
    "avx2",
    "fma",
    "f16c",
    "avx512f",
    "avx512dq",
    "avx512bw",
    "avx512vl",
    "avx512_vnni",
    "avx512_bf16",
    "avx512_fp16",
    "amx_tile",
    "amx_bf16",
    "amx_int8",
)
#: What ``reproducible=true`` sets before torch loads: torch's kernels without AVX2 or AVX-512
#: (its own choice varies by CPU), MKL's code path fixed (its Conditional Numerical
#: Reproducibility). ``python -m ber_torchrl.validation.cpu_dispatch`` measures what they do.
PINNED_DISPATCH = {"ATEN_CPU_CAPABILITY": "default", "MKL_CBWR": "COMPATIBLE"}
#: What must match for a replay to be exact, in the order a difference is named; ``isa``
#: only where a record's dispatch was not pinned.
REPLAYED = ("kernel", *PACKAGES, "pinned", "isa")
UNKNOWN = "unknown"
#: The kernel of runs made before origin.json: issue 13's, with the C library's sin and cos.
LIBM_KERNEL = "libm"


def _cpu_info() -> tuple[str, set[str]]:
    """The CPU's model name and flags, from /proc/cpuinfo where there is one."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return platform.processor() or UNKNOWN, set()
    fields = dict(
        (key.strip(), value.strip())
        for key, _, value in (line.partition(":") for line in text.splitlines())
        if value
    )
    return fields.get("model name", UNKNOWN), set(fields.get("flags", "").split())


def pinned() -> bool:
    """Whether this process's dispatch is :data:`PINNED_DISPATCH`'s."""
    return all(os.environ.get(key) == value for key, value in PINNED_DISPATCH.items())


def pin_dispatch(reproducible: bool) -> None:
    """Set :data:`PINNED_DISPATCH` for a ``reproducible`` run before torch loads. Raises
    ``ConfigError`` where torch has loaded with the other dispatch: a sweep's jobs share
    one process, so they must agree on ``reproducible``."""
    if reproducible and "torch" not in sys.modules:
        os.environ.update(PINNED_DISPATCH)
    if pinned() != reproducible:
        raise ConfigError(
            f"reproducible: {str(reproducible).lower()}, but this process's torch was loaded "
            f"with{'out' if reproducible else ''} the pinned dispatch (a sweep's jobs share "
            "one process: give them all the same reproducible, or unset "
            f"{', '.join(PINNED_DISPATCH)})"
        )


def here() -> dict[str, Any]:
    """This machine's record: the CPU, its instruction set (and a digest of it), the
    kernel, the C library, Python and :data:`PACKAGES`."""
    model, flags = _cpu_info()
    isa = [flag for flag in ISA_FLAGS if flag in flags]
    record: dict[str, Any] = {
        "cpu": model,
        "isa": hashlib.sha256(" ".join(isa).encode()).hexdigest()[:12],
        "isa_flags": isa,
        "kernel": kernel_digest()[:12],
        "libc": " ".join(platform.libc_ver()) or UNKNOWN,
        "python": platform.python_version(),
        "pinned": pinned(),
    }
    for package in PACKAGES:
        try:
            record[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            record[package] = UNKNOWN
    return record


def read_origin(run_dir: Path) -> list[dict[str, Any]]:
    """The records of a run: ``[{"from_epoch": 0, ...}, ...]``, one per machine it ran on.
    A run made before origin.json has one record: :data:`LIBM_KERNEL`, the rest unknown."""
    path = Path(run_dir) / ORIGIN_NAME
    if not path.is_file():
        return [{"from_epoch": 0, **dict.fromkeys(REPLAYED, UNKNOWN), "kernel": LIBM_KERNEL}]
    return json.loads(path.read_text())["segments"]


def recorded(run_dir: Path, from_epoch: int) -> str:
    """origin.json's text with this machine's record added from ``from_epoch`` where it
    differs from the last one (a new run: ``from_epoch`` 0 and no file yet)."""
    path = Path(run_dir) / ORIGIN_NAME
    segments = json.loads(path.read_text())["segments"] if path.is_file() else []
    record = here()
    if not segments or _differences(segments[-1], record, REPLAYED):
        segments.append({"from_epoch": from_epoch, **record})
    return json.dumps({"segments": segments}, indent=2) + "\n"


def _differences(old: dict[str, Any], new: dict[str, Any], keys) -> list[str]:
    """The keys known in both records on which they differ."""
    both_pinned = old.get("pinned") is True and new["pinned"]
    keys = [k for k in keys if not (k == "isa" and both_pinned)]
    return [k for k in keys if old.get(k, UNKNOWN) not in (UNKNOWN, new[k])]


def replay_obstacle(run_dir: Path, epochs: int, kernel: bool) -> str | None:
    """Why a replay here of ``run_dir``'s first ``epochs`` epochs would not be exact: the
    first known difference between a record of those epochs and this machine, and how to
    go on; None where none is known (an unknown value is replayed, and the replay checked
    epoch by epoch). ``kernel``: the run steps the fused kernel, whose version then counts."""
    now = here()
    keys = REPLAYED if kernel else REPLAYED[1:]
    for record in read_origin(run_dir):
        if record["from_epoch"] >= epochs:
            break
        differences = _differences(record, now, keys)
        if not differences:
            continue
        key, start = differences[0], f"from epoch {record['from_epoch']}"
        if key == "kernel":
            made = "the C library's sin and cos" if record[key] == LIBM_KERNEL else record[key]
            return (
                f"its physics kernel ({made}, {start}) is not this one ({now[key]}); branch "
                "it from a checkout of the commit it was made at"
            )
        if key == "isa":
            flags = " ".join(record.get("isa_flags", [])) or UNKNOWN
            return (
                f"it ran on a CPU with {flags} ({record.get('cpu', UNKNOWN)}, {start}), this "
                f"one has {' '.join(now['isa_flags'])} ({now['cpu']}); branch it on a CPU "
                "of the first kind"
            )
        if key == "pinned":
            made = "pinned (reproducible=true)" if record[key] else "this CPU's own"
            return (
                f"it ran with {made} dispatch ({start}), here the other; give "
                f"reproducible={str(bool(record[key])).lower()}"
            )
        return f"it ran with {key} {record[key]} ({start}), here {now[key]}; install that one"
    return None
