"""Filling gaps and trial ends along the lane, in lane coordinates ``(s, d, z)``.

All functions work on one participant's series (frames first, NaN where unknown)
and handle every gap at once with array operations.

* :func:`unwrap_along_lane`: unwrap ``s`` across gaps using the walking speed, so
  that a long gap is not taken as a jump of a lap.
* :func:`fill_lane`: a cubic Hermite curve in ``s`` between the gap's boundary
  values, with the boundary velocities of one-sided linear fits (slopes limited as
  in PCHIP, so the curve never runs backwards), kriged instead in short gaps (the
  step-to-step surges); ``z`` moves linearly between the boundary *levels* (means
  over about one stride) while the boundary deviation from that level decays with
  ``relax_s``; ``d`` (across the lane) is kriged: its gait sway is a slow
  oscillation (about half the step frequency) that a straight line across a gap of
  a stride or two misses entirely, while the participant's own measured
  autocovariance predicts it.
* :func:`extend_ends`: before the first and after the last sample: the lane speed
  of the nearest second of data held (bounded), ``z`` at its level, ``d`` kriged
  from the one side (the sway fading to the level).

Elsewhere: the kriging itself (:func:`~crowdmocap.reconstruction.kriging.krige_gaps`,
:func:`~crowdmocap.reconstruction.kriging.autocovariance`) in
:mod:`~crowdmocap.reconstruction.kriging`; the gap indexing in
:mod:`~crowdmocap.reconstruction.gaps`; the fills from the lane neighbours
(the paper's eq. 6-8, the delayed transfer) in
:mod:`~crowdmocap.reconstruction.neighbour_fill`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from crowdmocap.errors import ConfigError
from crowdmocap.reconstruction._windows import WindowSums
from crowdmocap.reconstruction.gaps import find_gaps, gap_frames
from crowdmocap.reconstruction.kriging import autocovariance, krige_gaps

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

#: Kriging of ``d``: noise (m) of the measured across-lane position (the nugget).
ACROSS_NOISE = 0.005
#: ... data used each side of a gap, in level widths (about 2.2 s by default) ...
KRIGE_WINDOW = 4
#: ... and nodes per level width (the prediction is linear between nodes).
KRIGE_NODES = 6
#: Ways to bridge ``d`` in :func:`fill_lane`.
ACROSS_METHODS: tuple[str, ...] = ("krige", "linear")
#: Ways to bridge ``s`` in :func:`fill_lane`.
ALONG_METHODS: tuple[str, ...] = ("krige", "hermite")
#: Kriging of ``s``: noise (m) of the measured position along the lane ...
ALONG_NOISE = 0.003
#: ... and the width of the moving mean removed before its covariance, in windows.
ALONG_DETREND = 3

__all__ = [
    "ACROSS_METHODS",
    "ALONG_METHODS",
    "extend_ends",
    "fill_lane",
    "unwrap_along_lane",
]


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


def _kriged_across(
    d: FloatArray,
    has: BoolArray,
    a: IntArray,
    b: IntArray,
    frames: IntArray,
    which: IntArray,
    linear: FloatArray,
    *,
    level_width: int,
    relax: float,
    noise: float,
) -> FloatArray:
    """``d`` in the gaps by kriging, continuous with the boundary values.

    See :func:`~crowdmocap.reconstruction.kriging.krige_gaps`. The
    covariance is the participant's own, over its span of data with the gaps
    bridged linearly (``linear``).
    """
    complete = _complete(d, has, frames, linear)
    window = KRIGE_WINDOW * level_width
    step = max(1, round(level_width / KRIGE_NODES))
    max_lag = int((b - a).max()) + 2 * window + 1
    covariance = autocovariance(complete, max_lag)
    _, kriged = krige_gaps(
        d, has, a, b, covariance, window=window, step=step, noise=noise, relax=relax
    )
    return kriged


def _complete(
    series: FloatArray, has: BoolArray, frames: IntArray, bridge: FloatArray
) -> FloatArray:
    """The series over its span of data with ``bridge`` at ``frames`` (rest interpolated)."""
    idx = np.flatnonzero(has)
    out = np.where(has, series, np.nan)
    out[frames] = bridge
    out = out[idx[0] : idx[-1] + 1]
    ok = np.isfinite(out)
    if not ok.all():
        out = np.interp(np.arange(out.size), np.flatnonzero(ok), out[ok])
    return out


def _kriged_along(
    s: FloatArray,
    has: BoolArray,
    a: IntArray,
    b: IntArray,
    which: IntArray,
    frames: IntArray,
    hermite: FloatArray,
    *,
    level_width: int,
    relax: float,
) -> FloatArray:
    """``s`` in the short gaps by kriging, blended into the Hermite curve.

    See :func:`~crowdmocap.reconstruction.kriging.krige_gaps`. The
    covariance is that of the participant's ``s`` minus its moving mean (the
    step-to-step surges of the gait and the short speed changes). Gaps up to half
    the kriging window use the kriging alone, gaps from a whole window on the
    Hermite curve alone (with boundary velocities it knows the longer trends),
    linearly in between.
    """
    window = KRIGE_WINDOW * level_width
    h = b - a
    weight = np.clip(2.0 * (window - h) / window, 0.0, 1.0)
    short = weight > 0
    if not short.any():
        return hermite
    complete = _complete(s, has, frames, hermite)
    # Only where the moving mean is complete (padding would bend the trend at the ends).
    width = max(1, min(ALONG_DETREND * window, complete.size // 3))
    run = np.concatenate(([0.0], np.cumsum(complete)))
    trend = (run[width:] - run[:-width]) / width
    start = width // 2
    residual = complete[start : start + trend.size] - trend
    covariance = autocovariance(residual, int(h[short].max()) + 2 * window + 1)
    _, kriged = krige_gaps(
        s, has, a[short], b[short], covariance,
        window=window, step=max(1, round(level_width / KRIGE_NODES)),
        noise=ALONG_NOISE, relax=relax,
    )  # fmt: skip
    out = hermite.copy()
    inside = short[which]
    w = weight[which][inside]
    out[inside] = w * kriged + (1 - w) * hermite[inside]
    return out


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
    across: str = "krige",
    noise: float = ACROSS_NOISE,
    along: str = "krige",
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
    across
        ``"krige"`` (default): ``d`` by
        :func:`~crowdmocap.reconstruction.kriging.krige_gaps` with the
        participant's own autocovariance (over its span of data, gaps bridged
        linearly), about
        ``4 * level_width`` frames of data each side; ``"linear"``: between the
        boundary levels with the boundary sway relaxing, as ``z``.
    noise
        Measurement noise (m) of ``d`` assumed by the kriging.
    along
        ``"krige"`` (default): ``s`` in gaps shorter than the kriging window kriged
        too (the covariance of ``s`` minus its moving mean), blended into the
        Hermite curve as the gap grows (see :func:`_kriged_along`); ``"hermite"``:
        the Hermite curve alone.

    Returns
    -------
    frames
        Frames inside the gaps.
    s_fill, d_fill, z_fill
        Values at those frames.

    Raises
    ------
    ConfigError
        For an unknown ``across`` or ``along``.
    """
    if across not in ACROSS_METHODS or along not in ALONG_METHODS:
        raise ConfigError(
            f"Expected across in {ACROSS_METHODS} and along in {ALONG_METHODS}, but got "
            f"{across!r} and {along!r}.",
            hint="use the defaults 'krige' (or 'linear' / 'hermite' for the plain bridges)",
        )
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
    if along == "krige":
        s_fill = _kriged_along(
            s, has, a, b, which, frames, s_fill, level_width=level_width, relax=relax
        )
    d_fill = _relaxed_levels(d, d_sums, a, b, frames, which, level_width, relax)
    if across == "krige":
        d_fill = _kriged_across(
            d, has, a, b, frames, which, d_fill, level_width=level_width, relax=relax, noise=noise
        )
    z_fill = _relaxed_levels(z, z_sums, a, b, frames, which, level_width, relax)
    return frames, s_fill, d_fill, z_fill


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
    across: str = "krige",
    noise: float = ACROSS_NOISE,
) -> tuple[IntArray, FloatArray, FloatArray, FloatArray]:
    """Extend the series before its first and after its last sample along the lane.

    ``s`` moves at the lane speed of the nearest ``velocity_width`` frames (bounded by
    ``vmax`` metres per frame); ``z`` relaxes from the boundary value to the boundary
    level, and so does ``d`` with ``across="linear"``; by default ``d`` is kriged
    from the one side with data
    (:func:`~crowdmocap.reconstruction.kriging.krige_gaps` with a constant mean, the
    participant's own autocovariance), so that the sway goes on and fades to the
    mean of the nearest ``4 * level_width`` frames. Never leaves the lane: the
    result is in lane coordinates.

    Returns
    -------
    frames, s_fill, d_fill, z_fill
        Frames before the first and after the last sample, and their values.

    Raises
    ------
    ConfigError
        For an unknown ``across``.
    """
    if across not in ACROSS_METHODS:
        raise ConfigError(
            f"Expected across in {ACROSS_METHODS}, but got {across!r}.",
            hint="use 'krige' (default) or 'linear'",
        )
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
    d_out = np.concatenate(out_d)
    if across == "krige" and idx.size >= 2 and (head.size or tail.size):
        a = np.array([-1] * bool(head.size) + [last] * bool(tail.size), dtype=np.int64)
        b = np.array([first] * bool(head.size) + [n] * bool(tail.size), dtype=np.int64)
        window = KRIGE_WINDOW * level_width
        complete = np.interp(np.arange(first, last + 1), idx, d[idx])
        covariance = autocovariance(complete, int((b - a).max()) + 2 * window + 1)
        _, d_out = krige_gaps(
            d, has, a, b, covariance, window=window, step=max(1, round(level_width / KRIGE_NODES)),
            noise=noise, relax=relax, trend=False,
        )  # fmt: skip
    return (
        np.concatenate((head, tail)).astype(np.int64),
        np.concatenate(out_s),
        d_out,
        np.concatenate(out_z),
    )
