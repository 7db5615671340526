"""Filling gaps and trial ends along the lane, in lane coordinates ``(s, d, z)``.

All functions work on one participant's series (frames first, NaN where unknown)
and handle every gap at once with array operations.

* :func:`unwrap_along_lane`: unwrap ``s`` across gaps using the walking speed, so
  that a long gap is not taken as a jump of a lap.
* :func:`fill_lane`: a cubic Hermite curve in ``s`` between the gap's boundary
  values, with the boundary velocities of one-sided linear fits (slopes limited as
  in PCHIP, so the curve never runs backwards); ``d`` and ``z`` move linearly
  between the boundary *levels* (means over about one stride) while the boundary
  deviation from that level (the gait sway) decays with ``relax_s``.
* :func:`fill_neighbours`: the paper's eq. 6-8 (the participant's place between its
  lane neighbours, linear in time across the gap); with one boundary only (trial
  ends) the place is held.
* :func:`extend_ends`: before the first and after the last sample: the lane speed
  of the nearest second of data held (bounded), constant ``d`` and ``z`` levels.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from crowdmocap.reconstruction._windows import WindowSums

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

#: Smallest distance (m) between the neighbours ahead and behind for eq. 6-8.
MIN_SPACING = 0.2

__all__ = [
    "extend_ends",
    "fill_lane",
    "fill_neighbours",
    "find_gaps",
    "gap_frames",
    "unwrap_along_lane",
]


def find_gaps(has: BoolArray) -> tuple[IntArray, IntArray]:
    """Interior gaps: ``a`` (last frame with data before) and ``b`` (first after)."""
    idx = np.flatnonzero(has)
    if idx.size < 2:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    jump = np.flatnonzero(np.diff(idx) > 1)
    return idx[jump].astype(np.int64), idx[jump + 1].astype(np.int64)


def gap_frames(a: IntArray, b: IntArray) -> tuple[IntArray, IntArray]:
    """Frames strictly inside every gap and the index of their gap."""
    lengths = np.maximum(b - a - 1, 0)
    which = np.repeat(np.arange(a.size), lengths)
    start = np.concatenate(([0], np.cumsum(lengths)[:-1])) if a.size else np.zeros(0, int)
    within = np.arange(lengths.sum()) - np.repeat(start, lengths)
    return (a[which] + 1 + within).astype(np.int64), which.astype(np.int64)


def _sums(series: FloatArray, has: BoolArray) -> WindowSums:
    return WindowSums(has.astype(np.float64), np.where(has, series, 0.0))


def _slope_left(
    sums: WindowSums, a: IntArray, width: int, idx: IntArray | None = None
) -> FloatArray:
    """Slope at ``a`` of a line fitted to the data before it.

    With ``idx`` (the frames with data) the window reaches back to the last data
    frame at least ``width - 1`` frames before ``a``, so that sparse data still
    spans ``width`` frames of time.
    """
    lo = a - width + 1
    if idx is not None and idx.size:
        k = np.searchsorted(idx, lo, side="right") - 1
        lo = np.where(k >= 0, idx[np.maximum(k, 0)], 0)
    _, slope, _ = sums.fit(lo, a, a.astype(float), 2)
    return slope[:, 0]


def _slope_right(
    sums: WindowSums, b: IntArray, width: int, idx: IntArray | None = None
) -> FloatArray:
    """Slope at ``b`` of a line fitted to the data after it (see :func:`_slope_left`)."""
    hi = b + width - 1
    if idx is not None and idx.size:
        k = np.searchsorted(idx, hi, side="left")
        hi = np.where(k < idx.size, idx[np.minimum(k, idx.size - 1)], sums.n - 1)
    _, slope, _ = sums.fit(b, hi, b.astype(float), 2)
    return slope[:, 0]


def _level(sums: WindowSums, lo: IntArray, hi: IntArray) -> FloatArray:
    value, _, _ = sums.fit(lo, hi, lo.astype(float), 1)
    return value[:, 0]


def unwrap_along_lane(
    s: FloatArray, has: BoolArray, *, length: float, frame_rate: float
) -> FloatArray:
    """Unwrap ``s`` (in ``[0, length)``) across frames and gaps.

    Consecutive samples are unwrapped to the nearest lap; across a gap the lap is
    the one closest to the displacement predicted by the speeds on both sides.
    """
    out = np.full(s.shape, np.nan)
    idx = np.flatnonzero(has)
    if idx.size == 0:
        return out
    values = np.unwrap(s[idx], period=length)
    out[idx] = values
    a, b = find_gaps(has)
    if a.size:
        width = max(2, round(frame_rate))
        sums = _sums(out, has)
        va = _slope_left(sums, a, width)
        vb = _slope_right(sums, b, width)
        v = np.nanmean(np.stack((va, vb)), axis=0) if np.isfinite(va + vb).any() else va
        v = np.where(np.isfinite(v), v, 0.0)
        predicted = v * (b - a)
        actual = out[b] - out[a]
        laps = np.round((predicted - actual) / length)
        if np.any(laps != 0):
            position = np.searchsorted(idx, b)
            shift = np.zeros(idx.size)
            np.add.at(shift, position, laps * length)
            out[idx] = values + np.cumsum(shift)
    return out


def _hermite(
    u: FloatArray, h: FloatArray, pa: FloatArray, pb: FloatArray, va: FloatArray, vb: FloatArray
) -> FloatArray:
    u2, u3 = u * u, u * u * u
    return (
        (2 * u3 - 3 * u2 + 1) * pa
        + (u3 - 2 * u2 + u) * h * va
        + (-2 * u3 + 3 * u2) * pb
        + (u3 - u2) * h * vb
    )


def _limit(v: FloatArray, chord: FloatArray, vmax: float, dv: FloatArray) -> FloatArray:
    """Bound a boundary velocity to physical values.

    Finite, at most ``vmax``, never against the chord (as PCHIP), and within ``dv``
    of the chord (bounded acceleration over the gap).
    """
    v = np.clip(np.where(np.isfinite(v), v, chord), -vmax, vmax)
    v = np.where(v * chord < 0, 0.0, v)
    v = np.clip(v, chord - dv, chord + dv)
    return np.clip(v, -3 * np.abs(chord), 3 * np.abs(chord))


def _relaxed_levels(
    series: FloatArray,
    sums: WindowSums,
    a: IntArray,
    b: IntArray,
    frames: IntArray,
    which: IntArray,
    level_width: int,
    relax: float,
) -> FloatArray:
    la = _level(sums, a - level_width + 1, a)
    lb = _level(sums, b, b + level_width - 1)
    ra, rb = series[a], series[b]
    la = np.where(np.isfinite(la), la, ra)
    lb = np.where(np.isfinite(lb), lb, rb)
    u = (frames - a[which]) / (b[which] - a[which])
    base = la[which] + u * (lb[which] - la[which])
    decay_a = np.exp(-(frames - a[which]) / relax)
    decay_b = np.exp(-(b[which] - frames) / relax)
    return base + (ra - la)[which] * decay_a + (rb - lb)[which] * decay_b


def fill_lane(
    s: FloatArray,
    d: FloatArray,
    z: FloatArray,
    has: BoolArray,
    a: IntArray,
    b: IntArray,
    *,
    velocity_width: int,
    level_width: int,
    relax: float,
    vmax: float,
    amax: float = np.inf,
    sums: tuple[WindowSums, WindowSums, WindowSums] | None = None,
) -> tuple[IntArray, FloatArray, FloatArray, FloatArray]:
    """Fill the gaps ``(a, b)`` along the lane (see the module docstring).

    Parameters
    ----------
    s, d, z
        ``(n,)`` unwrapped ``s``, ``d`` and ``z`` (NaN where unknown).
    has
        ``(n,)`` frames with data (used for the boundary fits).
    a, b
        Gap boundaries: frames with data, ``b > a + 1``.
    velocity_width, level_width
        One-sided windows in frames.
    relax
        Decay of the boundary sway, in frames.
    vmax
        Largest speed, in metres per frame.
    amax
        Largest mean acceleration over a gap, metres per frame squared: a boundary
        velocity differs from the gap's mean velocity by at most ``amax * gap / 2``.
    sums
        Precomputed :class:`WindowSums` of ``s``, ``d`` and ``z`` (with ``has``),
        to save their cost when called many times.

    Returns
    -------
    frames
        Frames inside the gaps.
    s_fill, d_fill, z_fill
        Values at those frames.
    """
    frames, which = gap_frames(a, b)
    if frames.size == 0:
        empty = np.zeros(0)
        return frames, empty, empty, empty
    if sums is None:
        sums = (_sums(s, has), _sums(d, has), _sums(z, has))
    s_sums, d_sums, z_sums = sums
    h = (b - a).astype(np.float64)
    chord = (s[b] - s[a]) / h
    dv = amax * h / 2
    idx = np.flatnonzero(has)
    va = _limit(_slope_left(s_sums, a, velocity_width, idx), chord, vmax, dv)
    vb = _limit(_slope_right(s_sums, b, velocity_width, idx), chord, vmax, dv)
    u = (frames - a[which]) / h[which]
    s_fill = _hermite(u, h[which], s[a][which], s[b][which], va[which], vb[which])
    d_fill = _relaxed_levels(d, d_sums, a, b, frames, which, level_width, relax)
    z_fill = _relaxed_levels(z, z_sums, a, b, frames, which, level_width, relax)
    return frames, s_fill, d_fill, z_fill


def _neighbours(
    s_all: FloatArray, p: int, s_own: FloatArray, ref: IntArray, length: float
) -> tuple[IntArray, IntArray, FloatArray, FloatArray, BoolArray]:
    """Lane neighbours ahead and behind ``p`` at the frames ``ref`` (vectorised).

    Returns the participants ahead and behind, the offsets that carry their ``s``
    into ``p``'s lap (ahead within one lane length in front, behind within one
    behind), and whether any neighbour exists.
    """
    n_part = s_all.shape[1]
    others = np.array([j for j in range(n_part) if j != p], dtype=np.int64)
    if others.size == 0 or ref.size == 0:
        zeros = np.zeros(ref.size, dtype=np.int64)
        return zeros, zeros, np.zeros(ref.size), np.zeros(ref.size), np.zeros(ref.size, bool)
    values = s_all[ref][:, others]
    gap = np.mod(values - s_own[ref][:, None], length)
    finite = np.isfinite(gap)
    ok: BoolArray = np.asarray(finite.any(axis=1), dtype=bool)
    i_ahead = np.argmin(np.where(finite, gap, np.inf), axis=1)
    i_behind = np.argmax(np.where(finite, gap, -np.inf), axis=1)
    rows = np.arange(ref.size)
    ahead, behind = others[i_ahead], others[i_behind]
    k_ahead = s_own[ref] + gap[rows, i_ahead] - values[rows, i_ahead]
    k_behind = s_own[ref] + gap[rows, i_behind] - length - values[rows, i_behind]
    return ahead, behind, k_ahead, k_behind, ok


def fill_neighbours(
    s_all: FloatArray,
    p: int,
    s_own: FloatArray,
    a: IntArray,
    b: IntArray,
    *,
    length: float,
    sides: str = "both",
) -> tuple[IntArray, FloatArray, BoolArray]:
    """``s`` in the gaps ``(a, b)`` from the lane neighbours (paper eq. 6-8).

    Parameters
    ----------
    s_all
        ``(n, n_participants)`` continuous (unwrapped, gap-free) ``s`` of everyone,
        e.g. a first pass; columns that are NaN at a boundary are not neighbours.
    p
        The participant.
    s_own
        ``(n,)`` the participant's unwrapped ``s`` (boundary values).
    a, b
        Gap boundaries; the gap is ``a + 1 .. b - 1``. ``a < 0`` means "no data
        before" and ``b >= n`` "no data after" (trial start and end): the place
        between the neighbours is then held from the other boundary.
    length
        Lane length.
    sides
        ``"both"``, or ``"before"`` / ``"after"`` to use only that boundary (the
        place between the neighbours is held from it).

    Returns
    -------
    frames
        Frames inside the gaps.
    s_fill
        Values at those frames.
    ok
        False where the participant has no neighbour (``s_fill`` NaN).
    """
    n = s_all.shape[0]
    lo = np.maximum(a + 1, 0)
    hi = np.minimum(b - 1, n - 1)
    frames, which = gap_frames(lo - 1, hi + 1)
    use_a = (a >= 0) & (sides != "after")
    use_b = (b < n) & (sides != "before")
    ref = np.clip(np.where(use_a, a, b), 0, n - 1)
    ahead, behind, k_ahead, k_behind, ok = _neighbours(s_all, p, s_own, ref, length)
    ok &= use_a | use_b

    def ratio(frame: IntArray) -> tuple[FloatArray, BoolArray]:
        frame = np.clip(frame, 0, n - 1)
        lead = s_all[frame, ahead] + k_ahead
        follow = s_all[frame, behind] + k_behind
        den = lead - follow
        # The participant must stay between its neighbours (nobody overtakes in a
        # lane); otherwise eq. 6 is meaningless and the lane fill is kept.
        r = (s_own[frame] - follow) / np.where(den > MIN_SPACING, den, 1.0)
        return r, (den > MIN_SPACING) & (r > -0.25) & (r < 1.25)

    r_ref, ok_ref = ratio(ref)
    r_a, ok_a = ratio(a)
    r_b, ok_b = ratio(b)
    ok &= ok_ref & (ok_a | ~use_a) & (ok_b | ~use_b)
    r_a = np.where(use_a, r_a, r_ref)
    r_b = np.where(use_b, r_b, r_ref)
    u = (frames - a[which]) / np.maximum(b - a, 1)[which]
    r = r_a[which] + u * (r_b - r_a)[which]
    lead = s_all[frames, ahead[which]] + k_ahead[which]
    follow = s_all[frames, behind[which]] + k_behind[which]
    s_fill = np.where(ok[which], follow + r * (lead - follow), np.nan)
    return frames, s_fill, np.isfinite(s_fill)


def extend_ends(
    s: FloatArray,
    d: FloatArray,
    z: FloatArray,
    has: BoolArray,
    *,
    velocity_width: int,
    level_width: int,
    relax: float,
    vmax: float,
) -> tuple[IntArray, FloatArray, FloatArray, FloatArray]:
    """Extend the series before its first and after its last sample along the lane.

    ``s`` moves at the lane speed of the nearest ``velocity_width`` frames (bounded by
    ``vmax`` metres per frame); ``d`` and ``z`` relax from the boundary value to the
    boundary level. Never leaves the lane: the result is in lane coordinates.

    Returns
    -------
    frames, s_fill, d_fill, z_fill
        Frames before the first and after the last sample, and their values.
    """
    n = s.size
    idx = np.flatnonzero(has)
    if idx.size == 0:
        empty = np.zeros(0)
        return np.zeros(0, dtype=np.int64), empty, empty, empty
    first, last = int(idx[0]), int(idx[-1])
    head = np.arange(0, first)
    tail = np.arange(last + 1, n)
    out_s: list[FloatArray] = []
    out_d: list[FloatArray] = []
    out_z: list[FloatArray] = []
    s_sums, d_sums, z_sums = _sums(s, has), _sums(d, has), _sums(z, has)
    for frames, edge in ((head, first), (tail, last)):
        at = np.array([edge])
        if edge == first:
            slope = _slope_right(s_sums, at, velocity_width, idx)
        else:
            slope = _slope_left(s_sums, at, velocity_width, idx)
        v = float(np.clip(np.nan_to_num(slope[0]), -vmax, vmax))
        out_s.append(s[edge] + v * (frames - edge))
        llo = edge if edge == first else edge - level_width + 1
        lhi = edge + level_width - 1 if edge == first else edge
        decay = np.exp(-np.abs(frames - edge) / relax)
        for series, sums, out in ((d, d_sums, out_d), (z, z_sums, out_z)):
            level = float(_level(sums, np.array([llo]), np.array([lhi]))[0])
            level = level if np.isfinite(level) else float(series[edge])
            out.append(level + (series[edge] - level) * decay)
    return (
        np.concatenate((head, tail)).astype(np.int64),
        np.concatenate(out_s),
        np.concatenate(out_d),
        np.concatenate(out_z),
    )


def fill_transfer(
    s_all: FloatArray,
    p: int,
    s_own: FloatArray,
    has_own: BoolArray,
    a: IntArray,
    b: IntArray,
    *,
    length: float,
    velocity_width: int,
    vmax: float,
    amax: float = np.inf,
    sides: str = "both",
    own_sums: WindowSums | None = None,
    all_sums: list[WindowSums] | None = None,
) -> tuple[IntArray, FloatArray, BoolArray]:
    """``s`` in the gaps from the participant's own smooth bridge plus its neighbours'.

    The participant's gap is bridged smoothly (cubic Hermite between its boundary
    values and velocities, or with one boundary the boundary speed held); each lane
    neighbour's own motion over the same frames is bridged the same way from *its*
    boundaries, and the mean deviation of the two neighbours (ahead and behind)
    from their bridges, i.e. the speed changes the smooth bridge cannot know, is
    added. Walking in a lane, neighbours slow down and speed up together.

    Parameters
    ----------
    s_all
        ``(n, n_participants)`` gap-free ``s`` of everyone (a first pass).
    p
        The participant.
    s_own, has_own
        The participant's unwrapped ``s`` and its frames with data.
    a, b
        Gap boundaries (as :func:`fill_neighbours`; ``a < 0``/``b >= n`` for ends).
    length
        Lane length.
    velocity_width
        One-sided velocity window, frames.
    vmax
        Largest speed, metres per frame.
    amax
        Largest mean acceleration over a gap (see :func:`fill_lane`).
    sides
        ``"both"``, ``"before"`` or ``"after"`` (which boundaries to use).
    own_sums, all_sums
        Precomputed :class:`WindowSums` of ``s_own`` (with ``has_own``) and of every
        column of ``s_all`` (weight 1), to save their cost.

    Returns
    -------
    frames, s_fill, ok
        As :func:`fill_neighbours`.
    """
    n, n_part = s_all.shape
    lo = np.maximum(a + 1, 0)
    hi = np.minimum(b - 1, n - 1)
    frames, which = gap_frames(lo - 1, hi + 1)
    s_fill = np.full(frames.size, np.nan)
    others = np.array([j for j in range(n_part) if j != p], dtype=np.int64)
    if others.size == 0 or frames.size == 0:
        return frames, s_fill, np.zeros(frames.size, dtype=bool)
    use_a = (a >= 0) & (sides != "after")
    use_b = (b < n) & (sides != "before")
    every = np.arange(n)

    def bridge(series: FloatArray, sums: WindowSums, idx: IntArray) -> FloatArray:
        a_c, b_c = np.clip(a, 0, n - 1), np.clip(b, 0, n - 1)
        va = _slope_left(sums, a_c, velocity_width, idx)
        vb = _slope_right(sums, b_c, velocity_width, idx)
        pa, pb = series[a_c], series[b_c]
        both = use_a & use_b
        h = np.maximum(b - a, 1).astype(np.float64)
        chord = np.where(both, (pb - pa) / h, 0.0)
        dv = amax * h / 2
        va_l = np.where(both, _limit(va, chord, vmax, dv), np.clip(np.nan_to_num(va), -vmax, vmax))
        vb_l = np.where(both, _limit(vb, chord, vmax, dv), np.clip(np.nan_to_num(vb), -vmax, vmax))
        u = (frames - a[which]) / h[which]
        smooth = _hermite(u, h[which], pa[which], pb[which], va_l[which], vb_l[which])
        from_a = pa[which] + va_l[which] * (frames - a[which])
        from_b = pb[which] + vb_l[which] * (frames - b[which])
        return np.where(both[which], smooth, np.where(use_a[which], from_a, from_b))

    own = bridge(
        s_own, own_sums if own_sums is not None else _sums(s_own, has_own), np.flatnonzero(has_own)
    )
    ref = np.clip(np.where(use_a, a, b), 0, n - 1)
    ahead, behind, _, _, ok = _neighbours(s_all, p, s_own, ref, length)
    ok &= use_a | use_b
    deviation = np.zeros(frames.size)
    for j in np.unique(np.concatenate((ahead[ok], behind[ok]))):
        column = s_all[:, j]
        if not np.isfinite(column).all():
            ok &= (ahead != j) & (behind != j)
            continue
        sums_j = all_sums[j] if all_sums is not None else _sums(column, np.isfinite(column))
        dev = column[frames] - bridge(column, sums_j, every)
        deviation += 0.5 * dev * (ahead[which] == j) + 0.5 * dev * (behind[which] == j)
    s_fill = np.where(ok[which], own + deviation, np.nan)
    return frames, s_fill, np.isfinite(s_fill)
