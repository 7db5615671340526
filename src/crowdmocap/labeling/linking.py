"""Link groups across gaps into participant tracks (paper section 3.2, "Matching").

The paper bridges gaps shorter than 2 s by linear extrapolation along the lane and merges
what is left by hand. Here every plausible link (a group's end to a later group's start,
or a short overlap) is scored at once and a global assignment (sparse min-cost bipartite
matching) picks the links: a group end takes at most one successor and a group start at
most one predecessor. Gaps are bridged by following the crowd's velocity field (or, with
``link_predictor="linear"``, by the paper's linear extrapolation); a link that would
make a walker pass a neighbour in single file costs extra.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import min_weight_full_bipartite_matching

from crowdmocap.labeling._tables import FloatArray, IntArray, circular_difference
from crowdmocap.labeling.options import LabelingOptions
from crowdmocap.labeling.tracks import FlowField, GroupTracks, alive_table, order_crossings

__all__ = ["LinkCandidates", "Linking", "estimate_participant_count", "link_groups"]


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


def _candidate_pairs(
    tracks: GroupTracks, keep: IntArray, frame_rate: float, options: LabelingOptions
) -> tuple[IntArray, IntArray]:
    start = tracks.start[keep]
    stop = tracks.stop[keep]
    order = np.argsort(start, kind="stable")
    sorted_start = start[order]
    lo = np.searchsorted(sorted_start, stop - round(options.link_overlap_s * frame_rate))
    hi = np.searchsorted(
        sorted_start, stop + round(options.link_search_gap_s * frame_rate), side="right"
    )
    n = np.maximum(hi - lo, 0)
    a = np.repeat(np.arange(keep.size), n)
    pos = np.repeat(lo - np.concatenate(([0], np.cumsum(n)[:-1])), n) + np.arange(int(n.sum()))
    b = order[pos]
    ok = (b != a) & (start[b] > start[a]) & (stop[b] > stop[a])
    return keep[a[ok]], keep[b[ok]]


def score_candidates(
    tracks: GroupTracks,
    keep: IntArray,
    flow: FlowField,
    frame_rate: float,
    options: LabelingOptions,
    *,
    gate_scale: float = 1.0,
) -> LinkCandidates:
    """Score every plausible link between the tracks ``keep``."""
    a, b = _candidate_pairs(tracks, keep, frame_rate, options)
    period = tracks.period
    end_a = tracks.stop[a] - 1
    start_b = tracks.start[b]
    gap_frames = start_b - end_a - 1
    gap_s = gap_frames / frame_rate
    s_end = tracks.s_at(a, end_a)
    s_start = tracks.s_at(b, start_b)
    # Quick gate before predicting: walkers move at most ~2 m/s.
    rough = np.abs(circular_difference(s_start, s_end, period))
    gate = gate_scale * (options.link_gate_m + options.link_gate_growth_m_per_s * np.abs(gap_s))
    plausible = rough <= gate + 2.0 * np.maximum(gap_s, 0)
    a, b, end_a, start_b = a[plausible], b[plausible], end_a[plausible], start_b[plausible]
    gap_s, s_end, s_start = gap_s[plausible], s_end[plausible], s_start[plausible]
    gap_frames, gate = gap_frames[plausible], gate[plausible]
    cost = np.full(a.size, np.inf)
    gapped = gap_frames >= 0
    ig = np.flatnonzero(gapped)
    t_end = end_a[ig] / frame_rate
    t_start = start_b[ig] / frame_rate
    if options.link_predictor == "flow":
        forward = flow.advect(s_end[ig], t_end, t_start)
        backward = flow.advect(s_start[ig], t_start, t_end)
    else:
        va = tracks.end_velocity(a[ig], frame_rate, at_end=True)
        vb = tracks.end_velocity(b[ig], frame_rate, at_end=False)
        va = np.where(np.isfinite(va), va, np.nan_to_num(vb))
        vb = np.where(np.isfinite(vb), vb, np.nan_to_num(va))
        forward = s_end[ig] + va * (t_start - t_end)
        backward = s_start[ig] - vb * (t_start - t_end)
    mismatch = 0.5 * (
        np.abs(circular_difference(forward, s_start[ig], period))
        + np.abs(circular_difference(backward, s_end[ig], period))
    )
    cost[ig] = mismatch
    # Overlapping candidates: compare the centres while both are seen.
    for k in np.flatnonzero(~gapped).tolist():
        ga, gb = int(a[k]), int(b[k])
        f0, f1 = int(start_b[k]), int(end_a[k]) + 1
        ra = tracks.offset[ga] + np.arange(f0, f1) - tracks.start[ga]
        rb = tracks.offset[gb] + np.arange(f0, f1) - tracks.start[gb]
        if np.any(tracks.count[ra] + tracks.count[rb] > options.max_markers):
            continue
        diff = np.abs(circular_difference(tracks.s[ra], tracks.s[rb], period))
        if diff.max() < options.group_max_distance_m * gate_scale:
            cost[k] = float(diff.mean())
    ok = np.isfinite(cost) & (cost <= gate)
    a, b, cost, gap_s, end_a, start_b, s_end, s_start = (
        x[ok] for x in (a, b, cost, gap_s, end_a, start_b, s_end, s_start)
    )
    # Single file: a link that swaps the walker with a neighbour costs extra.
    if a.size and options.link_order_penalty_m > 0:
        alive = alive_table(tracks, keep, int(tracks.stop.max()))
        crossings = order_crossings(tracks, alive, end_a, s_end, start_b, s_start, a, b)
        cost = cost + options.link_order_penalty_m * crossings
    return LinkCandidates(a.astype(np.int64), b.astype(np.int64), cost, gap_s)


def _match(
    n: int, before: IntArray, after: IntArray, cost: FloatArray, no_link: float
) -> NDArray[np.bool_]:
    """Min-cost matching of ends to starts with the option of no link; returns chosen rows."""
    m = before.size
    if m == 0:
        return np.zeros(0, dtype=bool)
    eps = 1e-6
    rows = np.concatenate((before, np.arange(n), n + np.arange(n), n + after))
    cols = np.concatenate((after, n + np.arange(n), np.arange(n), n + before))
    vals = np.concatenate((cost + eps, np.full(2 * n, no_link + eps), np.full(m, eps)))
    graph = coo_matrix((vals, (rows, cols)), shape=(2 * n, 2 * n)).tocsr()
    try:
        row_ind, col_ind = min_weight_full_bipartite_matching(graph)
        match = np.full(2 * n, -1)
        match[row_ind] = col_ind
    except ValueError:
        dense = np.full((2 * n, 2 * n), 1e9)
        dense[rows, cols] = vals
        r, c = linear_sum_assignment(dense)
        match = np.full(2 * n, -1)
        match[r] = c
    return match[before] == after


def _runner_up(key: IntArray, cost: FloatArray) -> FloatArray:
    """Best cost among the other rows sharing each row's key (inf when alone)."""
    out = np.full(key.size, np.inf)
    if key.size == 0:
        return out
    order = np.lexsort((cost, key))
    ks, cs = key[order], cost[order]
    first = np.r_[True, ks[1:] != ks[:-1]]
    grp = np.cumsum(first) - 1
    idx_first = np.flatnonzero(first)
    best = cs[idx_first]
    second = np.full(best.size, np.inf)
    nxt = idx_first + 1
    has = nxt < ks.size
    same = np.zeros(best.size, dtype=bool)
    same[has] = ks[nxt[has]] == ks[idx_first[has]]
    second[same] = cs[nxt[same]]
    out[order] = np.where(first, second[grp], best[grp])
    return out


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

    Returns
    -------
    Linking
        Chains of tracks and the links taken, with their costs and runner-ups.
    """
    cost0 = options.link_no_link_cost_m if no_link_cost is None else no_link_cost
    cand = score_candidates(tracks, keep, flow, frame_rate, options, gate_scale=gate_scale)
    n = tracks.n_groups
    chosen = _match(n, cand.before, cand.after, cand.cost, cost0)
    best_other = np.minimum(_runner_up(cand.before, cand.cost), _runner_up(cand.after, cand.cost))
    links = []
    nxt = np.full(n, -1, dtype=np.int64)
    prv = np.full(n, -1, dtype=np.int64)
    for row in np.flatnonzero(chosen).tolist():
        nxt[cand.before[row]] = cand.after[row]
        prv[cand.after[row]] = cand.before[row]
        ru = best_other[row]
        links.append(
            (cand.before[row], cand.after[row], cand.cost[row], ru if np.isfinite(ru) else np.nan)
        )
    chain = np.full(n, -1, dtype=np.int64)
    n_chains = 0
    heads = keep[prv[keep] < 0]
    for h in heads[np.argsort(tracks.start[heads], kind="stable")].tolist():
        g = h
        while g >= 0 and chain[g] < 0:
            chain[g] = n_chains
            g = int(nxt[g])
        n_chains += 1
    chain, n_chains = _apply_pairs(chain, n_chains, forced, forbidden, tracks)
    return Linking(chain, n_chains, np.array(links, dtype=np.float64).reshape(-1, 4), cand, cost0)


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
    tracks: GroupTracks, chain: IntArray, n_chains: int, n_frames: int
) -> tuple[int, dict[str, object]]:
    """Estimate the number of participants from the chains alive at each frame.

    A chain is alive from its first to its last frame (gaps it bridges included).
    Missed links do not inflate this count (the pieces of one participant are never
    alive together); the estimate is the count held on the most frames.

    Returns
    -------
    count, info
        The estimate and how it was found.
    """
    if n_chains == 0:
        return 0, {"method": "no track found"}
    first = np.full(n_chains, np.iinfo(np.int64).max)
    last = np.zeros(n_chains, dtype=np.int64)
    member = chain >= 0
    np.minimum.at(first, chain[member], tracks.start[member])
    np.maximum.at(last, chain[member], tracks.stop[member])
    delta = np.zeros(n_frames + 1, dtype=np.int64)
    np.add.at(delta, first, 1)
    np.add.at(delta, last, -1)
    alive = np.cumsum(delta)[:n_frames]
    values, counts = np.unique(alive, return_counts=True)
    estimate = int(values[np.argmax(counts)])
    share = {int(v): round(float(c) / n_frames, 4) for v, c in zip(values, counts, strict=True)}
    info: dict[str, object] = {
        "method": "most frequent number of linked tracks alive at one frame",
        "share_of_frames_by_count": share,
        "max_alive": int(alive.max()),
    }
    return estimate, info
