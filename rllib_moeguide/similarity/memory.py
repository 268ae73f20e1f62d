"""Keep freed heap memory in the process so that full-batch training and SAC's updates do not page-fault.

Every epoch of a full-batch fit allocates and frees the same few-MB activation and
gradient tensors. With glibc's default thresholds those are returned to the OS at the
end of the epoch (heap trimming) and faulted in again, page by page, in the next one:
measured on our 2-core VMs, ~1,200 minor page faults per epoch and 30-50 % of the fit
time (see bench/RESULTS.md). Raising glibc's trim threshold to 256 MB keeps up to that
much freed memory for reuse; allocations above 32 MB are still mmapped and returned on
free, so large one-off arrays (e.g. replay buffers) are unaffected.

SAC's update at batch 256 has the same pattern at a smaller size: ~256 KB activations, each above glibc's
default mmap threshold (128 KB), so each is mapped, faulted in and unmapped on every update -- ~650-1,100 minor
faults per update at Hopper-v5's sizes here. ``fast_path(keep_freed_memory=True)`` (the default) applies this in
the processes of a guided SAC's Learner and EnvRunners.

The setting is process-wide and only changes when memory goes back to the OS, never
how much is used. Set ``RLLIB_MOEGUIDE_MALLOPT=0`` to leave the allocator alone.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import sys

__all__ = ["keep_freed_memory"]

_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
TRIM_THRESHOLD_BYTES = 256 << 20
MMAP_THRESHOLD_BYTES = 32 << 20

_applied: bool | None = None  # None: not tried yet


def keep_freed_memory() -> bool:
    """Apply the glibc thresholds once per process; ``True`` if they are in effect."""
    global _applied
    if _applied is None:
        _applied = _apply()
    return _applied


def _apply() -> bool:
    if not sys.platform.startswith("linux") or os.environ.get("RLLIB_MOEGUIDE_MALLOPT", "1") == "0":
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # not glibc (e.g. musl): nothing to tune
        return False
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    return bool(mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES)) and bool(
        mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES)
    )
