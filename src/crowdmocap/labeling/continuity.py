"""Continuity of markers: a fragment that resumes where another was heading.

A marker lost for a few frames comes back as a new fragment (often a new point) within
centimetres of where it was going; two markers of one body are 10 cm apart or more.
Naming uses this to name a fragment with the one it continues, linking to join two
groups of one walker that a ghost made overlap. A walker seen through one marker,
hidden entirely, then seen through one marker again at the same height and place across
the lane is most likely seen through the same marker (:func:`reappearances`). A
fragment that nobody keeps but that continues (or is continued by) a participant's
marker is that participant's (:func:`claim_continuations`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from crowdmocap.data import Capture
from crowdmocap.labeling._tables import FloatArray, IntArray

__all__ = ["claim_continuations", "continuation_pairs", "continuations", "reappearances"]


def continuations(
    capture: Capture,
    frags: IntArray,
    *,
    max_gap_s: float,
    max_distance_m: float,
    velocity_frames: int = 6,
    ambiguity_ratio: float = 2.0,
) -> IntArray:
    """The fragment each of ``frags`` continues (local index), -1 for none.

    See :func:`continuation_pairs`, which also gives the distances.
    """
    previous, _ = continuation_pairs(
        capture,
        frags,
        max_gap_s=max_gap_s,
        max_distance_m=max_distance_m,
        velocity_frames=velocity_frames,
        ambiguity_ratio=ambiguity_ratio,
    )
    return previous


def continuation_pairs(
    capture: Capture,
    frags: IntArray,
    *,
    max_gap_s: float,
    max_distance_m: float,
    velocity_frames: int = 6,
    ambiguity_ratio: float = 2.0,
) -> tuple[IntArray, FloatArray]:
    """The fragment each fragment continues, -1 for none, and how far apart they meet.

    Fragment ``g`` is continued by ``f`` when ``f`` starts at most ``max_gap_s`` after
    ``g`` ended, where ``g`` was heading: extrapolated linearly from both sides across
    the gap, the two ends meet within ``max_distance_m`` (growing to twice that at
    ``max_gap_s``, as the extrapolation drifts). Both must choose each other, and the
    next best candidate of either must lie ``ambiguity_ratio`` times farther: two
    markers of one body are 0.1 m apart or more, an interrupted one resumes within
    centimetres. A candidate in sequence with the best one (starting after the best
    continuation ends, ending before the best predecessor starts) is no rival: the
    marker may resume twice in a row.

    Parameters
    ----------
    capture
        The capture (any frame of reference; metres).
    frags
        ``(k,)`` fragment indices (of one participant, or all).
    max_gap_s, max_distance_m
        The longest gap bridged and the distance allowed across a very short one.
    velocity_frames
        Samples at each end giving its velocity.
    ambiguity_ratio
        How much farther the runner-up must be.

    Returns
    -------
    previous
        ``(k,)`` local index (into ``frags``) of the fragment continued, -1 for none.
    distance
        ``(k,)`` mean distance (m) of the two extrapolated ends, NaN for none.
    """
    k = frags.size
    out = np.full(k, -1, dtype=np.int64)
    far = np.full(k, np.nan)
    if k < 2:
        return out, far
    start = capture.fragment_start[frags]
    stop = capture.fragment_stop[frags]
    head = capture.fragment_offset[frags]
    tail = capture.fragment_offset[frags + 1] - 1
    samples = capture.samples
    # Velocity (per frame) over the last and the first ``velocity_frames`` samples.
    span = np.minimum(tail - head, velocity_frames - 1)
    per = np.maximum(span, 1)[:, None]
    v_end = (samples[tail] - samples[tail - span]) / per
    v_start = (samples[head + span] - samples[head]) / per
    max_gap = max(1, round(max_gap_s * capture.frame_rate))
    # Candidate pairs (g ended, f starts): g's stop in [start_f - max_gap, start_f].
    by_stop = np.argsort(stop, kind="stable")
    lo = np.searchsorted(stop[by_stop], start - max_gap, side="left")
    hi = np.searchsorted(stop[by_stop], start, side="right")
    counts = hi - lo
    if counts.sum() == 0:
        return out, far
    f = np.repeat(np.arange(k), counts)
    within = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    g = by_stop[np.repeat(lo, counts) + within]
    keep = g != f
    f, g = f[keep], g[keep]
    gap = (start[f] - stop[g] + 1).astype(np.float64)  # frames from g's last to f's first
    forward = samples[tail[g]] + v_end[g] * gap[:, None] - samples[head[f]]
    backward = samples[head[f]] - v_start[f] * gap[:, None] - samples[tail[g]]
    dist = 0.5 * (np.linalg.norm(forward, axis=1) + np.linalg.norm(backward, axis=1))
    limit = max_distance_m * (1.0 + gap / max_gap)

    # Each side's best and runner-up. A runner-up in sequence with the best (starting
    # after the best continuation ends, or ending before the best predecessor starts)
    # is no rival: it may continue the same marker in turn.
    def best_of(owner: IntArray, partner: IntArray, after: bool) -> tuple[IntArray, FloatArray]:
        order = np.lexsort((dist, owner))
        sorted_owner = owner[order]
        group = np.flatnonzero(np.r_[True, sorted_owner[1:] != sorted_owner[:-1]])
        rank = np.arange(order.size) - np.repeat(group, np.diff(np.r_[group, order.size]))
        best = np.full(k, -1, dtype=np.int64)
        best[sorted_owner[rank == 0]] = order[rank == 0]
        top = partner[best[owner]]
        in_turn = start[partner] >= stop[top] if after else stop[partner] <= start[top]
        rival = (best[owner] != np.arange(owner.size)) & ~in_turn
        second = np.full(k, np.inf)
        np.minimum.at(second, owner[rival], dist[rival])
        return best, second

    best_f, second_f = best_of(f, g, after=False)
    best_g, second_g = best_of(g, f, after=True)
    fi = np.flatnonzero(best_f >= 0)
    pair = best_f[fi]
    gi = g[pair]
    ok = (
        (best_g[gi] == pair)
        & (dist[pair] <= limit[pair])
        & (np.minimum(second_f[fi], second_g[gi]) >= ambiguity_ratio * dist[pair])
    )
    out[fi[ok]] = gi[ok]
    far[fi[ok]] = dist[pair[ok]]
    return out, far


def claim_continuations(
    capture: Capture,
    participant: IntArray,
    candidates: NDArray[np.bool_],
    *,
    max_gap_s: float,
    max_distance_m: float,
) -> tuple[IntArray, FloatArray]:
    """Give fragments nobody keeps to the participant whose marker they continue.

    The assignment compares a fragment with a participant's centre; where the walker
    is seen through that fragment alone, the centre is only a guess along the crowd's
    flow (a walker who stops while the crowd creeps on leaves it behind). But a
    fragment that starts where a marker of the participant was heading a few frames
    after it was lost (:func:`continuation_pairs`, mutual and unambiguous among all
    the fragments of the capture) is that marker seen again. Claims pass along chains
    of continuations (lost and found again several times), both forwards and
    backwards in time; a candidate between two fragments of different participants
    is left alone.

    Parameters
    ----------
    capture
        The capture.
    participant
        ``(n_fragments,)`` participant of every fragment, -1 for none.
    candidates
        ``(n_fragments,)`` fragments that may be claimed (nobody's, not ruled a ghost).
    max_gap_s, max_distance_m
        As for :func:`continuation_pairs`.

    Returns
    -------
    claimed
        ``(n_fragments,)`` the participant claiming each fragment, -1 for none.
    distance
        ``(n_fragments,)`` how far apart (m) the two extrapolated ends met, NaN for
        fragments not claimed.
    """
    n_frag = participant.size
    claimed = np.full(n_frag, -1, dtype=np.int64)
    distance = np.full(n_frag, np.nan)
    frags = np.flatnonzero((participant >= 0) | candidates)
    if frags.size < 2 or not candidates.any():
        return claimed, distance
    previous, far = continuation_pairs(
        capture, frags, max_gap_s=max_gap_s, max_distance_m=max_distance_m
    )
    later = np.flatnonzero(previous >= 0)
    pairs = np.column_stack((frags[previous[later]], frags[later]))  # (earlier, later)
    if pairs.size == 0:
        return claimed, distance
    met = far[later]
    owner = participant.copy()
    open_ = candidates & (participant < 0)
    # A chain of k pieces needs k - 1 rounds; each round moves every claim one step.
    for _ in range(pairs.shape[0]):
        take = np.full(n_frag, -1, dtype=np.int64)
        clash = np.zeros(n_frag, dtype=bool)
        cost = np.full(n_frag, np.nan)
        # Each fragment continues one and is continued by one at most: a candidate is
        # reached at most once per direction, so a clash is the two directions disagreeing.
        for src, dst in ((0, 1), (1, 0)):
            who = owner[pairs[:, src]]
            to = pairs[:, dst]
            go = (who >= 0) & open_[to]
            to, who = to[go], who[go]
            clash[to[(take[to] >= 0) & (take[to] != who)]] = True
            take[to] = who
            cost[to] = met[go]
        new = np.flatnonzero((take >= 0) & ~clash)
        if new.size == 0:
            break
        owner[new] = take[new]
        claimed[new] = take[new]
        distance[new] = cost[new]
        open_[new] = False
        open_[clash] = False
    return claimed, distance


def reappearances(
    capture: Capture,
    frags: IntArray,
    lateral: FloatArray,
    height: FloatArray,
    *,
    max_gap_s: float,
    max_lateral_m: float,
    max_height_m: float,
    end_samples: int = 6,
) -> tuple[IntArray, FloatArray]:
    """The fragment each of ``frags`` takes over from across a time its walker is unseen.

    ``frags`` are the fragments of one participant. Fragment ``f`` takes over from
    ``g`` when ``g`` is the last of them seen before ``f`` starts, alone on its last
    frame, ``f`` is alone on its first, nothing of the participant is seen in between
    (at most ``max_gap_s``), and the two ends (means of ``end_samples`` samples) lie
    within ``max_lateral_m`` across the lane and ``max_height_m`` in height: the side of
    the body the cameras saw before the walker was hidden is the side they see again.
    Markers of one body differ by 0.3 m across the lane (the two shoulders) or in
    height (the head); the right shoulder's two markers are told apart elsewhere.

    Parameters
    ----------
    capture
        The capture.
    frags
        ``(k,)`` fragment indices of one participant.
    lateral, height
        ``(n_samples,)`` offset across the lane (relative to where walkers go at that
        place) and height of every sample of the capture.
    max_gap_s, max_lateral_m, max_height_m
        The longest time unseen, and how far apart the two ends may be.
    end_samples
        Samples averaged at each end.

    Returns
    -------
    previous
        ``(k,)`` local index (into ``frags``) of the fragment taken over from, -1 for none.
    distance
        ``(k,)`` how far apart the two ends are, as the larger share of its limit
        (across the lane or in height; 0 same place, 1 at the limit), inf for none.
    """
    k = frags.size
    out = np.full(k, -1, dtype=np.int64)
    distance = np.full(k, np.inf)
    if k < 2:
        return out, distance
    start = capture.fragment_start[frags]
    stop = capture.fragment_stop[frags]
    head = capture.fragment_offset[frags]
    length = capture.fragment_length[frags]
    # How many of the participant's fragments are seen on each frame (difference array).
    n_frames = capture.n_frames
    count = np.cumsum(
        np.bincount(start, minlength=n_frames + 1) - np.bincount(stop, minlength=n_frames + 1)
    )[:n_frames]
    # The fragment seen last before each start: the latest stop at or before it.
    by_stop = np.argsort(stop, kind="stable")
    before = np.searchsorted(stop[by_stop], start, side="right") - 1
    has = before >= 0
    g = np.where(has, by_stop[np.maximum(before, 0)], 0)
    last = stop[g] - 1
    ok = has & (g != np.arange(k))
    # Unseen in between (and the two ends alone): nothing on the frames (last, start).
    seen = np.r_[0, np.cumsum(count > 0)]
    ok &= seen[start] - seen[last + 1] == 0
    ok &= (count[np.minimum(last, n_frames - 1)] == 1) & (count[start] == 1)
    ok &= (start - last) <= max(1, round(max_gap_s * capture.frame_rate))

    def end_mean(values: FloatArray, first: IntArray, n: IntArray) -> FloatArray:
        idx = first[:, None] + np.arange(end_samples)[None, :]
        valid = np.arange(end_samples)[None, :] < n[:, None]
        picked = np.where(valid, values[np.minimum(idx, values.size - 1)], 0.0)
        return picked.sum(axis=1) / np.maximum(valid.sum(axis=1), 1)

    n_end = np.minimum(length, end_samples)
    tail_first = head + length - n_end
    share = np.zeros(k)
    for values, limit in ((lateral, max_lateral_m), (height, max_height_m)):
        at_end = end_mean(values, tail_first, n_end)
        at_start = end_mean(values, head, n_end)
        share = np.maximum(share, np.abs(at_start - at_end[g]) / limit)
    ok &= share <= 1.0
    out[ok] = g[ok]
    distance[ok] = share[ok]
    return out, distance
