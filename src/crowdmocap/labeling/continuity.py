"""Continuity of markers: a fragment that resumes where another was heading.

A marker lost for a few frames comes back as a new fragment (often a new point) within
centimetres of where it was going; two markers of one body are 10 cm apart or more.
Naming uses this to name a fragment with the one it continues, linking to join two
groups of one walker that a ghost made overlap.
"""

from __future__ import annotations

import numpy as np

from crowdmocap.data import Capture
from crowdmocap.labeling._tables import FloatArray, IntArray

__all__ = ["continuation_pairs", "continuations"]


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
    centimetres.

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

    # Each side's best and runner-up.
    def best_of(owner: IntArray) -> tuple[IntArray, FloatArray]:
        order = np.lexsort((dist, owner))
        sorted_owner = owner[order]
        group = np.flatnonzero(np.r_[True, sorted_owner[1:] != sorted_owner[:-1]])
        rank = np.arange(order.size) - np.repeat(group, np.diff(np.r_[group, order.size]))
        best = np.full(k, -1, dtype=np.int64)
        best[sorted_owner[rank == 0]] = order[rank == 0]
        second = np.full(k, np.inf)
        second[sorted_owner[rank == 1]] = dist[order[rank == 1]]
        return best, second

    best_f, second_f = best_of(f)
    best_g, second_g = best_of(g)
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
