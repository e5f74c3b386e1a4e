"""Keeping freed memory in the process for the next training step.

glibc's malloc serves blocks from ~128 KB up with ``mmap`` and unmaps them when freed, adjusting that
threshold as it goes; in a training run the adjustment does not settle, so the multi-MB tensors of each
step (the loss's ``(B, K, 1024)`` rows: 2.6 MB) fault their pages back in, zeroed by the kernel, every
step: half of a ``gcn_residual`` or ``propagation`` step on the text graph (22 -> 12 ms). Fixed thresholds
keep them in the heap. Where and when memory is allocated changes no value computed in it.
"""
from __future__ import annotations

import ctypes
import os

M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3  # <malloc.h>
MMAP_THRESHOLD_MB = 32  # glibc's largest: blocks above it (a scale-10 graph's matrices) still go back at once
TRIM_THRESHOLD_MB = 512  # how much freed memory the heap may hold before returning some
USER_SETTINGS = ("MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_", "MALLOC_TOP_PAD_")


def keep_freed_memory() -> bool:
    """Fix glibc's mmap and trim thresholds for this process, unless the user set malloc's own (an
    environment variable of ``USER_SETTINGS`` or a ``glibc.malloc`` tunable); returns whether they were set
    (False there too, and where the C library has no ``mallopt`` or ignores it: macOS, musl)."""
    if any(name in os.environ for name in USER_SETTINGS) or "glibc.malloc" in os.environ.get("GLIBC_TUNABLES", ""):
        return False
    try:
        mallopt = ctypes.CDLL(None).mallopt  # the process's own symbols, the C library's among them
    except (OSError, AttributeError, TypeError):  # no such library, no mallopt in it, no CDLL(None) (Windows)
        return False
    return bool(mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD_MB << 20)) and bool(mallopt(M_TRIM_THRESHOLD,
                                                                                    TRIM_THRESHOLD_MB << 20))
