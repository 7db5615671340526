"""Robustness to wrongly labeled markers: repair or drop runs that disagree.

A raw capture's labeling is right for nearly every sample, but the few wrong ones
dominate the maximum error: a shoulder marker named ``L`` that is the right
shoulder implies a centre 0.4 m away, an ``N``/``R`` swap 8 cm away, a sample of the
neighbour a metre away. With the skeleton and the orientation known, every measured
marker implies a centre (eq. 4), and it can also be read *as if it were* each other
marker. Wrong labels show as implied centres that disagree:

1. **with the other markers** (:func:`check_runs`): every run of a marker (a maximal
   stretch of frames where it is measured) is compared with the leave-one-out
   combination of the participant's other markers at the frames they are seen
   together. A run whose mean disagreement exceeds ``tolerance`` is re-read as the
   marker that fits (``N``/``R`` or ``L``/``R`` swaps) or dropped. Overlapping runs
   that disagree with each other are decided worst first, so the right one stays.
2. **with the smooth track** (:func:`check_track`): runs never seen with another
   marker, and single samples, are compared with the track bridged across them
   from the data around (in lane coordinates); a run or sample further than
   ``tolerance`` plus the bridging uncertainty is re-read or dropped.

Both work per participant, vectorised over frames and runs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from crowdmocap.reconstruction._windows import WindowSums
from crowdmocap.reconstruction.orientation import rotate_z

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

__all__ = ["MarkerCheck", "check_runs", "check_track"]

#: Disagreements are clipped at this distance (m) before averaging over a run.
CLIP = 0.5
#: Runs separated by at most this many frames are tested for continuity.
MAX_BRIDGE = 5


@dataclass(frozen=True)
class MarkerCheck:
    """What the marker checks changed.

    Parameters
    ----------
    centres
        ``(n_frames, n_participants, n_markers, 3)`` implied centres, re-read where a
        run was repaired (NaN where not measured or dropped).
    visible
        ``(n_frames, n_participants, n_markers)`` measured and kept.
    relabeled
        Samples re-read as another marker.
    dropped
        Samples dropped.
    """

    centres: FloatArray
    visible: BoolArray
    relabeled: int
    dropped: int


def _runs(
    visible: BoolArray, own: FloatArray, jump: float
) -> tuple[IntArray, IntArray, IntArray, IntArray]:
    """Runs of every marker: ``(marker, start, stop)`` and a frame-to-run index.

    A run is a stretch of consecutive measured frames of one marker, split where
    its own implied centre ``own`` (``(n, M, 3)``) jumps by more than ``jump``
    between frames (another physical marker took over the label).
    """
    n, n_mark = visible.shape
    run_id = np.full((n, n_mark), -1, dtype=np.int64)
    moved = own[1:, :, :2] - own[:-1, :, :2]  # NaN across gaps
    step = moved[..., 0] ** 2 + moved[..., 1] ** 2
    broken = np.concatenate((np.zeros((1, n_mark), dtype=bool), step > jump**2), axis=0)
    start = visible & (~np.concatenate((np.zeros((1, n_mark), bool), visible[:-1])) | broken)
    counter = np.cumsum(start.T.ravel()).reshape(n_mark, n).T - 1
    run_id[visible] = counter[visible]
    n_runs = int(start.sum())
    marker = np.repeat(np.arange(n_mark), start.sum(axis=0)).astype(np.int64)
    starts = np.flatnonzero(start.T.ravel()) % n
    sizes = np.bincount(run_id[visible], minlength=n_runs)
    return marker, starts.astype(np.int64), (starts + sizes).astype(np.int64), run_id


def _continuity_edges(
    own: FloatArray,
    alpha: FloatArray,
    marker: IntArray,
    starts: IntArray,
    stops: IntArray,
    run_id: IntArray,
    tolerance: float,
    step: float,
) -> tuple[IntArray, IntArray, BoolArray]:
    """Runs that continue one another: one starts up to ``MAX_BRIDGE`` frames after the other ends.

    The implied centre must go on: across the walking direction within
    ``tolerance``, along it within ``tolerance + step`` per frame of the pause (a
    swapped marker moves the centre across the lane, another person's marker along
    it); a centre that jumps across by more than twice that, or along by more
    than three times, is a disagreement.
    """
    n, n_mark = run_id.shape
    ends = stops - 1
    firsts, seconds, agrees = [], [], []
    for g in range(1, MAX_BRIDGE + 1):
        at = ends + g
        inside = np.flatnonzero(at < n)
        for m in range(n_mark):
            r1 = inside
            r2 = run_id[at[r1], m]
            ok = r2 >= 0
            r1, r2 = r1[ok], r2[ok]
            ok = starts[r2] == at[r1]
            r1, r2 = r1[ok], r2[ok]
            if r1.size == 0:
                continue
            delta = own[starts[r2], m, :2] - own[ends[r1], marker[r1], :2]
            a = alpha[ends[r1]]
            along = np.cos(a) * delta[:, 0] + np.sin(a) * delta[:, 1]
            across = -np.sin(a) * delta[:, 0] + np.cos(a) * delta[:, 1]
            ok = (np.abs(across) <= tolerance) & (np.abs(along) <= tolerance + step * g)
            bad = np.zeros(ok.shape, dtype=bool)  # BAD_EDGES
            firsts.append(r1[ok | bad])
            seconds.append(r2[ok | bad])
            agrees.append(ok[ok | bad])
    if not firsts:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty, np.zeros(0, dtype=bool)
    return (
        np.concatenate(firsts).astype(np.int64),
        np.concatenate(seconds).astype(np.int64),
        np.concatenate(agrees),
    )


def _pair_edges(
    own: FloatArray,
    visible: BoolArray,
    run_id: IntArray,
    n_runs: int,
    tolerance: float,
    min_overlap: int,
) -> tuple[IntArray, IntArray, BoolArray]:
    """Pairs of runs seen together at least ``min_overlap`` frames, and whether they agree.

    Two runs agree when the mean distance between their implied centres over the
    frames they share is at most ``tolerance``.
    """
    n_mark = visible.shape[1]
    keys, counts, totals = [], [], []
    for i in range(n_mark):
        for j in range(i + 1, n_mark):
            both = visible[:, i] & visible[:, j]
            if not both.any():
                continue
            key = run_id[both, i] * n_runs + run_id[both, j]
            diff = own[both, i, :2] - own[both, j, :2]
            dist = np.minimum(np.sqrt(diff[:, 0] ** 2 + diff[:, 1] ** 2), CLIP)
            # Two runs share one stretch of frames: the keys come in blocks.
            head = np.flatnonzero(np.concatenate(([True], key[1:] != key[:-1])))
            keys.append(key[head])
            counts.append(np.diff(np.append(head, key.size)))
            totals.append(np.add.reduceat(dist, head))
    if not keys:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty, np.zeros(0, dtype=bool)
    key = np.concatenate(keys)
    count = np.concatenate(counts)
    mean = np.concatenate(totals) / np.maximum(count, 1)
    keep = count >= min_overlap
    key, mean = key[keep], mean[keep]
    return (key // n_runs).astype(np.int64), (key % n_runs).astype(np.int64), mean <= tolerance


def _relabel_scores(
    own: FloatArray,
    positions: FloatArray,
    turned: FloatArray,
    trusted: BoolArray,
    run_id: IntArray,
    losers: IntArray,
    n_runs: int,
) -> tuple[FloatArray, FloatArray]:
    """Frames judged and mean distance of each loser run, read as each marker.

    The reference is the plain mean of the centres the trusted markers imply, at
    the frames the run shares with them.
    """
    n_mark = own.shape[1]
    count = np.zeros(n_runs)
    score = np.full((n_runs, n_mark), np.inf)
    is_loser = np.zeros(n_runs + 1, dtype=bool)
    is_loser[losers] = True
    rows, cols = np.nonzero(is_loser[run_id])  # run_id -1 indexes the False at the end
    n_trusted = trusted[rows].sum(axis=1)
    keep = n_trusted > 0
    rows, cols, n_trusted = rows[keep], cols[keep], n_trusted[keep]
    if rows.size == 0:
        return count, score
    ref = np.where(trusted[rows][..., None], own[rows], 0.0).sum(axis=1) / n_trusted[:, None]
    read = positions[rows, cols][:, None, :] - turned[rows]  # (k, M, 3) as each marker
    dist = np.minimum(np.linalg.norm(read - ref[:, None, :], axis=-1), CLIP)
    ids = run_id[rows, cols]
    count = np.bincount(ids, minlength=n_runs).astype(np.float64)
    total = np.stack(
        [np.bincount(ids, weights=dist[:, k], minlength=n_runs) for k in range(n_mark)], axis=1
    )
    score = np.where(count[:, None] > 0, total / np.maximum(count, 1.0)[:, None], np.inf)
    return count, score


def check_runs(
    positions: FloatArray,
    own: FloatArray,
    alpha: FloatArray,
    offsets: FloatArray,
    *,
    tolerance: float,
    min_overlap: int,
    jump: float,
    step: float,
) -> MarkerCheck:
    """Repair or drop the runs of one participant that disagree with its other runs.

    Runs (stretches of one marker, split where the marker jumps) that are seen
    together and imply the same centre, or that continue one another after a
    short pause, form groups; of two groups that disagree while seen together,
    the larger (in samples) is the participant. The runs of the smaller one are
    re-read as the marker that agrees with the larger (a swapped name) or dropped.

    Parameters
    ----------
    positions
        ``(n, M, 3)`` measured markers of one participant, NaN where missing.
    own
        ``(n, M, 3)`` the centres they imply as labeled, ``Z_m - R_z(alpha) L_m``.
    alpha
        ``(n,)`` orientation (walking direction).
    offsets
        ``(M, 3)`` the participant's skeleton.
    tolerance
        Largest mean disagreement (m) of two right runs.
    min_overlap
        Frames two runs must share to be compared.
    jump
        A run is split where its implied centre moves more than this (m) between
        consecutive frames.
    step
        Largest motion (m) of the centre per frame, for runs that continue one
        another after a pause.

    Returns
    -------
    MarkerCheck
        With ``(n, M, 3)`` centres and ``(n, M)`` visibility.
    """
    visible = ~np.isnan(own[..., 0])
    centres = own.copy()
    marker, starts, stops, run_id = _runs(visible, own, jump)
    n_runs = marker.size
    first, second, agree = _pair_edges(own, visible, run_id, n_runs, tolerance, min_overlap)
    f2, s2, a2 = _continuity_edges(own, alpha, marker, starts, stops, run_id, tolerance, step)
    first = np.concatenate((first, f2))
    second = np.concatenate((second, s2))
    agree = np.concatenate((agree, a2))
    if agree.all():
        return MarkerCheck(centres, visible, 0, 0)
    n_comp, comp = connected_components(
        coo_matrix((np.ones(int(agree.sum())), (first[agree], second[agree])), (n_runs, n_runs)),
        directed=False,
    )
    size = np.bincount(comp, weights=(stops - starts).astype(np.float64), minlength=n_comp)
    conflicts: dict[int, set[int]] = {}
    for ca, cb in zip(comp[first[~agree]].tolist(), comp[second[~agree]].tolist(), strict=True):
        if ca != cb:
            conflicts.setdefault(ca, set()).add(cb)
            conflicts.setdefault(cb, set()).add(ca)
    # The larger of two disagreeing groups is the participant; a group whose every
    # rival lost stays.
    order = sorted(conflicts, key=lambda k: (-size[k], k))
    accepted = np.ones(n_comp, dtype=bool)
    for c in order:
        if any(accepted[o] and size[o] >= size[c] for o in conflicts[c]):
            accepted[c] = False
    for c in order:
        if not accepted[c] and not any(accepted[o] for o in conflicts[c]):
            accepted[c] = True
    losers = np.flatnonzero(~accepted[comp])
    if losers.size == 0:
        return MarkerCheck(centres, visible, 0, 0)
    turned = rotate_z(alpha[:, None], offsets[None])  # (n, M, 3)
    run_of = np.where(run_id >= 0, run_id, n_runs)
    trusted = visible & np.append(accepted[comp], False)[run_of]
    count, score = _relabel_scores(own, positions, turned, trusted, run_of, losers, n_runs)
    relabeled = dropped = 0
    for r in losers.tolist():  # few per participant
        best = int(np.argmin(score[r]))
        m, frames = int(marker[r]), slice(starts[r], stops[r])
        if count[r] >= min_overlap and score[r, best] <= tolerance and best != m:
            centres[frames, m] = positions[frames, m] - turned[frames, best]
            relabeled += stops[r] - starts[r]
        else:
            centres[frames, m] = np.nan
            visible[frames, m] = False
            dropped += stops[r] - starts[r]
    return MarkerCheck(centres, visible, relabeled, dropped)


def check_track(
    centres: FloatArray,
    visible: BoolArray,
    centre: FloatArray,
    *,
    half: int,
    tolerance: float,
) -> BoolArray:
    """Markers far from the participant's local track, at every frame.

    The track is a local straight line through the combined centres over
    ``+-half`` frames (weighted by the markers seen): a short stretch of wrong
    samples pulls it by a fraction of its own error only, so its markers stand
    out by more than ``tolerance``, while the gait and the curvature of the lane
    stay well below it for windows of a few tenths of a second.

    Parameters
    ----------
    centres
        ``(n, P, M, 3)`` implied centres, NaN where not measured.
    visible
        ``(n, P, M)`` measured markers.
    centre
        ``(n, P, 3)`` combined centre, NaN where no marker.
    half
        Half window, frames.
    tolerance
        Largest horizontal distance (m) of a right marker from the track.

    Returns
    -------
    ``(n, P, M)`` markers to drop.
    """
    far = np.zeros(visible.shape, dtype=bool)
    count = visible.sum(axis=2).astype(np.float64)
    for p in range(visible.shape[1]):
        rows = np.flatnonzero(count[:, p] > 0)
        if rows.size == 0:
            continue
        w = count[:, p]
        value = np.where(w[:, None] > 0, centre[:, p, :2] * w[:, None], 0.0)
        track, _, _ = WindowSums(w, value).fit(rows - half, rows + half, rows.astype(float), 2)
        diff = centres[rows, p, :, :2] - track[:, None, :]
        dist = np.sqrt(diff[..., 0] ** 2 + diff[..., 1] ** 2)
        far[rows, p] = visible[rows, p] & (dist > tolerance)
    return far
