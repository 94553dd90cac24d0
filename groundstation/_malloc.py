"""The station's heap policy: glibc's malloc told to hand freed memory back.

A station runs for hours, and its traffic is many short-lived buffers of a few KB to a few
hundred KB (websocket frames of plot data, Zenoh payloads, the recorder's chunks). With glibc's
defaults the mmap threshold adapts upward each time a large block is freed (up to 32 MB), so
later large buffers come from the main heap instead of their own mappings, and the heap's top
is trimmed only past 128 KB free at its very end: freed memory stays in the process. Measured
with `hopper bench soak` (docs/benchmarks.md, "soak"): with the Python heap flat (tracemalloc),
the station's RSS still rose ~6 MB an hour; with the two thresholds fixed, flat.

``M_MMAP_THRESHOLD`` fixed at 128 KiB (which also turns the adaptation off) and
``M_TRIM_THRESHOLD`` at 128 KiB, the values of ``MALLOC_MMAP_THRESHOLD_=131072
MALLOC_TRIM_THRESHOLD_=131072`` (mallopt(3)). Elsewhere than glibc nothing is done.
"""

from __future__ import annotations

import ctypes
import ctypes.util

__all__ = ["HEAP_THRESHOLD_BYTES", "return_freed_memory"]

M_TRIM_THRESHOLD = -1
M_MMAP_THRESHOLD = -3
"""mallopt(3)'s parameter numbers (glibc's malloc.h)."""

HEAP_THRESHOLD_BYTES = 128 * 1024


def return_freed_memory() -> bool:
    """Set the two thresholds on this process's glibc malloc; False where there is none (or
    it refused)."""
    name = ctypes.util.find_library("c")
    if name is None:
        return False
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    mallopt.restype = ctypes.c_int
    return all(
        mallopt(param, HEAP_THRESHOLD_BYTES) == 1 for param in (M_MMAP_THRESHOLD, M_TRIM_THRESHOLD)
    )
