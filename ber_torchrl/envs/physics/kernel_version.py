"""Which fused kernel a run was made with: a digest of the modules it compiles from.

Torch-free, so that a run's origin (:mod:`ber_torchrl.origin`) is checked before torch starts.
"""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path

#: The modules of the fused kernel (:mod:`fused` and what it compiles in).
KERNEL_FILES = ("fused.py", "fused_shape.py", "simd.py", "trig.py")


@functools.cache
def kernel_digest() -> str:
    """The SHA-256 of :data:`KERNEL_FILES`: numba keys a cached function on its own file
    alone, so it is also the kernel cache's key, lest a cached kernel outlive an edit."""
    here = Path(__file__).parent
    return hashlib.sha256(b"".join((here / name).read_bytes() for name in KERNEL_FILES)).hexdigest()
