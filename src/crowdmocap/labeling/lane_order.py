"""Fragments placed by the order along the lane: between two known walkers, one unseen.

Walking single file, participants keep their order along the lane. Where a
participant is seen on none of a fragment's frames its centre is only a guess along
the crowd's flow, and a fragment of it may lie far from that guess (0.4-0.5 m for a
walker hidden from the trial's start on the project's real-oval replays). But when
the fragment lies between the two participants known nearest behind and ahead of
it, clear of both, and the order says exactly one participant walks between those
two, the fragment is that participant's or a ghost's. A ghost is told apart by what
a marker does: it travels with the crowd around it, at the height and place across
the lane of the trial's markers.

All of this holds in single file only: where the walkers' bodies fill a band across
the lane wide enough for two abreast (:func:`walked_band`, ``single_file_max_band_m``),
one may overtake another, and the pipeline uses neither these claims nor the order's
link penalties.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from crowdmocap.data import Capture
from crowdmocap.labeling._tables import IntArray, SampleTable, circular_difference
from crowdmocap.labeling.assignment import ParticipantTracks
from crowdmocap.labeling.options import LabelingOptions
from crowdmocap.labeling.tracks import GroupTracks

__all__ = ["claim_between_neighbours", "lane_order", "walked_band"]

BoolArray = NDArray[np.bool_]

#: Height and across-lane band of the trial's markers: their 0.5-99.5 % range
#: widened by this much (m).
BAND_MARGIN_M = 0.05


def walked_band(tracks: GroupTracks, is_multi: BoolArray) -> float:
    """Width (m) of the band across the lane that the walkers' bodies fill.

    The 0.5-99.5 % range of the place across the lane of the groups that hold several
    markers (bodies), over their frames with two markers or more; 0 without any. Walkers
    pass each other only where this leaves room for two bodies abreast.
    """
    if not is_multi.any():
        return 0.0
    body = np.repeat(is_multi, np.diff(tracks.offset))
    d = tracks.d[body & (tracks.count >= 2) & np.isfinite(tracks.d)]
    if d.size == 0:
        return 0.0
    low, high = np.percentile(d, [0.5, 99.5])
    return float(high - low)


def lane_order(ptracks: ParticipantTracks) -> IntArray:
    """Rank of every participant in the single file (along increasing ``s``).

    Taken on the frame where the most participants are measured (the others by their
    centres guessed along the flow).
    """
    frame = int(np.argmax(ptracks.measured.sum(axis=1)))
    place = np.mod(np.nan_to_num(ptracks.s[frame], nan=np.inf), ptracks.period)
    rank = np.empty(ptracks.n_participants, dtype=np.int64)
    rank[np.argsort(place, kind="stable")] = np.arange(ptracks.n_participants)
    return rank


def _in_order(rel: np.ndarray, rank: IntArray) -> BoolArray:
    """True for rows whose known participants stand along the lane in ``rank`` order.

    ``rel`` is ``(k, n_p)``: positions along the lane relative to a point (NaN where
    unknown). Sorted by position, the ranks must rise around the lane: at most one
    step down, over the wrap.
    """
    n_p = rank.size
    order = np.argsort(np.where(np.isfinite(rel), rel, np.inf), axis=1)
    ranks = rank[order].astype(np.float64)
    ranks[~np.isfinite(np.take_along_axis(rel, order, axis=1))] = np.nan
    nxt = np.roll(ranks, -1, axis=1)
    # Unknown participants sort last: compare each known one with the next known.
    nxt_known = np.where(np.isfinite(nxt), nxt, ranks[:, :1])
    steps = np.mod(nxt_known - ranks, n_p)
    count = np.isfinite(ranks).sum(axis=1)
    total = np.where(np.isfinite(steps), steps, 0.0).sum(axis=1)
    # Around the lane once: the steps add up to n_p (or 0 for one participant).
    return np.asarray((count <= 1) | (total == n_p), dtype=bool)


def claim_between_neighbours(
    capture: Capture,
    table: SampleTable,
    ptracks: ParticipantTracks,
    participant: IntArray,
    candidates: BoolArray,
    options: LabelingOptions,
) -> IntArray:
    """Participant of each candidate fragment placed by the order along the lane.

    A fragment is placed (``order_*`` options of
    :class:`~crowdmocap.labeling.options.LabelingOptions`) when, at its first, middle
    and last samples:

    - of the participants known throughout (measured within ``order_reach_s`` of
      those frames), it lies ``order_clearance_m`` or more from the nearest behind
      and ahead, and they all stand in the single file's order;
    - exactly one participant walks between those two, and it is measured on none of
      the fragment's frames;
    - the two walk ``order_min_crowd_speed_m_per_s`` or faster, and the fragment
      travels along the lane within ``order_travel_ratio`` of their mean travel;
    - it is at the height and place across the lane of the trial's markers (those
      of ``participant``).

    Parameters
    ----------
    capture, table
        The capture and its lane coordinates.
    ptracks
        Participant centres.
    participant
        ``(n_fragments,)`` participant of each fragment so far (-1 for none).
    candidates
        ``(n_fragments,)`` True for the fragments that may be placed.
    options
        Labeling options.

    Returns
    -------
    IntArray
        ``(n_fragments,)`` the participant of each fragment placed, -1 elsewhere.
    """
    n_p = ptracks.n_participants
    out = np.full(capture.n_fragments, -1, dtype=np.int64)
    frags = np.flatnonzero(candidates & (capture.fragment_length >= options.order_min_samples))
    labeled = participant[table.fragment] >= 0
    if frags.size == 0 or n_p < 3 or not labeled.any():
        return out
    rank = lane_order(ptracks)
    by_rank = np.argsort(rank)
    offset = capture.fragment_offset
    first, last = offset[frags], offset[frags + 1] - 1
    rows = np.stack((first, (first + last) // 2, last), axis=1)  # (k, 3) samples
    frames = table.frame[rows]
    # Frames measured up to each frame, per participant: the measured frames of a span.
    n = ptracks.s.shape[0]
    counts = np.zeros((n + 1, n_p), dtype=np.int32)
    np.cumsum(np.asarray(ptracks.measured, dtype=bool), axis=0, out=counts[1:])
    seen = (counts[frames[:, 2] + 1] - counts[frames[:, 0]]) > 0  # (k, n_p)
    # Known throughout: measured within the reach of its first, middle and last frame.
    reach = round(options.order_reach_s * capture.frame_rate)
    lo, hi = np.clip(frames - reach, 0, n), np.clip(frames + reach + 1, 0, n)
    known: BoolArray = np.asarray(((counts[hi] - counts[lo]) > 0).all(axis=1), dtype=bool)
    # From the fragment to every participant's centre along the lane, (k, 3, n_p).
    rel = circular_difference(ptracks.s[frames], table.s_wrapped[rows][..., None], ptracks.period)
    rel = np.where(known[:, None, :] & np.isfinite(rel), rel, np.nan)
    mid = rel[:, 1]
    b = np.argmax(np.where(mid < 0, mid, -np.inf), axis=1)
    a = np.argmin(np.where(mid > 0, mid, np.inf), axis=1)
    k = np.arange(frags.size)
    clearance = np.minimum(-rel[k, :, b], rel[k, :, a]).min(axis=1)
    u = by_rank[np.mod(rank[b] + 1, n_p)]
    in_order = _in_order(rel.reshape(-1, n_p), rank).reshape(-1, 3).all(axis=1)
    lone = (
        (np.mod(rank[a] - rank[b], n_p) == 2)
        & ~seen[k, u]
        & in_order
        & (clearance >= options.order_clearance_m)  # NaN (nobody known) fails
    )
    # Travels with the crowd around it.
    s_b = ptracks.s[frames, b[:, None]]
    s_a = ptracks.s[frames, a[:, None]]
    crowd = 0.5 * (
        circular_difference(s_b[:, 2], s_b[:, 0], ptracks.period)
        + circular_difference(s_a[:, 2], s_a[:, 0], ptracks.period)
    )
    seconds = np.maximum(frames[:, 2] - frames[:, 0], 1) / capture.frame_rate
    travel = (table.s[rows[:, 2]] - table.s[rows[:, 0]]) * np.sign(crowd)
    ratio = options.order_travel_ratio
    moving = (np.abs(crowd) >= options.order_min_crowd_speed_m_per_s * seconds) & (
        (travel >= np.abs(crowd) / ratio) & (travel <= np.abs(crowd) * ratio)
    )
    # Where the trial's markers are.
    z_lo, z_hi = np.percentile(table.z[labeled], [0.5, 99.5])
    d_lo, d_hi = np.percentile(table.d[labeled], [0.5, 99.5])
    z, d = table.z[rows], table.d[rows]
    placed_like = (
        (z >= z_lo - BAND_MARGIN_M)
        & (z <= z_hi + BAND_MARGIN_M)
        & (d >= d_lo - BAND_MARGIN_M)
        & (d <= d_hi + BAND_MARGIN_M)
    ).all(axis=1)
    placed = lone & moving & placed_like
    out[frags[placed]] = u[placed]
    return out
