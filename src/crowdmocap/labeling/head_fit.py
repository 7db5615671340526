"""Heads standing off their walker's head place: ghosts beside the head.

A reflection off a cap or the hair appears a few centimetres from the head marker and
stays there for a moment; while the head marker itself is hidden it is the one point at
the head's height, and the naming gives it the head's role. A head stands where it
always does over its shoulders: each participant's head offset from the middle of its
two shoulders (along and across the lane) is steady within a centimetre or two on the
simulator's walkers (the gait's sway), and on the real labeled trials of
``../shared/data/c3d`` a head's centre stands 0.02-0.13 m from the middle of its
shoulders, steadily for each. A short head fragment seen with both shoulders whose mean
offset misses its walker's (the median over all its head samples seen so) by more than
``name_head_max_miss_m`` is a ghost.
"""

from __future__ import annotations

import numpy as np

from crowdmocap.data import Capture
from crowdmocap.labeling._tables import IntArray, SampleTable, circular_difference
from crowdmocap.labeling.options import LabelingOptions

__all__ = ["misplaced_heads"]

#: Role indices (markers in role order H, L, R, N).
HEAD, LEFT, RIGHT = 0, 1, 2
#: Frames seen with both shoulders that a head fragment needs to be judged.
MIN_FRAMES = 3


def misplaced_heads(
    capture: Capture,
    table: SampleTable,
    participant: IntArray,
    marker: IntArray,
    options: LabelingOptions,
) -> IntArray:
    """Fragments named head that stand off their participant's head place.

    Parameters
    ----------
    capture
        The capture (lane frame).
    table
        Its sample table.
    participant, marker
        ``(n_fragments,)`` participant and role of each fragment (-1 for none).
    options
        ``name_head_max_miss_m`` (0 turns the check off), ``name_head_max_duration_s``
        (longer head fragments are kept: they make the head's place).

    Returns
    -------
    IntArray
        Indices of the misplaced head fragments, ascending.
    """
    none = np.zeros(0, dtype=np.int64)
    labeled = (participant >= 0) & (marker >= 0)
    if options.name_head_max_miss_m <= 0 or not labeled.any():
        return none
    n_p = int(participant.max()) + 1
    role = np.where(labeled, marker, -1)[table.fragment]
    who = np.where(labeled, participant, -1)[table.fragment]
    # Each shoulder's place on every participant-frame it is seen.
    s_sh = np.full((2, capture.n_frames, n_p), np.nan)
    d_sh = np.full((2, capture.n_frames, n_p), np.nan)
    for k, side in enumerate((LEFT, RIGHT)):
        rows = np.flatnonzero(role == side)
        s_sh[k, table.frame[rows], who[rows]] = table.s[rows]
        d_sh[k, table.frame[rows], who[rows]] = table.d[rows]
    rows = np.flatnonzero(role == HEAD)
    frame, p = table.frame[rows], who[rows]
    left_s, right_s = s_sh[0, frame, p], s_sh[1, frame, p]
    both = np.isfinite(left_s) & np.isfinite(right_s)
    rows, frame, p = rows[both], frame[both], p[both]
    if rows.size == 0:
        return none
    middle_s = right_s[both] + 0.5 * circular_difference(left_s[both], right_s[both], table.period)
    middle_d = 0.5 * (d_sh[0, frame, p] + d_sh[1, frame, p])
    along = circular_difference(table.s[rows], middle_s, table.period)
    across = table.d[rows] - middle_d
    # The participant's head place: the median over all its head samples seen so.
    place_along = np.full(n_p, np.nan)
    place_across = np.full(n_p, np.nan)
    for q in np.unique(p).tolist():  # one pass per participant
        mine = p == q
        place_along[q] = np.median(along[mine])
        place_across[q] = np.median(across[mine])
    # Each fragment's mean offset over its frames seen with both shoulders.
    frag = table.fragment[rows]
    n_frag = capture.n_fragments
    count = np.bincount(frag, minlength=n_frag)
    miss_along = np.bincount(frag, along - place_along[p], minlength=n_frag)
    miss_across = np.bincount(frag, across - place_across[p], minlength=n_frag)
    with np.errstate(invalid="ignore", divide="ignore"):
        miss = np.hypot(miss_along / count, miss_across / count)
    short = capture.fragment_length <= options.name_head_max_duration_s * capture.frame_rate
    off = (count >= MIN_FRAMES) & short & (miss > options.name_head_max_miss_m)
    return np.flatnonzero(off).astype(np.int64)
