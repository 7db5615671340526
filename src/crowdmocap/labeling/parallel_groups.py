"""Join the groups that show two parts of one body at the same time.

The grouping reads distances along the lane (the paper's rule) or along each marker's
walking direction. A torso turned from both (a walker shuffling sideways in a jam, or
turning while nearly still) puts its two shoulders farther apart along the lane than
the paper's 0.13 m, and the body splits into two groups seen side by side: say its left
shoulder and head in one, its right-shoulder markers in the other. Downstream, the two
parallel tracks compete for one walker's links, and the spare one steals a neighbour's.

Two groups seen together are parts of one body when, on the frames where both are seen,
their centres are close along the lane (median under ``parallel_max_median_ds_m``),
never farther apart than a body (horizontally, ``parallel_max_distance_m``), their
lowest markers are at one shoulder level (median difference under
``parallel_max_height_difference_m``), and they show more markers together than a body
carries (``max_markers``) on ``parallel_max_crowded_share`` of their common frames at
most (a ghost or a doubled point beside the body). Neighbours in single file walk one
behind the other: their centres are a spacing apart along the lane (0.4 m or more), their
shoulders at different heights, and together they soon show more than four markers.
Candidate pairs come from the fragment pairs the grouping found (seen close on some
frame), never from all pairs of groups.

Two walkers abreast in a jam can pass all of that: a lone shoulder of one beside the
head and shoulder of the other, their shoulders at one level and 0.26 m apart along
the lane. Their head then tells: a head stands above the middle of its shoulders, but
here it stands beside one of them. Where the two groups together show a head (a marker
:data:`HEAD_ABOVE_M` or more above the others) and two shoulder-level markers
:data:`SHOULDER_SPAN_M` or more apart, not all three from one group, on
:data:`MIN_HEAD_FRAMES` frames or more, the head's median horizontal distance from the
midpoint of those two must be ``parallel_max_head_offset_m`` at most.

Only two groups with ``parallel_min_pairs`` pairs of fragments or more, one from each,
seen close together start a join: two parts of a turned body show three markers or
more between them, two lone markers side by side one pair (on lane-facing oval replays
11 of 14 wrong joins, on walk-facing ones 1 of 67 right joins).

Joins are made in order of increasing median distance with complete linkage: two
joined sets of groups may hold no pair of groups that is seen together for
``parallel_min_overlap_s`` or more without fitting one body itself. A short shoulder of
one walker between two abreast neighbours fits a body with each of them; without the
rule it chained the two into one group (24_1 from 0 s, seed 12: three walkers' markers
in one group for 10 s).
"""

from __future__ import annotations

import numpy as np

from crowdmocap.labeling._tables import FloatArray, IntArray, SampleTable, circular_difference
from crowdmocap.labeling.grouping import FragmentPairs
from crowdmocap.labeling.options import LabelingOptions
from crowdmocap.labeling.tracks import GroupTracks

__all__ = ["join_parallel_groups"]

#: Two shoulder-level markers this far apart (m) or more are the two sides of a body
#: (L and R, or L and N); R and N are 6-8 cm apart.
SHOULDER_SPAN_M = 0.2
#: Frames showing a head and both sides needed before the head is read.
MIN_HEAD_FRAMES = 3
#: A marker this far (m) above every other of a frame is a head (it stands 0.2-0.35 m
#: above the shoulders).
HEAD_ABOVE_M = 0.12


def _overlap_rows(tracks: GroupTracks, a: int, b: int) -> tuple[IntArray, IntArray]:
    """Rows of groups ``a`` and ``b`` on their common frames where both are seen."""
    lo = max(int(tracks.start[a]), int(tracks.start[b]))
    hi = min(int(tracks.stop[a]), int(tracks.stop[b]))
    if hi <= lo:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty
    frames = np.arange(lo, hi)
    ra = tracks.offset[a] + frames - tracks.start[a]
    rb = tracks.offset[b] + frames - tracks.start[b]
    both = (tracks.count[ra] > 0) & (tracks.count[rb] > 0)
    return ra[both], rb[both]


def _lowest_marker(
    table: SampleTable, group: IntArray, tracks: GroupTracks, chunk_samples: int = 1 << 18
) -> FloatArray:
    """Height of the lowest marker of each group on each frame (rows as ``tracks``)."""
    low = np.full(int(tracks.offset[-1]), np.inf)
    for c0 in range(0, table.fragment.size, chunk_samples):
        g = group[table.fragment[c0 : c0 + chunk_samples]]
        local = np.flatnonzero(g >= 0)
        g = g[local]
        rows = local + c0
        np.minimum.at(low, tracks.offset[g] + table.frame[rows] - tracks.start[g], table.z[rows])
    return low


