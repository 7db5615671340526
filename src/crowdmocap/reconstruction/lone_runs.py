"""Re-read lone markers whose across-lane level disagrees with the participant's.

Where a participant is seen through one marker only (the others occluded), the
checks of :mod:`.outliers` have nothing to compare it with: no other marker is seen
together, and the track around it is a gap. A wrongly named marker there (the left
shoulder named ``N``, say) implies a centre 0.3 m across the lane and drags the gap
filling with it. Across the lane people change their level slowly, so the level
``d`` of the participant's centre where two or more markers are seen just before and
just after such a *lone run*, interpolated in time across it, tells which marker it
is: the run is re-read as the marker whose implied level agrees with it. (A mean
level over the seconds around does not do: real walkers drift 0.3 m across the lane
in a few seconds, and correct markers were re-read.) Trusted frames are needed on both
sides of the run: a level held from one side (a run that ends the trial, or one before
a long gap) misses the walker's drift meanwhile, and a correct left shoulder seen
alone for the last 2 s of a real-oval replay was re-read as the right, 0.3 m off.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from crowdmocap.geometry.lane import Lane
from crowdmocap.reconstruction.orientation import rotate_z

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

__all__ = ["jumping_lone_runs", "reread_lone_runs"]


def _lone_run_ids(lone_marker: IntArray) -> tuple[IntArray, IntArray, IntArray]:
    """Run index per flat frame (-1 outside runs) and the runs' flat start and stop.

    ``lone_marker`` is ``(n_part, n)``: the single seen marker, or -1.
    """
    flat = lone_marker.ravel()
    n = lone_marker.shape[1]
    inside = flat >= 0
    start = inside.copy()
    start[1:] &= (flat[1:] != flat[:-1]) | ~inside[:-1]
    start[::n] = inside[::n]
    run_id = np.where(inside, np.cumsum(start) - 1, -1)
    first = np.flatnonzero(start)
    counts = np.bincount(run_id[inside], minlength=first.size)
    return run_id, first, first + counts


def reread_lone_runs(
    positions: FloatArray,
    centres: FloatArray,
    visible: BoolArray,
    centre: FloatArray,
    alpha: FloatArray,
    offsets: FloatArray,
    lane: Lane,
    *,
    half: int,
    min_reference: int,
    tolerance: float,
) -> tuple[FloatArray, int]:
    """Re-read lone runs as the marker that keeps the participant's across level.

    Parameters
    ----------
    positions
        ``(n, P, M, 3)`` measured markers, NaN where missing.
    centres
        ``(n, P, M, 3)`` centres the markers imply (as checked so far); the re-read
        runs are written into it.
    visible
        ``(n, P, M)`` kept markers.
    centre
        ``(n, P, 3)`` combined centres.
    alpha
        ``(n, P)`` orientation.
    offsets
        ``(P, M, 3)`` skeleton offsets.
    lane
        The lane.
    half
        Frames each side of a run that must hold ``min_reference`` trusted frames.
    min_reference
        Frames with two or more markers the reference needs.
    tolerance
        A run is re-read when its level is further than ``tolerance`` (m) from the
        reference and another marker's reading lies within ``tolerance / 2``.

    Returns
    -------
    centres
        ``centres`` itself, with the re-read runs.
    relabeled
        Samples re-read.
    """
    n, n_part, n_mark = visible.shape
    count = visible.sum(axis=2)
    lone_marker = np.where(count == 1, np.argmax(visible, axis=2), -1).T  # (P, n)
    run_id, first, stop = _lone_run_ids(lone_marker)
    out = centres
    if first.size == 0:
        return out, 0
    _, d_centre = lane.to_lane(centre[..., :2])
    trusted = (count >= 2) & np.isfinite(d_centre)
    weight = np.concatenate((np.zeros((1, n_part)), np.cumsum(trusted, axis=0)))
    part = first // n
    lo = np.clip(first % n - half, 0, n)
    hi = np.clip((stop - 1) % n + 1 + half, 0, n)
    ref_count = weight[hi, part] - weight[lo, part]
    # Trusted frames on both sides: a level held from one side only (a trial's end)
    # says nothing of a walker drifting across the lane meanwhile.
    before = weight[first % n, part] - weight[lo, part]
    after = weight[hi, part] - weight[(stop - 1) % n + 1, part]
    ref_count = np.where((before > 0) & (after > 0), ref_count, 0)
    # Every lone frame read as each marker, and the level it is compared with: the
    # trusted level interpolated in time (per participant).
    rows = np.flatnonzero(run_id >= 0)
    p, t = rows // n, rows % n
    ref_frame = np.zeros(rows.size)
    frames = np.arange(n)
    for q in np.unique(p).tolist():
        ok = trusted[:, q]
        if ok.any():
            at = p == q
            ref_frame[at] = np.interp(t[at], frames[ok], d_centre[ok, q])
    m = lone_marker.ravel()[rows]
    measured = positions[t, p, m]  # (k, 3)
    implied = measured[:, None, :] - rotate_z(alpha[t, p][:, None], offsets[p])  # (k, M, 3)
    _, d_read = lane.to_lane(implied[..., :2])
    ids = run_id[rows]
    n_runs = first.size
    frames_seen = np.bincount(ids, minlength=n_runs).astype(np.float64)
    mean = (
        np.stack(
            [np.bincount(ids, weights=d_read[:, k], minlength=n_runs) for k in range(n_mark)],
            axis=1,
        )
        / np.maximum(frames_seen, 1.0)[:, None]
    )
    ref = np.bincount(ids, weights=ref_frame, minlength=n_runs) / np.maximum(frames_seen, 1.0)
    dev = np.abs(mean - ref[:, None])
    own = lone_marker.ravel()[first]
    best = np.argmin(dev, axis=1)
    runs = np.arange(n_runs)
    change = (
        (ref_count >= min_reference)
        & (dev[runs, own] > tolerance)
        & (dev[runs, best] <= 0.5 * tolerance)
        & (best != own)
    )
    pick = change[ids]
    out[t[pick], p[pick], m[pick]] = implied[pick, best[ids[pick]]]
    return out, int(pick.sum())


def jumping_lone_runs(
    centres: FloatArray,
    visible: BoolArray,
    lane: Lane,
    *,
    max_gap: int,
    max_jump: float,
    max_length: int,
) -> BoolArray:
    """Samples of lone runs that jump across the lane from the next or previous one.

    Two lone runs of one participant at most ``max_gap`` frames apart, with nothing
    seen between them, whose implied centres (at the end of the first and the start
    of the second) lie more than ``max_jump`` apart across the lane cannot both be
    named right: nobody steps that far sideways so fast (on real-oval replays, an
    inner right shoulder seen alone for 5 frames, named the left one, 0.1 s before the
    left one came back alone: 0.3 m apart). Neither has another marker to be checked
    against, so the shorter one, when at most ``max_length`` frames long, is dropped.

    Parameters
    ----------
    centres
        ``(n, P, M, 3)`` centres the markers imply.
    visible
        ``(n, P, M)`` kept markers.
    lane
        The lane.
    max_gap, max_jump, max_length
        See above (frames, metres, frames).

    Returns
    -------
    BoolArray
        ``(n, P, M)`` True for the samples to drop.
    """
    n, n_part, _ = visible.shape
    drop = np.zeros(visible.shape, dtype=bool)
    count = visible.sum(axis=2)
    lone_marker = np.where(count == 1, np.argmax(visible, axis=2), -1).T  # (P, n)
    _, first, stop = _lone_run_ids(lone_marker)
    if first.size < 2:
        return drop
    part, t0, t1 = first // n, first % n, (stop - 1) % n
    marker = lone_marker.ravel()[first]
    # Consecutive runs of one participant with no frame seen between them.
    seen = np.zeros((n + 1, n_part), dtype=np.int32)
    np.cumsum(count > 0, axis=0, out=seen[1:])
    a, b = np.arange(first.size - 1), np.arange(1, first.size)
    pair = (part[a] == part[b]) & (t0[b] - t1[a] - 1 <= max_gap)
    pair &= seen[t0[b], part[a]] - seen[t1[a] + 1, part[a]] == 0
    a, b = a[pair], b[pair]
    if a.size == 0:
        return drop
    _, d_end = lane.to_lane(centres[t1[a], part[a], marker[a], :2])
    _, d_start = lane.to_lane(centres[t0[b], part[b], marker[b], :2])
    jump = np.abs(d_start - d_end) > max_jump
    length = stop - first
    shorter = np.where(length[a[jump]] <= length[b[jump]], a[jump], b[jump])
    shorter = shorter[length[shorter] <= max_length]
    for r in shorter.tolist():
        drop[t0[r] : t1[r] + 1, part[r], marker[r]] = True
    return drop
