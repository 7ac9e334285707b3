"""Process-wide tuning of glibc's allocator for the simulator's large short-lived temporaries.

Every step allocates arrays of a few MB (received multisets, sorted copies, weights). glibc serves blocks above its
mmap threshold with fresh ``mmap`` pages and returns them on free, so every step page-faults its temporaries in again:
on the paper scenario at batch 64 that is about a third of a step. Raising the mmap and trim thresholds keeps freed
blocks in the heap for reuse. ``redgraf`` commands call ``tune_allocator()``; library users may call it too.
"""

from __future__ import annotations

import ctypes
import ctypes.util

M_TRIM_THRESHOLD, M_TOP_PAD, M_MMAP_THRESHOLD = -1, -2, -3


def tune_allocator(threshold: int = 1 << 26) -> bool:
    """Set glibc's mmap threshold to ``threshold`` bytes (trim threshold twice that, top pad equal). Returns whether it
    applied (False where glibc's ``mallopt`` is unavailable, e.g. macOS or musl)."""
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
    except (OSError, AttributeError, TypeError):
        return False
    ok = mallopt(M_MMAP_THRESHOLD, threshold) and mallopt(M_TRIM_THRESHOLD, 2 * threshold)
    return bool(ok and mallopt(M_TOP_PAD, threshold))