def _pair_fits(
    tracks: GroupTracks,
    low: FloatArray,
    a: int,
    b: int,
    options: LabelingOptions,
    min_frames: int,
) -> float:
    """Median distance along the lane of two groups that fit one body, else inf."""
    ra, rb = _overlap_rows(tracks, a, b)
    if ra.size < min_frames:
        return np.inf
    if not np.median(np.abs(low[ra] - low[rb])) < options.parallel_max_height_difference_m:
        return np.inf
    along = np.abs(circular_difference(tracks.s[ra], tracks.s[rb], tracks.period))
    median = float(np.median(along))
    if not median < options.parallel_max_median_ds_m:
        return np.inf
    across = tracks.d[ra] - tracks.d[rb]
    if not np.hypot(along, across).max() < options.parallel_max_distance_m:
        return np.inf
    return median


def _group_rows(table: SampleTable, group: IntArray, groups: IntArray) -> dict[int, IntArray]:
    """Sample rows of each of a few ``groups`` (one pass over the samples)."""
    g = group[table.fragment]
    rows = np.flatnonzero(np.isin(g, groups))
    rows = rows[np.argsort(g[rows], kind="stable")]
    bounds = np.searchsorted(g[rows], np.concatenate((groups, groups + 1)))
    lo, hi = bounds[: groups.size], bounds[groups.size :]
    pieces = zip(groups.tolist(), lo.tolist(), hi.tolist(), strict=True)
    return {int(k): rows[a:b] for k, a, b in pieces}


def head_offset(
    table: SampleTable, rows_a: IntArray, rows_b: IntArray, head_above: float
) -> float:
    """Median distance of a head from the middle of the shoulders, two groups together.

    On the frames both groups show: where the highest marker stands ``head_above``
    or more over the next (a head) and the two farthest apart of the others are
    :data:`SHOULDER_SPAN_M` or more apart horizontally (both sides of a body), not all
    three from one group, the horizontal distance of the head from their midpoint.
    NaN on fewer than :data:`MIN_HEAD_FRAMES` such frames.
    """
    common = np.intersect1d(table.frame[rows_a], table.frame[rows_b])
    if common.size < MIN_HEAD_FRAMES:
        return np.nan
    rows = np.concatenate((rows_a, rows_b))
    side = np.concatenate((np.zeros(rows_a.size, np.int8), np.ones(rows_b.size, np.int8)))
    keep = np.isin(table.frame[rows], common)
    rows, side = rows[keep], side[keep]
    frames = table.frame[rows]
    order = np.lexsort((-table.z[rows], frames))  # by frame, highest first
    rows, side, frames = rows[order], side[order], frames[order]
    _, start, counts = np.unique(frames, return_index=True, return_counts=True)
    n, k = counts.size, int(counts.max())
    if k < 3:
        return np.nan
    at = (np.repeat(np.arange(n), counts), np.arange(rows.size) - np.repeat(start, counts))
    s, d, z = (np.full((n, k), np.nan) for _ in range(3))
    part = np.full((n, k), -1, dtype=np.int8)
    s[at], d[at], z[at], part[at] = table.s_wrapped[rows], table.d[rows], table.z[rows], side
    s = circular_difference(s, s[:, :1], table.period)  # from the highest marker
    head = (counts >= 3) & (z[:, 0] - z[:, 1] >= head_above)
    span = np.hypot(s[:, 1:, None] - s[:, None, 1:], d[:, 1:, None] - d[:, None, 1:])
    span = np.where(np.isfinite(span), span, -np.inf).reshape(n, -1)
    best = np.argmax(span, axis=1)
    i, j = np.divmod(best, k - 1)
    i, j = i + 1, j + 1
    r = np.arange(n)
    wide = span[r, best] >= SHOULDER_SPAN_M
    mixed = ~((part[:, 0] == part[r, i]) & (part[:, 0] == part[r, j]))
    use = head & wide & mixed
    if use.sum() < MIN_HEAD_FRAMES:
        return np.nan
    off = np.hypot(0.5 * (s[r, i] + s[r, j]), 0.5 * (d[r, i] + d[r, j]) - d[:, 0])
    return float(np.median(off[use]))


