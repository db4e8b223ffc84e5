"""Process-wide settings for long compute: set by whatever owns the process (the CLI, a Ray
worker running a trial or an evaluation batch), never on import."""

from __future__ import annotations

import ctypes

__all__ = ["keep_freed_memory"]


def keep_freed_memory() -> None:
    """Make glibc keep freed memory for reuse. The compiled kernels allocate their work
    arrays on every call (megabytes per SGD step or simulated batch); by default glibc
    returns blocks over 128 KB to the OS when they are freed, so each call page-faults them
    in again (`elevnav bench --train`: simulation up to 1.8x faster with this). A no-op
    where the C library is not glibc."""
    try:
        mallopt = ctypes.CDLL("libc.so.6").mallopt
    except (OSError, AttributeError):
        return
    trim_threshold, mmap_threshold = -1, -3  # malloc.h's M_TRIM_THRESHOLD, M_MMAP_THRESHOLD
    mallopt(mmap_threshold, 32 << 20)  # glibc's largest
    mallopt(trim_threshold, 1 << 30)
