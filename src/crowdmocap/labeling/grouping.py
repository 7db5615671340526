"""Group fragments by participant (paper section 3.2, "Grouping markers by participants").

Two fragments are grouped when, while both are seen, their mean distance along the lane
is below ``group_mean_distance_m`` and their largest distance below
``group_max_distance_m`` (the paper's 0.13 m and 0.33 m). The project makes the rule
safe: the two must also keep a nearly constant 3-D distance (a rigid body), never be
farther apart than a body, never coincide (two points on one marker), and a group never
holds more than ``max_markers`` fragments at one frame. Merges are taken in order of
increasing cost (Kruskal) and every merge keeps its cost. A merge also needs every other
pair of members seen together to be compatible (complete linkage): always within
``group_max_distance_m`` along the lane and rigid, whatever their mean distance (it
exceeds the paper's 0.13 m where a walker turns, at the ends of an oval). Two markers of
one body are at one level (the shoulders) or a head's height apart, and a head is
never farther than ``group_head_span_m`` from a shoulder: two walkers abreast in a jam
pass the paper's rule through the head of one and the shoulder of the other. A merge that
fails these checks only because of a few short members (a ghost moving with a walker
for a moment, grouped with part of the body first) is made without them: they leave
their group and are assigned later, fragment by fragment, instead of splitting one
walker into two groups for seconds.

Fragments are never compared all against all: samples are sorted by frame and position
along the lane, and only samples of the same frame lying within ``group_max_distance_m``
of each other are paired.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from crowdmocap.data import Capture
from crowdmocap.labeling._tables import IntArray, SampleTable, fragment_mean, walking_heading
from crowdmocap.labeling.options import LabelingOptions

__all__ = [
    "FragmentPairs",
    "Grouping",
    "find_fragment_pairs",
    "group_fragments",
    "measured_height_gap",
]

FloatArray = NDArray[np.float64]

#: Pairs sure to be one body: seen together this long (s), ...
SURE_OVERLAP_S = 1.0
#: ... their 3-D distance varying by less than this (m, standard deviation).
SURE_RIGID_M = 0.01
#: A height difference (m) is a level of the trial's bodies when this many sure pairs,
#: or this share of them, lie within ``LEVEL_BIN_M`` of it (one pair is no level).
LEVEL_MIN_COUNT = 3
LEVEL_MIN_SHARE = 0.005
LEVEL_BIN_M = 0.005
#: The gap starts this far (m) above the shoulders' level ...
LEVEL_MARGIN_M = 0.015
#: ... but never higher than this (m); the high edge as far below the head's level,
#: and at least this far (m) above the low edge.
LEVEL_MAX_LOW_M = 0.1
LEVEL_MIN_GAP_M = 0.02
#: Fewest sure pairs for a measure; with fewer the option's gap is kept.
LEVEL_MIN_PAIRS = 20


@dataclass(frozen=True)
class FragmentPairs:
    """Statistics of fragment pairs seen close together along the lane.

    Parameters
    ----------
    first, second
        ``(n_pairs,)`` fragment indices, ``first < second``.
    n_close
        Sub-sampled frames on which both are seen within the window.
    n_overlap
        Sub-sampled frames on which both are seen.
    mean_ds
        Mean distance along the lane over the close frames, in metres.
    mean_distance, std_distance
        Mean and standard deviation of the 3-D distance over the close frames.
    """

    first: IntArray
    second: IntArray
    n_close: IntArray
    n_overlap: IntArray
    mean_ds: FloatArray
    mean_distance: FloatArray
    std_distance: FloatArray

    @property
    def n_pairs(self) -> int:
        """Number of pairs."""
        return int(self.first.size)


@dataclass(frozen=True)
class Grouping:
    """Fragments grouped by participant.

    Parameters
    ----------
    group
        ``(n_fragments,)`` group of each fragment, -1 for fragments left out.
    n_groups
        Number of groups.
    merges
        ``(n_merges, 3)`` rows ``(fragment_a, fragment_b, cost)`` of every merge made.
    refused
        ``(n_refused, 3)`` rows of pairs that passed the paper's rules but whose merge
        was refused (too many markers at once, or forbidden).
    n_evicted
        Short fragments taken out of a group to let a merge go ahead.
    height_gap
        The ``(low, high)`` heights apart that no two markers of one group were
        (:func:`measured_height_gap`).
    """

    group: IntArray
    n_groups: int
    merges: FloatArray
    refused: FloatArray
    n_evicted: int = 0
    height_gap: tuple[float, float] = (0.0, 0.0)


def _stride(frame_rate: float, rate_hz: float) -> int:
    return max(1, round(frame_rate / rate_hz))


def _count_multiples(lo: IntArray, hi: IntArray, k: int) -> IntArray:
    """Number of multiples of ``k`` in ``[lo, hi)`` (0 when empty)."""
    n = (hi + k - 1) // k - (lo + k - 1) // k
    return np.maximum(n, 0)


def find_fragment_pairs(
    capture: Capture,
    table: SampleTable,
    *,
    eligible: NDArray[np.bool_],
    options: LabelingOptions,
    block_samples: int = 1 << 18,
) -> FragmentPairs:
    """Find the pairs of eligible fragments seen close together along the lane.

    Parameters
    ----------
    capture
        The capture (lane frame).
    table
        Its sample table.
    eligible
        ``(n_fragments,)`` mask of fragments to compare.
    options
        Labeling options (window ``group_max_distance_m``, sub-sampling rate).
    block_samples
        Sub-sampled samples processed at once (whole frames).

    Returns
    -------
    FragmentPairs
        One row per pair seen at least once within the window on the same frame.
    """
    stride = _stride(capture.frame_rate, options.group_sample_rate_hz)
    rows = np.flatnonzero(eligible[table.fragment] & (table.frame % stride == 0))
    n_frag = capture.n_fragments
    # Samples are paired on their own frame only: blocks of whole frames are processed
    # one at a time (the gathers stay local and the temporaries small).
    rows = rows[np.argsort(table.frame[rows], kind="stable")]
    frame_sorted = table.frame[rows]
    cuts = np.searchsorted(
        frame_sorted, frame_sorted[np.arange(0, rows.size, block_samples)], side="left"
    )
    cuts = np.unique(np.concatenate((cuts, [rows.size])))
    heading = walking_heading(capture, table)
    parts = [
        _block_pairs(capture, table, rows[a:b], options, heading)
        for a, b in zip(cuts[:-1].tolist(), cuts[1:].tolist(), strict=True)
    ]
    parts = [x for x in parts if x[0].size]
    if not parts:
        empty_i = np.zeros(0, np.int64)
        empty_f = np.zeros(0)
        return FragmentPairs(empty_i, empty_i, empty_i, empty_i, empty_f, empty_f, empty_f)
    keys = np.concatenate([x[0] for x in parts])
    unique, inverse = np.unique(keys, return_inverse=True)
    count = np.bincount(inverse, np.concatenate([x[1] for x in parts]))
    mean_ds = np.bincount(inverse, np.concatenate([x[2] for x in parts])) / count
    mean_d = np.bincount(inverse, np.concatenate([x[3] for x in parts])) / count
    var_d = np.maximum(
        np.bincount(inverse, np.concatenate([x[4] for x in parts])) / count - mean_d**2, 0.0
    )
    count = np.rint(count).astype(np.int64)
    first = (unique // n_frag).astype(np.int64)
    second = (unique % n_frag).astype(np.int64)
    start = capture.fragment_start
    stop = capture.fragment_stop
    overlap = _count_multiples(
        np.maximum(start[first], start[second]), np.minimum(stop[first], stop[second]), stride
    )
    return FragmentPairs(
        first=first,
        second=second,
        n_close=count.astype(np.int64),
        n_overlap=overlap.astype(np.int64),
        mean_ds=mean_ds,
        mean_distance=mean_d,
        std_distance=np.sqrt(var_d),
    )


def _block_pairs(
    capture: Capture,
    table: SampleTable,
    rows: IntArray,
    options: LabelingOptions,
    heading: FloatArray,
) -> tuple[IntArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """Pair statistics of the sample ``rows`` (whole frames).

    Returns, per fragment-pair key, the number of close samples and the sums of the
    distance along the walk, of the 3-D distance and of its square. The distance along
    the walk is the smaller of the distances along the lane and along the two
    samples' own walking direction (``heading``, see :func:`walking_heading`): a body
    faces along the lane or where it walks, and turned by 20 degrees its shoulders
    0.4 m apart are 0.14 m apart along the lane, over the paper's 0.13 m.
    """
    window = options.group_max_distance_m
    period = table.period
    n_frag = capture.n_fragments
    # Wrap: samples near s = 0 are repeated at s + period (marked as copies).
    near = rows[table.s_wrapped[rows] < window]
    all_rows = np.concatenate((rows, near))
    s_key = np.concatenate((table.s_wrapped[rows], table.s_wrapped[near] + period))
    copy = np.concatenate((np.zeros(rows.size, bool), np.ones(near.size, bool)))
    frame = table.frame[all_rows]
    order = np.lexsort((s_key, frame))
    all_rows, s_key, copy, frame = all_rows[order], s_key[order], copy[order], frame[order]
    keys: list[IntArray] = []
    ds_list: list[FloatArray] = []
    dist_list: list[FloatArray] = []
    k = 1
    while k < all_rows.size:
        same = (frame[k:] == frame[:-k]) & (s_key[k:] - s_key[:-k] <= window)
        if not same.any():
            break
        same &= ~(copy[k:] & copy[:-k])
        idx = np.flatnonzero(same)
        row_a = all_rows[idx]
        row_b = all_rows[idx + k]
        dist = np.linalg.norm(capture.samples[row_a] - capture.samples[row_b], axis=1)
        # Pairs farther apart than a body never count as close.
        keep = dist <= options.group_max_span_m
        fa = table.fragment[row_a[keep]]
        fb = table.fragment[row_b[keep]]
        keys.append(np.minimum(fa, fb) * n_frag + np.maximum(fa, fb))
        ra, rb = row_a[keep], row_b[keep]
        along_lane = (s_key[idx + k] - s_key[idx])[keep]
        angle = 0.5 * (heading[ra] + heading[rb])
        along_walk = np.abs(
            along_lane * np.cos(angle) + (table.d[rb] - table.d[ra]) * np.sin(angle)
        )
        ds_list.append(np.minimum(along_lane, along_walk))
        dist_list.append(dist[keep])
        k += 1
    if not keys:
        empty = np.zeros(0)
        return np.zeros(0, np.int64), empty, empty, empty, empty
    key = np.concatenate(keys)
    ds = np.concatenate(ds_list)
    dist = np.concatenate(dist_list)
    unique, inverse, count = np.unique(key, return_inverse=True, return_counts=True)
    sums: list[FloatArray] = [
        np.bincount(inverse, x).astype(np.float64) for x in (ds, dist, dist * dist)
    ]
    return unique.astype(np.int64), count.astype(np.float64), sums[0], sums[1], sums[2]


def _max_concurrency(starts: IntArray, stops: IntArray) -> int:
    s = np.sort(starts)
    e = np.sort(stops)
    count = np.arange(1, s.size + 1) - np.searchsorted(e, s, side="right")
    return int(count.max()) if count.size else 0


def _incompatible_pairs(
    ma: IntArray,
    mb: IntArray,
    start: IntArray,
    stop: IntArray,
    accepted: IntArray,
    n_frag: int,
    stride: int,
) -> tuple[IntArray, IntArray]:
    """Pairs of members of two groups seen together that are not compatible.

    Complete linkage: a marker joins a group only if it stays close to *every* member
    it is seen with (``accepted``: always within the window and rigid), so a static
    reflection grouped with a walker standing in a jam cannot chain that walker's later
    markers to itself.
    """
    lo = np.maximum(start[ma][:, None], start[mb][None, :])
    hi = np.minimum(stop[ma][:, None], stop[mb][None, :])
    seen = _count_multiples(lo, hi, stride) > 0
    ia, ib = np.nonzero(seen)
    x, y = ma[ia], mb[ib]
    if x.size == 0:
        return x, y
    keys = np.minimum(x, y) * n_frag + np.maximum(x, y)
    pos = np.minimum(np.searchsorted(accepted, keys), max(accepted.size - 1, 0))
    good = accepted[pos] == keys if accepted.size else np.zeros(keys.size, dtype=bool)
    return x[~good], y[~good]


def _crowded(starts: IntArray, stops: IntArray, lo: int, hi: int, limit: int) -> IntArray:
    """Indices of the intervals covering a frame of ``[lo, hi)`` held by over ``limit``."""
    count = np.zeros(hi - lo + 1, dtype=np.int64)
    a = np.clip(starts, lo, hi) - lo
    b = np.clip(stops, lo, hi) - lo
    np.add.at(count, a, 1)
    np.add.at(count, b, -1)
    over = np.cumsum(count)[:-1] > limit
    if not over.any():
        return np.zeros(0, dtype=np.int64)
    marks = np.concatenate(([0], np.cumsum(over)))
    return np.flatnonzero(marks[b] - marks[a] > 0)


def _evictions(
    arr_a: IntArray,
    arr_b: IntArray,
    keep: tuple[int, int],
    *,
    start: IntArray,
    stop: IntArray,
    window: tuple[int, int],
    limit: int,
    incompatible: tuple[IntArray, IntArray],
    max_frames: int,
    budget: int,
) -> IntArray | None:
    """Short members whose removal lets two groups merge, or None.

    Every incompatible pair loses its shorter member, then the shortest members seen
    where the merged group would hold more than ``limit`` markers go one by one.
    Only members shorter than ``max_frames`` (never the pair ``keep`` being merged)
    may go, together at most ``budget`` samples.
    """
    length = stop - start
    out: set[int] = set()
    for x, y in zip(*incompatible, strict=True):
        shorter = int(x) if length[x] <= length[y] else int(y)
        out.add(shorter)
    both = np.concatenate((arr_a, arr_b))
    lo, hi = window
    while True:
        rest = both[~np.isin(both, list(out))] if out else both
        crowd = rest[_crowded(start[rest], stop[rest], lo, hi, limit)]
        if crowd.size == 0:
            break
        crowd = crowd[~np.isin(crowd, keep)]
        if crowd.size == 0:
            return None
        out.add(int(crowd[np.argmin(length[crowd])]))
    gone = np.array(sorted(out), dtype=np.int64)
    if gone.size == 0 or np.isin(gone, keep).any():
        return None
    if length[gone].max() >= max_frames or int(length[gone].sum()) > budget:
        return None
    return gone


def measured_height_gap(
    pairs: FragmentPairs,
    height: FloatArray,
    eligible: NDArray[np.bool_],
    options: LabelingOptions,
) -> tuple[float, float]:
    """Heights apart that no two markers of one body are, widened to the trial's bodies.

    ``options.group_height_gap_m`` assumes the shoulder markers within a few
    centimetres of one another in height; a marker set whose inner right shoulder
    ``N`` sits 5 cm above ``R`` (a marker nearer the neck) would then never be grouped
    with its own shoulders. With ``options.group_height_gap_from_trial``, the heights
    apart of the pairs sure to be one body are measured: seen together at least
    :data:`SURE_OVERLAP_S`, their 3-D distance varying by less than
    :data:`SURE_RIGID_M`, close along the lane, not one point. Where enough of them
    lie together (:data:`LEVEL_MIN_COUNT` or :data:`LEVEL_MIN_SHARE` within
    :data:`LEVEL_BIN_M`) there is a level of the bodies (0 for L and R, N's height
    above them, the head's); the widest empty stretch between such levels separates
    the shoulders from the head. The gap's low edge is raised to
    :data:`LEVEL_MARGIN_M` above the highest shoulder level (at most
    :data:`LEVEL_MAX_LOW_M`), its high edge lowered to as far below the head's
    lowest level (a head marker low on the head), and kept :data:`LEVEL_MIN_GAP_M`
    above the low. With fewer than :data:`LEVEL_MIN_PAIRS` sure pairs, or no
    shoulder level at 0, the option's gap is kept.

    Parameters
    ----------
    pairs
        Fragment pairs of :func:`find_fragment_pairs`.
    height
        ``(n_fragments,)`` mean height of each fragment (m).
    eligible
        ``(n_fragments,)`` fragments taking part in the grouping.
    options
        Labeling options.

    Returns
    -------
    tuple of float
        ``(low, high)`` in metres.
    """
    low, high = options.group_height_gap_m
    if not options.group_height_gap_from_trial or low >= high:
        return float(low), float(high)
    sure = (
        eligible[pairs.first]
        & eligible[pairs.second]
        & (pairs.n_close == pairs.n_overlap)
        & (pairs.n_overlap >= SURE_OVERLAP_S * options.group_sample_rate_hz)
        & (pairs.std_distance < SURE_RIGID_M)
        & (pairs.mean_distance > 0.02)
        & (pairs.mean_ds < options.group_mean_distance_m)
    )
    n_sure = int(np.count_nonzero(sure))
    if n_sure < LEVEL_MIN_PAIRS:
        return float(low), float(high)
    dz = np.sort(np.abs(height[pairs.first[sure]] - height[pairs.second[sure]]))
    around = np.searchsorted(dz, dz + LEVEL_BIN_M, side="right") - np.searchsorted(
        dz, dz - LEVEL_BIN_M, side="left"
    )
    levels = dz[around >= max(LEVEL_MIN_COUNT, LEVEL_MIN_SHARE * n_sure)]
    if levels.size == 0 or levels[0] > low:
        return float(low), float(high)
    if levels.size < 2:
        shoulders, head = float(levels[0]), np.inf
    else:
        widest = int(np.argmax(np.diff(levels)))
        shoulders, head = float(levels[widest]), float(levels[widest + 1])
    low = min(max(low, shoulders + LEVEL_MARGIN_M), LEVEL_MAX_LOW_M)
    return float(low), float(max(min(high, head - LEVEL_MARGIN_M), low + LEVEL_MIN_GAP_M))


def group_fragments(
    capture: Capture,
    table: SampleTable,
    *,
    eligible: NDArray[np.bool_],
    options: LabelingOptions,
    forbidden: frozenset[tuple[int, int]] = frozenset(),
    pairs: FragmentPairs | None = None,
) -> Grouping:
    """Group eligible fragments by participant.

    Parameters
    ----------
    capture
        The capture (lane frame).
    table
        Its sample table.
    eligible
        ``(n_fragments,)`` mask of fragments to group (others get group -1).
    options
        Labeling options.
    forbidden
        Pairs of fragments ``(a, b)`` with ``a < b`` that must never share a group.
    pairs
        Pairs found beforehand by :func:`find_fragment_pairs` (pairs involving
        fragments that are not eligible are ignored).

    Returns
    -------
    Grouping
        Every eligible fragment belongs to exactly one group (possibly alone).
    """
    if pairs is None:
        pairs = find_fragment_pairs(capture, table, eligible=eligible, options=options)
    # Mean heights: two markers of one body are at one level (shoulders) or far apart
    # (head and shoulder), never in between (see ``group_height_gap_m``); a head and a
    # shoulder are close in 3-D too (``group_head_span_m``).
    n_frag = capture.n_fragments
    height = fragment_mean(table.z, capture.fragment_offset)
    dz = np.abs(height[pairs.first] - height[pairs.second])
    gap_low, gap_high = measured_height_gap(pairs, height, eligible, options)
    levels = (dz <= gap_low) | (
        (dz >= gap_high) & (pairs.mean_distance <= options.group_head_span_m)
    )
    del height, dz
    ok = (
        levels
        & eligible[pairs.first]
        & eligible[pairs.second]
        & (pairs.n_close == pairs.n_overlap)
        & (pairs.n_overlap > 0)
        & (pairs.mean_ds < options.group_mean_distance_m)
        & ((pairs.std_distance < options.group_rigid_std_m) | (pairs.n_overlap < 3))
        & (pairs.mean_distance > 0.02)
    )
    idx = np.flatnonzero(ok)
    cost = pairs.mean_ds[idx] + pairs.std_distance[idx] + 0.03 / np.sqrt(pairs.n_overlap[idx])
    idx = idx[np.argsort(cost, kind="stable")]
    cost = np.sort(cost, kind="stable")
    stride = _stride(capture.frame_rate, options.group_sample_rate_hz)
    # Complete linkage checks every other pair of members against a looser rule: seen
    # close on every common frame and rigid (a marker of the body), the mean distance
    # along the lane free (it grows where a walker turns, e.g. at the ends of an oval).
    compatible = (
        levels
        & eligible[pairs.first]
        & eligible[pairs.second]
        & (pairs.n_close == pairs.n_overlap)
        & (pairs.n_overlap > 0)
        & ((pairs.std_distance < options.group_rigid_std_m) | (pairs.n_overlap < 3))
        & (pairs.mean_distance > 0.02)
    )
    accepted = np.sort(pairs.first[compatible] * n_frag + pairs.second[compatible])
    parent = np.arange(n_frag)
    members: dict[int, list[int]] = {}
    start = capture.fragment_start
    stop = capture.fragment_stop
    forbid_of: dict[int, set[int]] = {}
    for a, b in forbidden:
        forbid_of.setdefault(a, set()).add(b)
        forbid_of.setdefault(b, set()).add(a)

    def root(i: int) -> int:
        r = i
        while parent[r] != r:
            r = parent[r]
        while parent[i] != r:
            parent[i], i = r, parent[i]
        return r

    merges: list[tuple[float, float, float]] = []
    refused: list[tuple[float, float, float]] = []
    limit = options.max_markers
    n_samples = (stop - start).astype(np.int64)
    evict_frames = max(1, round(options.group_evict_max_s * capture.frame_rate))
    n_evicted = 0

    def evict(r: int, group_members: list[int], gone: IntArray) -> None:
        """Take ``gone`` out of the group rooted at ``r`` (each alone again)."""
        leaving = set(gone.tolist())
        rest = [m for m in group_members if m not in leaving]
        for m in gone.tolist():
            parent[m] = m
            span_start[m], span_stop[m] = start[m], stop[m]
            concurrency[m] = 1
            n_samples[m] = stop[m] - start[m]
        members.pop(r, None)
        new_root = rest[0]
        for m in rest:
            parent[m] = new_root
        if len(rest) > 1:
            members[new_root] = rest
        arr = np.array(rest)
        span_start[new_root] = start[arr].min()
        span_stop[new_root] = stop[arr].max()
        concurrency[new_root] = _max_concurrency(start[arr], stop[arr])
        n_samples[new_root] = int((stop[arr] - start[arr]).sum())

    # Per group root: its span of frames and its largest number of members at once.
    span_start = start.copy()
    span_stop = stop.copy()
    concurrency = (stop > start).astype(np.int64)
    for row, c in zip(idx.tolist(), cost.tolist(), strict=True):
        a = int(pairs.first[row])
        b = int(pairs.second[row])
        ra, rb = root(a), root(b)
        if ra == rb:
            continue
        ma = members.get(ra, [ra])
        mb = members.get(rb, [rb])
        # Only members seen while the other group is can clash: the checks look at
        # those alone (each group on its own already passed them when it was formed).
        arr_a, arr_b = np.array(ma), np.array(mb)
        span_a = (int(span_start[ra]), int(span_stop[ra]))
        span_b = (int(span_start[rb]), int(span_stop[rb]))
        lo, hi = max(span_a[0], span_b[0]), min(span_a[1], span_b[1])
        arr_a = arr_a[(start[arr_a] < hi) & (stop[arr_a] > lo)]
        arr_b = arr_b[(start[arr_b] < hi) & (stop[arr_b] > lo)]
        both = np.concatenate((arr_a, arr_b))
        joint = max(
            _max_concurrency(np.maximum(start[both], lo), np.minimum(stop[both], hi)),
            int(concurrency[ra]),
            int(concurrency[rb]),
        )
        bad = _incompatible_pairs(arr_a, arr_b, start, stop, accepted, n_frag, stride)
        if joint > limit or bad[0].size:
            gone = _evictions(
                arr_a, arr_b, (a, b), start=start, stop=stop, window=(lo, hi), limit=limit,
                incompatible=bad, max_frames=evict_frames,
                budget=int(options.group_evict_max_share * min(n_samples[ra], n_samples[rb])),
            )  # fmt: skip
            if gone is None:
                refused.append((a, b, c))
                continue
            rest_a, rest_b = arr_a[~np.isin(arr_a, gone)], arr_b[~np.isin(arr_b, gone)]
            if _incompatible_pairs(rest_a, rest_b, start, stop, accepted, n_frag, stride)[0].size:
                refused.append((a, b, c))
                continue
            for r in (ra, rb):
                group_members = members.get(r, [r])
                if np.isin(group_members, gone).any():
                    evict(r, group_members, gone)
            ra, rb = root(a), root(b)
            ma, mb = members.get(ra, [ra]), members.get(rb, [rb])
            span_a = (int(span_start[ra]), int(span_stop[ra]))
            span_b = (int(span_start[rb]), int(span_stop[rb]))
            both = np.concatenate((rest_a, rest_b))
            joint = max(
                _max_concurrency(np.maximum(start[both], lo), np.minimum(stop[both], hi)),
                int(concurrency[ra]),
                int(concurrency[rb]),
            )
            n_evicted += int(gone.size)
        if forbid_of:
            set_b = set(mb)
            if any(forbid_of.get(m, set()) & set_b for m in ma):
                refused.append((a, b, c))
                continue
        if len(ma) < len(mb):
            ra, rb, ma, mb = rb, ra, mb, ma
        parent[rb] = ra
        concurrency[ra] = joint
        n_samples[ra] += n_samples[rb]
        span_start[ra] = min(span_a[0], span_b[0])
        span_stop[ra] = max(span_a[1], span_b[1])
        if ra in members:
            members[ra].extend(mb)
        else:
            members[ra] = ma + mb
        members.pop(rb, None)
        merges.append((a, b, c))
    roots = np.array([root(i) for i in range(n_frag)], dtype=np.int64)
    group = np.full(n_frag, -1, dtype=np.int64)
    _, labels = np.unique(roots[eligible], return_inverse=True)
    group[eligible] = labels
    n_groups = int(labels.max() + 1) if labels.size else 0
    return Grouping(
        group=group,
        n_groups=n_groups,
        merges=np.array(merges, dtype=np.float64).reshape(-1, 3),
        refused=np.array(refused, dtype=np.float64).reshape(-1, 3),
        n_evicted=n_evicted,
        height_gap=(gap_low, gap_high),
    )