def join_parallel_groups(
    table: SampleTable,
    group: IntArray,
    tracks: GroupTracks,
    pairs: FragmentPairs,
    options: LabelingOptions,
    frame_rate: float,
    *,
    forbidden: frozenset[tuple[int, int]] = frozenset(),
) -> tuple[IntArray, int, list[tuple[int, int, float]]]:
    """Join the groups that are two parts of one body (see the module's docstring).

    Parameters
    ----------
    table
        The capture's sample table.
    group
        ``(n_fragments,)`` group of each fragment (-1: none).
    tracks
        The groups' centre tracks.
    pairs
        Fragment pairs seen close together (:func:`~.grouping.find_fragment_pairs`).
    options
        Labeling options.
    frame_rate
        Frames per second.
    forbidden
        Fragment pairs ``(a, b)`` that must never share a group.

    Returns
    -------
    group, n_groups, joins
        Groups renumbered ``0..n_groups-1`` after the joins, and ``(group a, group b,
        median distance along the lane)`` of each join (numbers before the joins).
    """
    n_groups = tracks.n_groups
    if n_groups < 2 or pairs.n_pairs == 0:
        return group, n_groups, []
    ga, gb = group[pairs.first], group[pairs.second]
    split = (ga >= 0) & (gb >= 0) & (ga != gb)
    ga, gb = ga[split], gb[split]
    keys, n_pairs = np.unique(
        np.minimum(ga, gb) * n_groups + np.maximum(ga, gb), return_counts=True
    )
    min_frames = max(1, round(options.parallel_min_overlap_s * frame_rate))
    low = _lowest_marker(table, group, tracks)
    candidates: list[tuple[float, int, int, bool]] = []
    for key, count in zip(keys.tolist(), n_pairs.tolist(), strict=True):
        a, b = divmod(int(key), n_groups)
        cost = _pair_fits(tracks, low, a, b, options, min_frames)
        if np.isfinite(cost):
            candidates.append((cost, a, b, count >= options.parallel_min_pairs))
    if not candidates:
        return group, n_groups, []
    # A head beside one shoulder, not above their middle: two walkers abreast.
    involved = np.unique([g for _, a, b, _ in candidates for g in (a, b)])
    rows_of = _group_rows(table, group, involved)
    candidates = [
        (cost, a, b, enough)
        for cost, a, b, enough in candidates
        if not head_offset(table, rows_of[a], rows_of[b], HEAD_ABOVE_M)
        > options.parallel_max_head_offset_m
    ]
    # Pairs of groups that fit one body, for the complete linkage below; only those
    # with ``parallel_min_pairs`` fragment pairs start a join (two lone markers side
    # by side are one pair: no sign of one body).
    fits = {(a, b) for _, a, b, _ in candidates}
    joinable = sorted((cost, a, b) for cost, a, b, enough in candidates if enough)
    if not joinable:
        return group, n_groups, []
    parent = np.arange(n_groups)
    members: dict[int, list[int]] = {g: [g] for g in range(n_groups)}

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = int(parent[i])
        return i

    def too_many(ma: list[int], mb: list[int]) -> bool:
        """True when the two sets of groups show too many markers together.

        More than one body carries, on more than ``parallel_max_crowded_share`` of
        their common frames (a ghost moving with a body, or a point doubled, for a few
        frames is allowed).
        """
        lo = int(min(tracks.start[g] for g in ma + mb))
        hi = int(max(tracks.stop[g] for g in ma + mb))
        count_a = np.zeros(hi - lo, dtype=np.int64)
        count_b = np.zeros(hi - lo, dtype=np.int64)
        for groups, count in ((ma, count_a), (mb, count_b)):
            for g in groups:
                rows = tracks.block(g)
                count[tracks.start[g] - lo : tracks.stop[g] - lo] += tracks.count[rows]
        both = (count_a > 0) & (count_b > 0)
        if not both.any():
            return False
        crowded = (count_a + count_b)[both] > options.max_markers
        return bool(crowded.mean() > options.parallel_max_crowded_share)

    apart = [
        (int(group[x]), int(group[y])) for x, y in forbidden if group[x] >= 0 and group[y] >= 0
    ]

    def unfit(ma: list[int], mb: list[int]) -> bool:
        """True when a group of one set and one of the other are seen together apart.

        Complete linkage: every two members seen together on ``min_frames`` or more
        must fit one body themselves. Else a short shoulder of one walker, fitting two
        abreast neighbours each, would chain them into one group.
        """
        for x in ma:
            for y in mb:
                if (min(x, y), max(x, y)) in fits:
                    continue
                if _overlap_rows(tracks, x, y)[0].size >= min_frames:
                    return True
        return False

    joins: list[tuple[int, int, float]] = []
    for cost, a, b in joinable:
        ra, rb = root(a), root(b)
        if ra == rb or any({root(x), root(y)} == {ra, rb} for x, y in apart):
            continue
        if too_many(members[ra], members[rb]) or unfit(members[ra], members[rb]):
            continue
        parent[rb] = ra
        members[ra].extend(members.pop(rb))
        joins.append((a, b, cost))
    if not joins:
        return group, n_groups, []
    roots = np.array([root(g) for g in range(n_groups)])
    _, renumber = np.unique(roots, return_inverse=True)
    out = np.where(group >= 0, renumber[np.maximum(group, 0)], -1)
    return out.astype(np.int64), int(renumber.max()) + 1, joins
