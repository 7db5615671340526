"""Robustness to wrongly labeled markers: repair or drop runs that disagree.

A raw capture's labeling is right for nearly every sample, but the few wrong ones
dominate the maximum error: a shoulder marker named ``L`` that is the right
shoulder implies a centre 0.4 m away, an ``N``/``R`` swap 8 cm away, a sample of the
neighbour a metre away. With the skeleton and the orientation known, every measured
marker implies a centre (eq. 4), and it can also be read *as if it were* each other
marker. Wrong labels show as implied centres that disagree:

1. **with the other runs** (:func:`check_runs`): a run is a stretch of frames where
   one marker is measured, split where it jumps (another marker took the label).
   Runs seen together whose implied centres agree, and runs that continue one
   another across a pause of a few frames, form groups (connected components);
   of two groups that disagree while seen together, the larger is the
   participant. The runs of the smaller are re-read as the marker that agrees
   with the larger (``N``/``R`` or ``L``/``R`` swaps) or dropped.
2. **with the local track** (:func:`check_track`): a marker whose implied centre
   lies far from a local straight line through the participant's combined
   centres (a few tenths of a second) is dropped: short stretches of a
   neighbour's samples, seen alone or with the participant's own markers.

The estimation also drops lone islands of data inside long gaps that the bridge
across them rejects (``estimate._lone_islands``). Both checks are vectorised over
frames, runs and participants.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from crowdmocap.reconstruction.orientation import rotate_z

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

__all__ = ["MarkerCheck", "check_runs", "check_track"]

#: Disagreements are clipped at this distance (m) before averaging over a run.
CLIP = 0.5
#: A pair of markers agrees within this factor times the given percentile of its
#: distances over the trial, when that exceeds the tolerance.
SPREAD_FACTOR = 2.0
SPREAD_PERCENTILE = 95.0
#: ... but never beyond this factor times the tolerance.
SPREAD_MAX = 3.0
#: The percentile is taken over at most about this many evenly spread frames.
SPREAD_SAMPLES = 20000
#: A losing run that fits no other marker is dropped only when it lies further
#: than this factor times the tolerance from the winners (a gap costs more than a
#: marker a few centimetres off).
DROP_FACTOR = 3.0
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
    visible: BoolArray, own: FloatArray, jump: float, block: int
) -> tuple[IntArray, IntArray, IntArray, IntArray]:
    """Runs of every marker: ``(marker, start, stop)`` and a frame-to-run index.

    A run is a stretch of consecutive measured frames of one marker, split where
    its own implied centre ``own`` (``(n, M, 3)``) jumps by more than ``jump``
    between frames (another physical marker took over the label), and at every
    multiple of ``block`` (participants laid end to end).
    """
    n, n_mark = visible.shape
    # The squared horizontal move, one axis at a time and in place (NaN across gaps):
    # ``own`` holds every participant-frame, an ``(n, M, 2)`` difference is large.
    moved = own[1:, :, 0] - own[:-1, :, 0]
    moved *= moved
    across = own[1:, :, 1] - own[:-1, :, 1]
    across *= across
    moved += across
    del across
    with np.errstate(invalid="ignore"):
        broken = np.ones((n, n_mark), dtype=bool)
        broken[1:] = (moved > jump**2) | ~visible[:-1]
    del moved
    broken[::block] = True
    start = visible & broken
    end = np.ones((n, n_mark), dtype=bool)
    end[:-1] = start[1:] | ~visible[1:]
    end &= visible
    # Marker-major order: the runs of marker 0, then of marker 1, ...
    flat_start = start.T.ravel()
    counter = np.cumsum(flat_start) - 1
    run_id = np.where(visible.T.ravel(), counter, -1).reshape(n_mark, n).T
    first = np.flatnonzero(flat_start)
    last = np.flatnonzero(end.T.ravel())
    return (
        (first // n).astype(np.int64),
        (first % n).astype(np.int64),
        (last % n + 1).astype(np.int64),
        run_id,
    )


def _continuity_edges(
    own: FloatArray,
    alpha: FloatArray,
    marker: IntArray,
    starts: IntArray,
    stops: IntArray,
    run_id: IntArray,
    tolerance: float,
    step: float,
    block: int,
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
        inside = np.flatnonzero((at < n) & (at // block == ends // block))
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
    frames they share is at most ``tolerance`` or, for a pair of markers whose
    implied centres the gait spreads more, :data:`SPREAD_FACTOR` times the
    :data:`SPREAD_PERCENTILE` percentile of their distance over the trial (the
    wrong labels are far too few to move it), at most :data:`SPREAD_MAX` times
    ``tolerance``.
    """
    n_mark = visible.shape[1]
    keys, counts, totals, limits = [], [], [], []
    flat = own[..., :2]
    for i in range(n_mark):
        for j in range(i + 1, n_mark):
            rows = np.flatnonzero(visible[:, i] & visible[:, j])
            if rows.size == 0:
                continue
            key = run_id[rows, i] * n_runs + run_id[rows, j]
            diff = flat[rows, i] - flat[rows, j]
            dist = np.minimum(np.sqrt(np.einsum("ij,ij->i", diff, diff)), CLIP)
            # Two runs share one stretch of frames: the keys come in blocks.
            head = np.flatnonzero(np.concatenate(([True], key[1:] != key[:-1])))
            keys.append(key[head])
            counts.append(np.diff(np.append(head, key.size)))
            totals.append(np.add.reduceat(dist, head))
            # The gait (shoulder yaw, head sway) spreads some pairs more than others.
            sample = dist[:: max(1, dist.size // SPREAD_SAMPLES)]
            spread = SPREAD_FACTOR * float(np.percentile(sample, SPREAD_PERCENTILE))
            limits.append(np.full(head.size, min(max(tolerance, spread), SPREAD_MAX * tolerance)))
    if not keys:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty, np.zeros(0, dtype=bool)
    key = np.concatenate(keys)
    count = np.concatenate(counts)
    mean = np.concatenate(totals) / np.maximum(count, 1)
    keep = count >= min_overlap
    key, mean, within = key[keep], mean[keep], np.concatenate(limits)[keep]
    return (key // n_runs).astype(np.int64), (key % n_runs).astype(np.int64), mean <= within


def _relabel_scores(
    own: FloatArray,
    measured: Callable[[IntArray], FloatArray],
    turned: Callable[[IntArray], FloatArray],
    trusted: BoolArray,
    run_id: IntArray,
    losers: IntArray,
    n_runs: int,
) -> tuple[FloatArray, FloatArray]:
    """Frames judged and mean distance of each loser run, read as each marker.

    The reference is the plain mean of the centres the trusted markers imply, at
    the frames the run shares with them; ``measured(rows)`` gives the ``(k, M, 3)``
    markers at those rows and ``turned(rows)`` the skeleton offsets turned by the
    orientation there.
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
    read = measured(rows)[np.arange(rows.size), cols][:, None, :] - turned(rows)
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
    overwrite: bool = False,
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
        ``(n, M, 3)`` measured markers of one participant, NaN where missing, or
        ``(n, P, M, 3)`` for every participant at once.
    own
        Same shape: the centres they imply as labeled, ``Z_m - R_z(alpha) L_m``.
    alpha
        ``(n,)`` or ``(n, P)`` orientation (walking direction).
    offsets
        ``(M, 3)`` or ``(P, M, 3)`` skeleton offsets.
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
    overwrite
        ``own`` may be changed in place, the centres returned then share its memory
        (no copy when it is laid out participant-major, ``(P, n, M, 3)`` in memory).

    Returns
    -------
    MarkerCheck
        Centres and visibility shaped as ``own`` and its first axes.
    """
    single = own.ndim == 3
    if single:
        positions, own, alpha, offsets = (
            positions[:, None],
            own[:, None],
            alpha[:, None],
            offsets[None],
        )
    n, n_part, n_mark = own.shape[:3]
    # Participants laid end to end along one time axis: one pass for everybody.
    given = own
    own = own.transpose(1, 0, 2, 3).reshape(n_part * n, n_mark, 3)
    if np.may_share_memory(own, given) and not overwrite:
        own = own.copy()
    alpha = alpha.T.reshape(-1)
    visible = ~np.isnan(own[..., 0])
    centres = own  # changed only after every comparison is made

    def turned(rows: IntArray) -> FloatArray:
        return rotate_z(alpha[rows][:, None], offsets[rows // n])

    def measured(rows: IntArray) -> FloatArray:
        return positions[rows % n, rows // n]  # (k, M, 3)

    def result(relabeled: int, dropped: int) -> MarkerCheck:
        out = centres.reshape(n_part, n, n_mark, 3).transpose(1, 0, 2, 3)
        kept = visible.reshape(n_part, n, n_mark).transpose(1, 0, 2)
        if single:
            return MarkerCheck(out[:, 0], kept[:, 0], relabeled, dropped)
        return MarkerCheck(out, kept, relabeled, dropped)

    marker, starts, stops, run_id = _runs(visible, own, jump, n)
    n_runs = marker.size
    first, second, agree = _pair_edges(own, visible, run_id, n_runs, tolerance, min_overlap)
    f2, s2, a2 = _continuity_edges(own, alpha, marker, starts, stops, run_id, tolerance, step, n)
    first = np.concatenate((first, f2))
    second = np.concatenate((second, s2))
    agree = np.concatenate((agree, a2))
    if agree.all():
        return result(0, 0)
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
        return result(0, 0)
    run_of = np.where(run_id >= 0, run_id, n_runs)
    trusted = visible & np.append(accepted[comp], False)[run_of]
    count, score = _relabel_scores(own, measured, turned, trusted, run_of, losers, n_runs)
    relabeled = dropped = 0
    for r in losers.tolist():  # few per participant
        best = int(np.argmin(score[r]))
        m, rows = int(marker[r]), np.arange(starts[r], stops[r])
        if count[r] >= min_overlap and score[r, best] <= tolerance and best != m:
            centres[rows, m] = measured(rows)[:, m] - turned(rows)[:, best]
            relabeled += rows.size
        elif count[r] < min_overlap or score[r, m] <= DROP_FACTOR * tolerance:
            continue  # not far enough to be worth the gap its dropping would make
        else:
            centres[rows, m] = np.nan
            visible[rows, m] = False
            dropped += rows.size
    return result(relabeled, dropped)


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
    track = _local_line(centre[..., :2], visible.sum(axis=2).astype(np.float64), half)
    diff = centres[..., :2] - track[:, :, None, :]
    with np.errstate(invalid="ignore"):
        far = visible & (diff[..., 0] ** 2 + diff[..., 1] ** 2 > tolerance**2)
    return np.asarray(far, dtype=bool)


def _local_line(values: FloatArray, weight: FloatArray, half: int) -> FloatArray:
    """Weighted local straight line over ``+-half`` frames, at every frame, every column.

    ``values`` ``(n, P, k)`` (NaN where ``weight`` is 0), ``weight`` ``(n, P)``; a
    window with a single frame of data gives that value, an empty one NaN.
    """
    n = weight.shape[0]
    frames = np.arange(n, dtype=np.float64)[:, None]
    w = weight
    y = np.where(w[..., None] > 0, values, 0.0) * w[..., None]

    def cum(a: FloatArray) -> FloatArray:
        return np.concatenate((np.zeros((1, *a.shape[1:])), np.cumsum(a, axis=0)))

    c0, c1, c2 = cum(w), cum(w * frames), cum(w * frames**2)
    cy0, cy1 = cum(y), cum(y * frames[..., None])
    lo = np.clip(np.arange(n) - half, 0, n)
    hi = np.clip(np.arange(n) + half + 1, 0, n)
    s0, m1, m2 = c0[hi] - c0[lo], c1[hi] - c1[lo], c2[hi] - c2[lo]
    t = frames
    s1 = m1 - t * s0
    s2 = m2 - 2 * t * m1 + t * t * s0
    y0 = cy0[hi] - cy0[lo]
    y1 = (cy1[hi] - cy1[lo]) - t[..., None] * y0
    with np.errstate(divide="ignore", invalid="ignore"):
        det = s0 * s2 - s1 * s1
        line = det > 1e-9 * np.maximum(s0 * s0, 1.0)
        safe = np.where(line, det, 1.0)[..., None]
        intercept = (s2[..., None] * y0 - s1[..., None] * y1) / safe
        constant = y0 / s0[..., None]
    out = np.where(line[..., None], intercept, constant)
    out[s0 <= 0] = np.nan
    return out
