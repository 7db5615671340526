"""Hand the memory the allocator keeps free back to the system (glibc only)."""

from __future__ import annotations

import ctypes
import sys
from collections.abc import Callable

__all__ = ["release_free_memory"]


def _malloc_trim() -> Callable[[int], int] | None:
    if not sys.platform.startswith("linux"):
        return None
    try:
        trim = ctypes.CDLL(None).malloc_trim
    except (OSError, AttributeError):  # not glibc (musl has no malloc_trim)
        return None
    trim.argtypes = [ctypes.c_size_t]
    trim.restype = ctypes.c_int
    return trim


_TRIM = _malloc_trim()


def release_free_memory() -> None:
    """Return the free pages of the C heap to the system.

    glibc serves arrays under its (adaptive, up to 32 MB) mmap threshold from the
    heap and keeps the pages of the freed ones: after a stage's per-sample
    temporaries the resident size stays at the stage's peak, and the next stage
    piles its own on top. ``malloc_trim`` gives them back (a few milliseconds);
    elsewhere this does nothing.
    """
    if _TRIM is not None:
        _TRIM(0)
