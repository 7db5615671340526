"""Link groups across gaps into participant tracks (paper section 3.2, "Matching").

The paper bridges gaps shorter than 2 s by linear extrapolation along the lane and merges
what is left by hand. Here every plausible link (a group's end to a later group's start,
or a short overlap) is scored at once and a global assignment (sparse min-cost bipartite
matching) picks the links: a group end takes at most one successor and a group start at
most one predecessor. A gap is bridged by following the crowd's velocity field or by
the group's own velocity (the paper's linear extrapolation), whichever fits the link
better (``link_predictor="either"``; ``"flow"`` or ``"linear"`` for one of them); a
link that would make a walker pass a neighbour in single file costs extra, and two links
that together make two neighbours hidden at once swap places are exchanged for the
crossed pair when it costs at most that much more (the crossed links scored with wider
gates when they are no candidates).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import min_weight_full_bipartite_matching

from crowdmocap.data import Capture
from crowdmocap.labeling._tables import FloatArray, IntArray, circular_difference
from crowdmocap.labeling.continuity import continuation_pairs
from crowdmocap.labeling.extensions import TrackExtensions
from crowdmocap.labeling.options import LabelingOptions
from crowdmocap.labeling.stature import height_penalty, level_penalty
from crowdmocap.labeling.tracks import FlowField, GroupTracks, alive_table, order_crossings

__all__ = [
    "ContinuityLinks",
    "LinkCandidates",
    "Linking",
    "continuity_links",
    "estimate_participant_count",
    "gate_weight",
    "link_across_common_gaps",
    "link_groups",
    "occupied_gaps",
    "riding_tracks",
]


@dataclass(frozen=True)
class LinkCandidates:
    """Scored candidate links ``before -> after`` between tracks.

    Parameters
    ----------
    before, after
        ``(n,)`` track indices.
    cost
        Mismatch along the lane in metres (plus penalties).
    gap_s
        Gap in seconds (negative for an overlap).
    """

    before: IntArray
    after: IntArray
    cost: FloatArray
    gap_s: FloatArray


@dataclass(frozen=True)
class ContinuityLinks:
    """Track pairs joined by a marker that resumes where it was heading.

    Parameters
    ----------
    before, after
        ``(n,)`` track indices (``after`` starts and ends later).
    distance
        ``(n,)`` how far apart the marker's two extrapolated ends meet, in metres.
    """

    before: IntArray
    after: IntArray
    distance: FloatArray


def continuity_links(
    capture: Capture,
    group: IntArray,
    tracks: GroupTracks,
    keep: IntArray,
    options: LabelingOptions,
) -> ContinuityLinks:
    """Track pairs of :func:`~crowdmocap.labeling.continuity.continuation_pairs`.

    A fragment of one track continuing a fragment of another joins them even where
    the two tracks overlap (a ghost of one lingering while the other starts), which
    the centre comparison of an overlapping link would refuse.
    """
    kept = np.zeros(max(tracks.n_groups, 1), dtype=bool)
    kept[keep] = True
    frags = np.flatnonzero((group >= 0) & kept[np.maximum(group, 0)])
    previous, distance = continuation_pairs(
        capture,
        frags,
        max_gap_s=options.name_continuity_gap_s,
        max_distance_m=options.name_continuity_distance_m,
    )
    has = np.flatnonzero(previous >= 0)
    before = group[frags[previous[has]]]
    after = group[frags[has]]
    ok = (
        (before != after)
        & (tracks.start[after] > tracks.start[before])
        & (tracks.stop[after] > tracks.stop[before])
    )
    before, after, distance = before[ok], after[ok], distance[has][ok]
    # One pair per track pair: the closest.
    order = np.lexsort((distance, after, before))
    before, after, distance = before[order], after[order], distance[order]
    first = np.ones(before.size, dtype=bool)
    first[1:] = (before[1:] != before[:-1]) | (after[1:] != after[:-1])
    return ContinuityLinks(before[first], after[first], distance[first])


@dataclass(frozen=True)
class Linking:
    """Tracks linked into chains.

    Parameters
    ----------
    chain
        ``(n_tracks,)`` chain of each track.
    n_chains
        Number of chains.
    links
        ``(n_links, 4)`` rows ``(before, after, cost, runner_up)`` (runner-up NaN when
        there was no alternative).
    candidates
        Every candidate scored.
    no_link_cost
        Cost of leaving an end unlinked used by the assignment.
    """

    chain: IntArray
    n_chains: int
    links: FloatArray
    candidates: LinkCandidates
    no_link_cost: float


#: Largest share of an overlapping link's common frames that may show more markers
#: than one body wears.
MAX_CROWDED_OVERLAP = 0.25

#: Longest time (s) between where a walker was last seen (a track's extension) and a
#: link's start over which the link is scored from there.
EXTENDED_GAP_S = 0.5


#: Gates widened by this factor for the crossed links that undo two walkers passing
#: each other while hidden (see :func:`_keep_single_file_order`).
ORDER_WIDE_GATE = 2.0

#: Share of ``link_no_link_cost_m`` that a track riding on another (see
#: :func:`riding_tracks`) costs to leave unlinked.
NO_LINK_FLOOR = 0.3

#: Occupied gaps: a link across a gap of at least ``OCCUPIED_MIN_GAP_S`` is sampled on
#: ``OCCUPIED_SAMPLES`` frames; where another track is seen within
#: ``OCCUPIED_DISTANCE_M`` along the lane and ``OCCUPIED_LATERAL_M`` across it of the
#: hidden walker's bridged place on at least ``OCCUPIED_SHARE`` of them, the link is
#: occupied (see :func:`occupied_gaps`).
OCCUPIED_MIN_GAP_S = 0.5
OCCUPIED_SAMPLES = 8
OCCUPIED_DISTANCE_M = 0.1
OCCUPIED_LATERAL_M = 0.4
OCCUPIED_SHARE = 0.5
#: Candidates checked at once (the temporaries hold samples x tracks alive).
OCCUPIED_CHUNK = 4096


def _another_track_near(
    tracks: GroupTracks,
    alive: IntArray,
    at: IntArray,
    s: FloatArray,
    d: FloatArray,
    exclude: tuple[IntArray, ...],
) -> NDArray[np.bool_]:
    """Whether another track is seen near ``(s, d)`` on frame ``at``.

    ``(rows, samples)``: a track other than ``exclude`` (one per row) within
    ``OCCUPIED_DISTANCE_M`` along the lane and ``OCCUPIED_LATERAL_M`` across.
    """
    ids = alive[at]  # (rows, samples, tracks alive)
    seen = ids >= 0
    for g in exclude:
        seen &= ids != g[:, None, None]
    safe = np.maximum(ids, 0)
    row = np.where(seen, tracks.offset[safe] + at[..., None] - tracks.start[safe], 0)
    along = np.abs(circular_difference(tracks.s[row], s[..., None], tracks.period))
    across = np.abs(tracks.d[row] - d[..., None])
    near = seen & (along < OCCUPIED_DISTANCE_M) & (across < OCCUPIED_LATERAL_M)
    return np.asarray(near.any(axis=2), dtype=bool)


def riding_tracks(tracks: GroupTracks, alive: IntArray, keep: IntArray) -> NDArray[np.bool_]:
    """True for the tracks ``keep`` seen on top of another track most of their life.

    Sampled on ``OCCUPIED_SAMPLES`` frames of each track, with the thresholds of
    :func:`occupied_gaps`. Such a track says nothing another does not (a ghost
    riding on a walker, a piece of a body grouped apart): leaving its ends unlinked
    costs ``NO_LINK_FLOOR`` of the no-link cost. Otherwise the matching bends other
    links to link it (a project trial with short fragments: a ghost riding on a walker
    for 0.3 s was linked to that walker's next piece, and the walker's own chain was
    continued by its neighbour's).
    """
    out = np.zeros(keep.size, dtype=bool)
    u = (np.arange(OCCUPIED_SAMPLES) + 0.5) / OCCUPIED_SAMPLES
    for c0 in range(0, keep.size, OCCUPIED_CHUNK):
        g = keep[c0 : c0 + OCCUPIED_CHUNK]
        first, last = tracks.start[g], tracks.stop[g] - 1
        at = np.rint(first[:, None] + u * (last - first)[:, None]).astype(np.int64)
        own = tracks.offset[g][:, None] + at - first[:, None]
        near = _another_track_near(tracks, alive, at, tracks.s[own], tracks.d[own], (g,))
        out[c0 : c0 + g.size] = near.mean(axis=1) >= OCCUPIED_SHARE
    return out


def occupied_gaps(
    tracks: GroupTracks,
    alive: IntArray,
    flow: FlowField,
    frame_rate: float,
    before: IntArray,
    after: IntArray,
    end_a: IntArray,
    start_b: IntArray,
    s_end: FloatArray,
    s_start: FloatArray,
) -> IntArray:
    """1 for links whose hidden walker would stand where another track is seen.

    A link ``before -> after`` says the walker was hidden from ``end_a`` to
    ``start_b``. Its place in the gap is bridged as the participant tracks are: along
    the crowd's flow from both ends, blended linearly (``d`` linear). Where another
    track (``alive``, see :func:`~crowdmocap.labeling.tracks.alive_table`) is seen
    there for most of the gap, that track is the walker (or the place is taken): the
    link jumps over a piece of its own walker, which another link then takes, and two
    chains share one body (an independent real oval: a walker's early groups
    alternated between two chains, and its neighbour's chain was left over). Walkers
    abreast (a lane wide enough to pass) are told apart across the lane.

    Returns
    -------
    IntArray
        ``(n,)`` 1 where the gap is occupied, else 0.
    """
    out = np.zeros(before.size, dtype=np.int64)
    gap = start_b - end_a - 1
    rows = np.flatnonzero(gap >= round(OCCUPIED_MIN_GAP_S * frame_rate))
    period = tracks.period
    u = (np.arange(OCCUPIED_SAMPLES) + 0.5) / OCCUPIED_SAMPLES
    for c0 in range(0, rows.size, OCCUPIED_CHUNK):
        r = rows[c0 : c0 + OCCUPIED_CHUNK]
        ea, sb = end_a[r].astype(np.float64), start_b[r].astype(np.float64)
        frames = ea[:, None] + u[None, :] * (sb - ea)[:, None]
        times = frames / frame_rate
        fwd = np.empty_like(frames)
        bwd = np.empty_like(frames)
        s_now, t_now = s_end[r], ea / frame_rate
        for j in range(OCCUPIED_SAMPLES):  # one flow integration over the gap
            s_now, t_now = flow.advect(s_now, t_now, times[:, j]), times[:, j]
            fwd[:, j] = s_now
        s_now, t_now = s_start[r], sb / frame_rate
        for j in range(OCCUPIED_SAMPLES - 1, -1, -1):
            s_now, t_now = flow.advect(s_now, t_now, times[:, j]), times[:, j]
            bwd[:, j] = s_now
        place = fwd + u * circular_difference(bwd, fwd, period)
        ga, gb = before[r], after[r]
        d_end = tracks.d[tracks.offset[ga] + end_a[r] - tracks.start[ga]]
        d_start = tracks.d[tracks.offset[gb] + start_b[r] - tracks.start[gb]]
        lateral = d_end[:, None] + u * (d_start - d_end)[:, None]
        at = np.clip(np.rint(frames).astype(np.int64), 0, alive.shape[0] - 1)
        near = _another_track_near(tracks, alive, at, place, lateral, (ga, gb))
        out[r] = near.mean(axis=1) >= OCCUPIED_SHARE
    return out


def gate_weight(gap_s: FloatArray, options: LabelingOptions) -> FloatArray:
    """Weight of a link's mismatch: the zero-gap gate over the gate of its gap.

    ``link_gate_m / (link_gate_m + link_gate_growth_m_per_s * gap)``, 1 for gaps of 0
    or less (overlapping groups). The gate grows with the gap because a hidden walker
    drifts from any prediction; measured in gates, a mismatch over a long gap is not
    worth more than the same share of the gate over a short one. In metres alone, two
    neighbours hidden together traded a link of 1 cm over an overlap for two of 3.2 s
    and 0.9 s, and exchanged identities (a 20-person real-oval replay, 20_2 from 0 s,
    seed 17: the two links 0.010 + 0.415 m against 0.085 + 0.218 m).
    """
    zero = options.link_gate_m
    return np.asarray(
        zero / (zero + options.link_gate_growth_m_per_s * np.maximum(gap_s, 0.0)),
        dtype=np.float64,
    )


def _candidate_pairs(
    tracks: GroupTracks, keep: IntArray, frame_rate: float, options: LabelingOptions
) -> tuple[IntArray, IntArray]:
    start = tracks.start[keep]
    stop = tracks.stop[keep]
    order = np.argsort(start, kind="stable")
    sorted_start = start[order]
    lo = np.searchsorted(sorted_start, stop - round(options.link_overlap_s * frame_rate))
    # The paper bridges gaps under link_max_gap_s only; the flow predictors go further.
    longest = (
        options.link_max_gap_s if options.link_predictor == "linear" else options.link_search_gap_s
    )
    hi = np.searchsorted(sorted_start, stop + round(longest * frame_rate), side="right")
    n = np.maximum(hi - lo, 0)
    a = np.repeat(np.arange(keep.size), n)
    pos = np.repeat(lo - np.concatenate(([0], np.cumsum(n)[:-1])), n) + np.arange(int(n.sum()))
    b = order[pos]
    ok = (b != a) & (start[b] > start[a]) & (stop[b] > stop[a])
    return keep[a[ok]], keep[b[ok]]


def _seen_frames(tracks: GroupTracks, keep: IntArray) -> NDArray[np.bool_]:
    """True on the frames (up to the last track's end) where a track of ``keep`` is seen."""
    n_frames = int(tracks.stop[keep].max())
    cover = np.zeros(n_frames + 1, dtype=np.int64)
    np.add.at(cover, tracks.start[keep], 1)
    np.add.at(cover, tracks.stop[keep], -1)
    return np.asarray(np.cumsum(cover)[:n_frames] > 0)


def _spans_common_gap(
    tracks: GroupTracks, keep: IntArray, end_a: IntArray, start_b: IntArray, min_frames: int
) -> NDArray[np.bool_]:
    """True for gaps ``(end_a, start_b)`` holding ``min_frames`` frames where no track is seen.

    Counted over the whole gap (a gap of one walker is rarely empty of others for a
    second; everyone hidden at once is).
    """
    if keep.size == 0 or end_a.size == 0:
        return np.zeros(end_a.size, dtype=bool)
    seen = _seen_frames(tracks, keep)
    n_frames = seen.size
    empty = np.concatenate(([0], np.cumsum(~seen)))
    lo = np.clip(end_a + 1, 0, n_frames)
    hi = np.clip(start_b, 0, n_frames)
    return np.asarray((empty[np.maximum(hi, lo)] - empty[lo]) >= min_frames)


def _seen_elsewhere(
    tracks: GroupTracks, extensions: TrackExtensions, a: IntArray, b: IntArray, distance: float
) -> NDArray[np.bool_]:
    """Pairs whose ``a`` walker, seen through short pieces when ``b`` starts, is elsewhere.

    The pieces that extend ``a`` (:mod:`crowdmocap.labeling.extensions`) are its walker's
    markers: where they last until ``b`` has started, ``a``'s walker was still seen
    while ``b`` began, and ``b`` is that walker only if it begins where the walker then
    was (read on the line from ``a``'s end to the pieces' last place), within
    ``distance`` along the lane. A walker seen behind while someone starts ahead is two
    people: at a trial's start, the group of a walker whose track goes on through one
    shoulder was linked to the walker ahead, who appeared 0.5 m farther on.
    """
    end_a = tracks.stop[a] - 1
    start_b = tracks.start[b]
    last = extensions.last[a]
    during = (last > end_a) & (last >= start_b) & (start_b > end_a)
    if not during.any():
        return during
    period = tracks.period
    i = np.flatnonzero(during)
    s_end = tracks.s_at(a[i], end_a[i])
    u = (start_b[i] - end_a[i]) / (last[i] - end_a[i])
    s_then = s_end + u * circular_difference(extensions.s[a[i]], s_end, period)
    apart = np.abs(circular_difference(tracks.s_at(b[i], start_b[i]), s_then, period))
    out = np.zeros(a.size, dtype=bool)
    out[i] = apart > distance
    return out


def score_candidates(
    tracks: GroupTracks,
    keep: IntArray,
    flow: FlowField,
    frame_rate: float,
    options: LabelingOptions,
    *,
    gate_scale: float = 1.0,
    continuity: ContinuityLinks | None = None,
    extensions: TrackExtensions | None = None,
    alive: IntArray | None = None,
    pairs: tuple[IntArray, IntArray] | None = None,
    head_z: FloatArray | None = None,
    level: FloatArray | None = None,
) -> LinkCandidates:
    """Score every plausible link between the tracks ``keep``.

    A pair in ``continuity`` costs at most its marker's resume distance. With
    ``extensions``, a gap is scored from where the walker was last seen (see
    :mod:`crowdmocap.labeling.extensions`) when that is at most
    :data:`EXTENDED_GAP_S` before the link's start: over a short time the predictions
    hold, and a link that would need the walker to run is out of the gate. (From
    further, in stop-and-go, a prediction from the short piece is no better than one
    from the track's end.) ``alive``: :func:`~crowdmocap.labeling.tracks.alive_table`
    of ``keep`` when already built. ``pairs``: score only these ``(before, after)``
    track pairs (those in the gates are returned). ``head_z``: head height of every
    group (:func:`~crowdmocap.labeling.stature.group_head_heights`); a link between two
    heads of different heights costs extra (``link_height_weight_m_per_m``). ``level``:
    main level of every group (:func:`~crowdmocap.labeling.stature.group_levels`,
    needs ``head_z``); a link between two groups at different levels costs extra
    (``link_level_weight_m_per_m``, see :func:`~crowdmocap.labeling.stature.level_penalty`).
    A gated link's mismatch is weighed by :func:`gate_weight` (``link_cost_in_gates``)
    and its gap costs ``link_gap_cost_m`` times ``-log`` of that weight; the gates
    themselves are applied to the mismatch in metres.
    """
    a, b = _candidate_pairs(tracks, keep, frame_rate, options) if pairs is None else pairs
    period = tracks.period
    end_a = tracks.stop[a] - 1
    start_b = tracks.start[b]
    extended = np.zeros(a.size, dtype=bool)
    if extensions is not None:
        last = extensions.last[a]
        extended = (
            (last > end_a) & (last < start_b) & (start_b - last <= EXTENDED_GAP_S * frame_rate)
        )
        end_a = np.where(extended, last, end_a)
    gap_frames = start_b - end_a - 1
    gap_s = gap_frames / frame_rate
    s_end = tracks.s_at(a, end_a)
    if extensions is not None:
        s_end = np.where(extended, extensions.s[a], s_end)
    s_start = tracks.s_at(b, start_b)
    # Quick gate before predicting: walkers move at most ~2 m/s.
    rough = np.abs(circular_difference(s_start, s_end, period))
    gate = gate_scale * (options.link_gate_m + options.link_gate_growth_m_per_s * np.abs(gap_s))
    plausible = rough <= gate + 2.0 * np.maximum(gap_s, 0)
    if extensions is not None:
        plausible &= ~_seen_elsewhere(tracks, extensions, a, b, options.group_max_distance_m)
    # A gap over which nobody is seen for a while is bridged by link_across_common_gaps
    # (the crowd's flow is unknown there; order and own speeds tell more).
    plausible &= ~_spans_common_gap(tracks, keep, end_a, start_b, round(frame_rate))
    a, b, end_a, start_b = a[plausible], b[plausible], end_a[plausible], start_b[plausible]
    gap_s, s_end, s_start = gap_s[plausible], s_end[plausible], s_start[plausible]
    gap_frames, gate = gap_frames[plausible], gate[plausible]
    cost = np.full(a.size, np.inf)
    gapped = gap_frames >= 0
    ig = np.flatnonzero(gapped)
    t_end = end_a[ig] / frame_rate
    t_start = start_b[ig] / frame_rate

    def mismatch(forward: FloatArray, backward: FloatArray) -> FloatArray:
        return 0.5 * (
            np.abs(circular_difference(forward, s_start[ig], period))
            + np.abs(circular_difference(backward, s_end[ig], period))
        )

    if options.link_predictor != "linear":
        cost[ig] = mismatch(
            flow.advect(s_end[ig], t_end, t_start), flow.advect(s_start[ig], t_start, t_end)
        )
    if options.link_predictor != "flow":
        # The group's own velocity at its end and at the other's start (the paper).
        va = tracks.end_velocity(a[ig], frame_rate, at_end=True)
        vb = tracks.end_velocity(b[ig], frame_rate, at_end=False)
        va = np.where(np.isfinite(va), va, np.nan_to_num(vb))
        vb = np.where(np.isfinite(vb), vb, np.nan_to_num(va))
        own = mismatch(s_end[ig] + va * (t_start - t_end), s_start[ig] - vb * (t_start - t_end))
        # "either": walkers hidden together at the front of a jam stand while the flow
        # around them moves; whichever prediction fits the link better counts.
        cost[ig] = np.fmin(cost[ig], own)
    # Overlapping candidates: compare the centres while both are seen.
    for k in np.flatnonzero(~gapped).tolist():
        ga, gb = int(a[k]), int(b[k])
        f0, f1 = int(start_b[k]), int(end_a[k]) + 1
        ra = tracks.offset[ga] + np.arange(f0, f1) - tracks.start[ga]
        rb = tracks.offset[gb] + np.arange(f0, f1) - tracks.start[gb]
        # More markers at once than a body has on most of the overlap: two people (on
        # a few frames only: a ghost moving with one of the two).
        crowded = tracks.count[ra] + tracks.count[rb] > options.max_markers
        if crowded.mean() > MAX_CROWDED_OVERLAP:
            continue
        diff = np.abs(circular_difference(tracks.s[ra], tracks.s[rb], period))
        if diff.max() < options.group_max_distance_m * gate_scale:
            cost[k] = float(diff.mean())
    if continuity is not None and continuity.before.size:
        # Pairs already scored take the lower cost; the others join the candidates.
        n = tracks.n_groups
        key = a * n + b
        ckey = continuity.before * n + continuity.after
        sorter = np.argsort(key)
        found = np.zeros(ckey.size, dtype=bool)
        if key.size:
            pos = np.minimum(np.searchsorted(key[sorter], ckey), key.size - 1)
            found = key[sorter[pos]] == ckey
            at = sorter[pos[found]]
            cost[at] = np.fmin(cost[at], continuity.distance[found])
        if pairs is not None:
            found[:] = True  # only the pairs asked for
        nb, na = continuity.after[~found], continuity.before[~found]
        a = np.concatenate((a, na))
        b = np.concatenate((b, nb))
        cost = np.concatenate((cost, continuity.distance[~found]))
        end_a = np.concatenate((end_a, tracks.stop[na] - 1))
        start_b = np.concatenate((start_b, tracks.start[nb]))
        gap_s = np.concatenate((gap_s, (tracks.start[nb] - tracks.stop[na]) / frame_rate))
        s_end = np.concatenate((s_end, tracks.s_at(na, tracks.stop[na] - 1)))
        s_start = np.concatenate((s_start, tracks.s_at(nb, tracks.start[nb])))
        gate = np.concatenate((gate, np.full(na.size, np.inf)))
    ok = np.isfinite(cost) & (cost <= gate)
    a, b, cost, gap_s, end_a, start_b, s_end, s_start = (
        x[ok] for x in (a, b, cost, gap_s, end_a, start_b, s_end, s_start)
    )
    # Links taken from the continuity only (no gate) keep their resume distance.
    gated = np.isfinite(gate[ok])
    weight = gate_weight(gap_s, options)
    if options.link_cost_in_gates:
        cost = np.where(gated, cost * weight, cost)
    if options.link_gap_cost_m > 0:
        cost = cost + np.where(gated, options.link_gap_cost_m * -np.log(weight), 0.0)
    if head_z is not None and a.size and options.link_height_weight_m_per_m > 0:
        cost = cost + height_penalty(
            head_z, a, b,
            tolerance_m=options.link_height_tolerance_m,
            weight=options.link_height_weight_m_per_m,
        )  # fmt: skip
    weigh_levels = options.link_level_weight_m_per_m > 0
    if head_z is not None and level is not None and a.size and weigh_levels:
        cost = cost + level_penalty(
            level, head_z, a, b,
            tolerance_m=options.link_level_tolerance_m,
            weight=options.link_level_weight_m_per_m,
        )  # fmt: skip
    # Single file: a link that swaps the walker with a neighbour, or hides it where
    # another track is seen, costs extra.
    if a.size and options.link_order_penalty_m > 0:
        if alive is None:
            alive = alive_table(tracks, keep, int(tracks.stop.max()))
        crossings = order_crossings(tracks, alive, end_a, s_end, start_b, s_start, a, b)
        occupied = occupied_gaps(
            tracks, alive, flow, frame_rate, a, b, end_a, start_b, s_end, s_start
        )
        cost = cost + options.link_order_penalty_m * (crossings + occupied)
    return LinkCandidates(a.astype(np.int64), b.astype(np.int64), cost, gap_s)


def _match(
    n: int, before: IntArray, after: IntArray, cost: FloatArray, no_link: float | FloatArray
) -> NDArray[np.bool_]:
    """Min-cost matching of ends to starts with the option of no link; returns chosen rows.

    ``no_link`` is the cost of leaving a track's end (and, apart, its start) unlinked:
    one value, or one per track.
    """
    m = before.size
    if m == 0:
        return np.zeros(0, dtype=bool)
    eps = 1e-6
    alone = np.broadcast_to(np.asarray(no_link, dtype=np.float64), (n,)) + eps
    rows = np.concatenate((before, np.arange(n), n + np.arange(n), n + after))
    cols = np.concatenate((after, n + np.arange(n), np.arange(n), n + before))
    vals = np.concatenate((cost + eps, alone, alone, np.full(m, eps)))
    graph = coo_matrix((vals, (rows, cols)), shape=(2 * n, 2 * n)).tocsr()
    try:
        row_ind, col_ind = min_weight_full_bipartite_matching(graph)
        match = np.full(2 * n, -1)
        match[row_ind] = col_ind
    except ValueError:
        from scipy.optimize import linear_sum_assignment  # rare; a costly import

        dense = np.full((2 * n, 2 * n), 1e9)
        dense[rows, cols] = vals
        r, c = linear_sum_assignment(dense)
        match = np.full(2 * n, -1)
        match[r] = c
    return match[before] == after


def _place_at(
    tracks: GroupTracks,
    g: IntArray,
    frame: IntArray,
    flow: FlowField | None,
    frame_rate: float,
    reach: int,
) -> FloatArray:
    """Centre of tracks ``g`` at ``frame``: measured, or followed along the flow.

    Outside a track's span, its first or last centre is carried along the crowd's flow
    to ``frame`` when that is at most ``reach`` frames away (NaN farther, or without
    ``flow``).
    """
    s = tracks.s_at(g, frame)
    first, last = tracks.start[g], tracks.stop[g] - 1
    near = np.where(frame < first, first - frame, np.maximum(frame - last, 0))
    outside = near > 0
    if not outside.any():
        return s
    out = np.where(outside & (near > reach), np.nan, s)
    carry = np.flatnonzero(outside & (near <= reach))
    if carry.size and flow is not None:
        from_frame = np.where(frame[carry] < first[carry], first[carry], last[carry])
        out[carry] = flow.advect(s[carry], from_frame / frame_rate, frame[carry] / frame_rate)
    elif carry.size:
        out[carry] = np.nan
    return out


def _keep_single_file_order(
    tracks: GroupTracks,
    cand: LinkCandidates,
    chosen: NDArray[np.bool_],
    penalty: float,
    *,
    flow: FlowField | None = None,
    frame_rate: float = 120.0,
    carry_s: float = 0.0,
    min_separation_m: float = 0.1,
    reach_m: float = 1.5,
    max_rounds: int = 5,
    wider: Callable[[IntArray, IntArray], LinkCandidates] | None = None,
) -> tuple[NDArray[np.bool_], LinkCandidates]:
    """Undo pairs of links that swap two neighbours in single file.

    Two chosen links ``a1 -> b1`` and ``a2 -> b2`` whose gaps overlap in time, where
    ``a1`` is ahead of ``a2`` when both were last seen together and ``b1`` behind
    ``b2`` when both are first seen together (by ``min_separation_m`` at least, within
    ``reach_m``), make the two walkers pass each other while hidden. The crossed pair
    ``a1 -> b2``, ``a2 -> b1`` replaces them when both are candidates and together
    cost at most ``penalty`` more (walkers in single file rarely pass; each link is
    scored alone, so the matching cannot see this). With ``flow``, two tracks not seen
    together are compared where the later starts (the earlier ends) with the other's
    centre carried along the flow for up to ``carry_s`` seconds. With ``wider`` (scoring
    the given ``(before, after)`` pairs with wider gates), a crossed pair that is no
    candidate is scored so: a walker who stops and starts again while hidden lands
    outside the gates of its own link, while the crossed links need the two to pass
    each other.

    Returns
    -------
    chosen, cand
        The links taken, over ``cand`` with the links taken from ``wider`` appended.
    """
    chosen = chosen.copy()
    n = tracks.n_groups
    reach = round(carry_s * frame_rate)
    row_of = {int(k): i for i, k in enumerate((cand.before * n + cand.after).tolist())}
    period = tracks.period
    for _ in range(max_rounds):
        rows = np.flatnonzero(chosen)
        a, b = cand.before[rows], cand.after[rows]
        end_a, start_b = tracks.stop[a] - 1, tracks.start[b]
        gapped = end_a < start_b
        rows, a, b, end_a, start_b = (x[gapped] for x in (rows, a, b, end_a, start_b))
        i, j = np.nonzero(
            (end_a[:, None] < start_b[None, :]) & (end_a[None, :] < start_b[:, None])
        )
        keep = i < j
        i, j = i[keep], j[keep]
        fa = np.minimum(end_a[i], end_a[j])
        fb = np.maximum(start_b[i], start_b[j])
        rel_a = circular_difference(
            _place_at(tracks, a[i], fa, flow, frame_rate, reach),
            _place_at(tracks, a[j], fa, flow, frame_rate, reach),
            period,
        )
        rel_b = circular_difference(
            _place_at(tracks, b[i], fb, flow, frame_rate, reach),
            _place_at(tracks, b[j], fb, flow, frame_rate, reach),
            period,
        )
        sep_a, sep_b = np.abs(rel_a), np.abs(rel_b)
        swapped = (
            np.isfinite(rel_a)
            & np.isfinite(rel_b)
            & (np.sign(rel_a) != np.sign(rel_b))
            & (sep_a >= min_separation_m)
            & (sep_b >= min_separation_m)
            & (sep_a <= reach_m)
            & (sep_b <= reach_m)
        )
        changed = False
        for x, y in zip(i[swapped].tolist(), j[swapped].tolist(), strict=True):
            rx, ry = int(rows[x]), int(rows[y])
            if not (chosen[rx] and chosen[ry]):
                continue  # one of the two was already undone this round
            kx, ky = int(a[x]) * n + int(b[y]), int(a[y]) * n + int(b[x])
            if (kx not in row_of or ky not in row_of) and wider is not None:
                wide = wider(np.array([a[x], a[y]]), np.array([b[y], b[x]]))
                wide_row = {
                    int(k): i for i, k in enumerate((wide.before * n + wide.after).tolist())
                }
                if kx in wide_row and ky in wide_row:
                    for key in (kx, ky):
                        if key not in row_of:
                            cand = _append(cand, wide, np.array([wide_row[key]]))
                            chosen = np.append(chosen, False)
                            row_of[key] = cand.before.size - 1
            cx, cy = row_of.get(kx), row_of.get(ky)
            if cx is None or cy is None:
                continue
            if cand.cost[cx] + cand.cost[cy] <= cand.cost[rx] + cand.cost[ry] + penalty:
                chosen[[rx, ry]] = False
                chosen[[cx, cy]] = True
                changed = True
        if not changed:
            break
    return chosen, cand


def _append(cand: LinkCandidates, more: LinkCandidates, rows: IntArray) -> LinkCandidates:
    """``cand`` with the rows ``rows`` of ``more`` appended."""
    return LinkCandidates(
        np.concatenate((cand.before, more.before[rows])),
        np.concatenate((cand.after, more.after[rows])),
        np.concatenate((cand.cost, more.cost[rows])),
        np.concatenate((cand.gap_s, more.gap_s[rows])),
    )


def link_groups(
    tracks: GroupTracks,
    keep: IntArray,
    flow: FlowField,
    frame_rate: float,
    options: LabelingOptions,
    *,
    no_link_cost: float | None = None,
    gate_scale: float = 1.0,
    forced: tuple[tuple[int, int], ...] = (),
    forbidden: tuple[tuple[int, int], ...] = (),
    continuity: ContinuityLinks | None = None,
    extensions: TrackExtensions | None = None,
    head_z: FloatArray | None = None,
    level: FloatArray | None = None,
) -> Linking:
    """Link the tracks ``keep`` into chains by a global assignment.

    Parameters
    ----------
    tracks
        Group centre tracks.
    keep
        Indices of the tracks to link (others get chain -1).
    flow
        Crowd velocity field.
    frame_rate
        Frames per second.
    options
        Labeling options.
    no_link_cost
        Cost of leaving an end or a start unlinked (default ``link_no_link_cost_m``).
    gate_scale
        Widen (>1) or narrow the link gates.
    forced, forbidden
        Track pairs that must (must not) end in the same chain.
    continuity
        Track pairs joined by a resuming marker (:func:`continuity_links`).
    extensions
        Where each track's walker was last seen
        (:func:`~crowdmocap.labeling.extensions.track_extensions`).
    head_z
        Head height of every group, NaN unknown
        (:func:`~crowdmocap.labeling.stature.group_head_heights`).
    level
        Main level of every group
        (:func:`~crowdmocap.labeling.stature.group_levels`), used with ``head_z``.

    Returns
    -------
    Linking
        Chains of tracks and the links taken, with their costs and runner-ups.
    """
    cost0 = options.link_no_link_cost_m if no_link_cost is None else no_link_cost
    alive = alive_table(tracks, keep, int(tracks.stop.max())) if keep.size else None
    cand = score_candidates(
        tracks,
        keep,
        flow,
        frame_rate,
        options,
        gate_scale=gate_scale,
        continuity=continuity,
        extensions=extensions,
        alive=alive,
        head_z=head_z,
        level=level,
    )
    n = tracks.n_groups
    # A track riding on another costs less to leave unlinked (see riding_tracks).
    alone = np.full(n, cost0)
    if alive is not None:
        alone[keep] = np.where(riding_tracks(tracks, alive, keep), NO_LINK_FLOOR * cost0, cost0)
    chosen = _match(n, cand.before, cand.after, cand.cost, alone)
    if options.link_order_penalty_m > 0:

        def wider(before: IntArray, after: IntArray) -> LinkCandidates:
            return score_candidates(
                tracks, keep, flow, frame_rate, options,
                gate_scale=gate_scale * ORDER_WIDE_GATE, continuity=continuity,
                extensions=extensions, alive=alive, pairs=(before, after), head_z=head_z,
                level=level,
            )  # fmt: skip

        chosen, cand = _keep_single_file_order(
            tracks, cand, chosen, options.link_order_penalty_m,
            flow=flow, frame_rate=frame_rate, carry_s=options.link_order_carry_s,
            wider=wider,
        )  # fmt: skip
    nxt = np.full(n, -1, dtype=np.int64)
    prv = np.full(n, -1, dtype=np.int64)
    rows = np.flatnonzero(chosen)
    nxt[cand.before[rows]] = cand.after[rows]
    prv[cand.after[rows]] = cand.before[rows]
    chain = np.full(n, -1, dtype=np.int64)
    n_chains = 0
    heads = keep[prv[keep] < 0]
    for h in heads[np.argsort(tracks.start[heads], kind="stable")].tolist():
        g = h
        while g >= 0 and chain[g] < 0:
            chain[g] = n_chains
            g = int(nxt[g])
        n_chains += 1
    # Runner-up of each link: the best candidate sharing its end or its start that
    # would have joined two different chains (another participant).
    other = np.where(chain[cand.before] != chain[cand.after], cand.cost, np.inf)
    best_end = np.full(n, np.inf)
    best_start = np.full(n, np.inf)
    np.minimum.at(best_end, cand.before, other)
    np.minimum.at(best_start, cand.after, other)
    runner = np.minimum(best_end[cand.before[rows]], best_start[cand.after[rows]])
    links = np.column_stack(
        (
            cand.before[rows],
            cand.after[rows],
            cand.cost[rows],
            np.where(np.isfinite(runner), runner, np.nan),
        )
    ).astype(np.float64)
    chain, n_chains = _apply_pairs(chain, n_chains, forced, forbidden, tracks)
    return Linking(chain, n_chains, links.reshape(-1, 4), cand, cost0)


def _apply_pairs(
    chain: IntArray,
    n_chains: int,
    forced: tuple[tuple[int, int], ...],
    forbidden: tuple[tuple[int, int], ...],
    tracks: GroupTracks,
) -> tuple[IntArray, int]:
    """Merge chains of forced pairs; split a chain holding a forbidden pair."""
    chain = chain.copy()
    for a, b in forced:
        ca, cb = chain[a], chain[b]
        if ca >= 0 and cb >= 0 and ca != cb:
            chain[chain == cb] = ca
    for a, b in forbidden:
        if chain[a] >= 0 and chain[a] == chain[b]:
            later = b if tracks.start[b] >= tracks.start[a] else a
            members = np.flatnonzero(chain == chain[a])
            move = members[tracks.start[members] >= tracks.start[later]]
            chain[move] = chain.max() + 1
    used = np.unique(chain[chain >= 0])
    remap = np.full(int(chain.max()) + 2 if chain.size else 1, -1, dtype=np.int64)
    remap[used] = np.arange(used.size)
    chain = np.where(chain >= 0, remap[np.maximum(chain, 0)], -1)
    return chain, int(used.size)


def estimate_participant_count(
    positions: FloatArray,
    period: float,
    *,
    merge_distance_m: float = 0.2,
) -> tuple[int, dict[str, object]]:
    """Estimate the number of participants from the chains alive at each frame.

    Parameters
    ----------
    positions
        ``(n_frames, n_chains)`` centre of each chain along the lane, NaN outside the
        chain's life (its first to last frame, the gaps it bridges included).
    period
        Lane length.
    merge_distance_m
        Chains closer than this along the lane on a frame count as one walker (two
        pieces of one participant that were not linked).

    Returns
    -------
    count, info
        The count held on the most frames, and how it was found. Missed links do not
        inflate it (the pieces of one walker are never alive together, or are close).
    """
    n_frames = positions.shape[0]
    if positions.size == 0 or n_frames == 0:
        return 0, {"method": "no track found"}
    wrapped = np.sort(np.mod(positions, period), axis=1)  # NaN sorted last
    alive = np.isfinite(wrapped).sum(axis=1)
    gaps = np.diff(wrapped, axis=1)
    close = np.nan_to_num(gaps, nan=np.inf) < merge_distance_m
    # Across s = 0: last alive value to the first one.
    idx_last = np.maximum(alive - 1, 0)
    last = wrapped[np.arange(n_frames), idx_last]
    around = (wrapped[:, 0] + period - last) < merge_distance_m
    distinct = alive - close.sum(axis=1) - (around & (alive > 1))
    distinct = np.maximum(distinct, np.minimum(alive, 1))
    # Frames where nobody is seen (a common gap, the ends of the trial) say nothing.
    counted = distinct[distinct > 0]
    if counted.size == 0:
        return 0, {"method": "no track found"}
    values, counts = np.unique(counted, return_counts=True)
    estimate = int(values[np.argmax(counts)])
    share = {int(v): round(float(c) / n_frames, 4) for v, c in zip(values, counts, strict=True)}
    info: dict[str, object] = {
        "method": (
            "most frequent number of distinct linked tracks alive at one frame, over the "
            "frames where someone is seen "
            f"(tracks closer than {merge_distance_m} m along the lane count once)"
        ),
        "share_of_frames_by_count": share,
        "frames_without_anyone": int(n_frames - counted.size),
        "max_alive": int(distinct.max()),
    }
    return estimate, info


def _chain_spans(tracks: GroupTracks, linking: Linking) -> tuple[IntArray, IntArray]:
    """First and last (exclusive) frame of every chain."""
    n = linking.n_chains
    first = np.full(n, np.iinfo(np.int64).max, dtype=np.int64)
    last = np.full(n, -1, dtype=np.int64)
    member = np.flatnonzero(linking.chain >= 0)
    np.minimum.at(first, linking.chain[member], tracks.start[member])
    np.maximum.at(last, linking.chain[member], tracks.stop[member])
    return first, last


def link_across_common_gaps(
    tracks: GroupTracks,
    keep: IntArray,
    linking: Linking,
    frame_rate: float,
    *,
    min_gap_s: float = 1.0,
    window_s: float = 1.5,
    multi: NDArray[np.bool_] | None = None,
) -> tuple[Linking, list[tuple[int, int, float, float]]]:
    """Link the chains on both sides of a gap where nobody is seen.

    When no tracked group is seen for ``min_gap_s`` or more, the chains that end
    within ``window_s`` before the gap and those that start within ``window_s`` after
    it are matched one to one. Walkers in single file keep their order along the lane:
    the k-th chain after the gap (in order along the lane) continues the k-th before
    it, up to a rotation, chosen where the positions predicted with each chain's own
    speed fit best. With unequal numbers on both sides, the pairs come from a min-cost
    assignment instead.

    Parameters
    ----------
    tracks
        Group centre tracks.
    keep
        The tracks linked.
    linking
        Chains found by :func:`link_groups`.
    frame_rate
        Frames per second.
    min_gap_s, window_s
        Shortest common gap handled; how close to it a chain must end (start).
    multi
        ``(n_groups,)`` True for groups showing several markers at once; chains
        without any (lone markers: ghosts) are left out.

    Returns
    -------
    linking, bridged
        Updated chains and ``(group before, group after, gap in s, mismatch in m)``
        of each link made (the last group before the gap, the first after it).
    """
    if keep.size == 0 or linking.n_chains < 2:
        return linking, []
    period = tracks.period
    seen = _seen_frames(tracks, keep)
    frames = np.flatnonzero(seen)
    if frames.size < 2:
        return linking, []
    jumps = np.flatnonzero(np.diff(frames) - 1 >= round(min_gap_s * frame_rate))
    if jumps.size == 0:
        return linking, []
    first, last = _chain_spans(tracks, linking)
    eligible = np.ones(linking.n_chains, dtype=bool)
    if multi is not None:
        eligible[:] = False
        member = np.flatnonzero((linking.chain >= 0) & multi)
        eligible[linking.chain[member]] = True
    window = round(window_s * frame_rate)
    chain = linking.chain.copy()
    bridged: list[tuple[int, int, float, float]] = []
    for j in jumps.tolist():
        a, b = int(frames[j]) + 1, int(frames[j + 1])  # gap frames a..b-1
        ends = np.flatnonzero(eligible & (last <= a) & (last >= a - window))
        starts = np.flatnonzero(eligible & (first >= b) & (first <= b + window))
        if ends.size == 0 or starts.size == 0:
            continue
        s_end = np.empty(ends.size)
        v_end = np.empty(ends.size)
        end_group: list[int] = []
        start_group: list[int] = []
        for i, c in enumerate(ends.tolist()):
            gs = np.flatnonzero(chain == c)
            g = int(gs[np.argmax(tracks.stop[gs])])
            end_group.append(g)
            s_end[i] = float(tracks.s_at(np.array([g]), np.array([tracks.stop[g] - 1]))[0])
            v = tracks.end_velocity(np.array([g]), frame_rate, at_end=True)
            v_end[i] = float(v[0]) if np.isfinite(v[0]) else np.nan
        s_start = np.empty(starts.size)
        for i, c in enumerate(starts.tolist()):
            gs = np.flatnonzero(chain == c)
            g = int(gs[np.argmin(tracks.start[gs])])
            start_group.append(g)
            s_start[i] = float(tracks.s_at(np.array([g]), np.array([tracks.start[g]]))[0])
        speed = float(np.nanmedian(v_end)) if np.isfinite(v_end).any() else 0.0
        v_end = np.where(np.isfinite(v_end), v_end, speed)
        t_gap = (first[starts][None, :] - last[ends][:, None] + 1) / frame_rate
        predicted = s_end[:, None] + v_end[:, None] * t_gap
        cost = np.abs(circular_difference(predicted, s_start[None, :], period))
        if ends.size == starts.size:
            k = ends.size
            oe = np.argsort(np.mod(s_end, period), kind="stable")
            os_ = np.argsort(np.mod(s_start, period), kind="stable")
            totals = [float(cost[oe, os_[np.roll(np.arange(k), -r)]].sum()) for r in range(k)]
            r = int(np.argmin(totals))
            rows, cols = oe, os_[np.roll(np.arange(k), -r)]
        else:
            from scipy.optimize import linear_sum_assignment  # rare; a costly import

            rows, cols = linear_sum_assignment(cost)
        for i, jj in zip(rows.tolist(), cols.tolist(), strict=True):
            ce, cs = int(ends[i]), int(starts[jj])
            ge, gs = end_group[i], start_group[jj]
            chain[chain == cs] = ce
            bridged.append((ge, gs, float((b - a) / frame_rate), float(cost[i, jj])))
            # Merged chains: their spans change for later gaps.
            first[ce] = min(first[ce], first[cs])
            last[ce] = max(last[ce], last[cs])
            eligible[cs] = False
    if not bridged:
        return linking, []
    used = np.unique(chain[chain >= 0])
    remap = np.full(linking.n_chains + 1, -1, dtype=np.int64)
    remap[used] = np.arange(used.size)
    chain = np.where(chain >= 0, remap[np.maximum(chain, 0)], -1)
    merged = Linking(
        chain, int(used.size), linking.links, linking.candidates, linking.no_link_cost
    )
    return merged, bridged
