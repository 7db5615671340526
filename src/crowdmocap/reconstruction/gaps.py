"""Gaps in a participant's series: their boundaries and the frames inside them.

A series (frames first) has data where a boolean mask ``has`` is True. A gap is
a run of frames without data between two frames with data; it is described by
its boundaries ``a`` (the last frame with data before it) and ``b`` (the first
after it), so that the frames to fill are ``a + 1 .. b - 1``. Every function
handles all gaps at once with array operations.

* :func:`find_gaps`: the boundaries of the interior gaps of a mask.
* :func:`gap_frames`: the frames strictly inside given gaps, with their gap index.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

__all__ = ["find_gaps", "gap_frames"]


def find_gaps(has: BoolArray) -> tuple[IntArray, IntArray]:
    """Interior gaps: ``a`` (last frame with data before) and ``b`` (first after)."""
    idx = np.flatnonzero(has)
    if idx.size < 2:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    jump = np.flatnonzero(np.diff(idx) > 1)
    return idx[jump].astype(np.int64), idx[jump + 1].astype(np.int64)


def gap_frames(a: IntArray, b: IntArray) -> tuple[IntArray, IntArray]:
    """Frames strictly inside every gap and the index of their gap."""
    lengths = np.maximum(b - a - 1, 0)
    which = np.repeat(np.arange(a.size), lengths)
    start = np.concatenate(([0], np.cumsum(lengths)[:-1])) if a.size else np.zeros(0, int)
    within = np.arange(lengths.sum()) - np.repeat(start, lengths)
    return (a[which] + 1 + within).astype(np.int64), which.astype(np.int64)
