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
* :func:`krige_gaps`: the best linear predictor of a stationary series (with a
  linear trend) inside gaps from the data on both sides (universal kriging), with
  the covariance of :func:`autocovariance`.
* :func:`fill_neighbours`: the paper's eq. 6-8 (the participant's place between its
  lane neighbours, linear in time across the gap); with one boundary only (trial
  ends) the place is held.
* :func:`fill_transfer`: the leader's motion of :func:`wave_delay` frames before and
  the follower's of as many frames after (stop-and-go waves run backwards through a
  single file), blended with the own Hermite bridge.
* :func:`extend_ends`: before the first and after the last sample: the lane speed
  of the nearest second of data held (bounded), ``z`` at its level, ``d`` kriged
  from the one side (the sway fading to the level).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from crowdmocap.errors import ConfigError
from crowdmocap.reconstruction._windows import WindowSums

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

#: Smallest distance (m) between the neighbours ahead and behind for eq. 6-8.
MIN_SPACING = 0.2
#: Kriging of ``d``: noise (m) of the measured across-lane position (the nugget).
ACROSS_NOISE = 0.005
#: ... data used each side of a gap, in level widths (about 2.2 s by default) ...
KRIGE_WINDOW = 4
#: ... and nodes per level width (the prediction is linear between nodes).
KRIGE_NODES = 6
#: ... and at most this many nodes per gap (longer gaps get sparser nodes).
KRIGE_MAX_NODES = 64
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
    "autocovariance",
    "extend_ends",
    "fill_lane",
    "fill_neighbours",
    "fill_transfer",
    "find_gaps",
    "gap_frames",
    "krige_gaps",
    "unwrap_along_lane",
    "wave_delay",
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


def autocovariance(series: FloatArray, max_lag: int) -> FloatArray:
    """Autocovariance of a complete series at lags ``0..max_lag`` frames.

    The biased estimator (sum over the overlap divided by the series length) of the
    series minus its mean: it is positive semi-definite, so any covariance matrix
    built from it is a valid one, and it decays to 0 at the series length.

    Parameters
    ----------
    series
        ``(n,)`` values, no NaN.
    max_lag
        Largest lag returned (lags at or beyond ``n`` are 0).

    Returns
    -------
    FloatArray
        ``(max_lag + 1,)`` covariances.
    """
    x = np.asarray(series, dtype=np.float64)
    n = x.size
    out = np.zeros(max_lag + 1)
    if n == 0:
        return out
    x = x - x.mean()
    size = 1 << int(np.ceil(np.log2(max(2 * n, 2))))
    spectrum = np.fft.rfft(x, size)
    acf = np.fft.irfft(spectrum * np.conj(spectrum), size)[:n] / n
    out[: min(n, max_lag + 1)] = acf[: max_lag + 1]
    return out


def krige_gaps(
    y: FloatArray,
    has: BoolArray,
    a: IntArray,
    b: IntArray,
    covariance: FloatArray,
    *,
    window: int,
    step: int,
    noise: float,
    relax: float = 0.0,
    trend: bool = True,
    max_nodes: int = KRIGE_MAX_NODES,
) -> tuple[IntArray, FloatArray]:
    """Fill the gaps ``(a, b)`` of ``y`` by universal kriging (linear trend).

    Every gap is predicted from the samples every ``step`` frames within ``window``
    frames before ``a`` and after ``b`` (frames without data are left out), as the
    best linear unbiased predictor of a process with a linear trend and the given
    stationary covariance plus white noise ``noise``. Short gaps thus follow the
    oscillation seen on both sides, long ones relax to the trend in their middle.
    The prediction is made at up to ``max_nodes`` evenly spaced nodes per gap (about
    ``step`` apart) and is linear between them. All gaps are solved at once.

    Parameters
    ----------
    y
        ``(n,)`` series (NaN or anything where ``has`` is False).
    has
        ``(n,)`` frames with data; ``a`` and ``b`` must have data.
    a, b
        Gap boundaries, ``b > a + 1``; ``a = -1`` (no data before) or ``b = n`` (no
        data after) predict the trial ends from one side (then use ``trend=False``).
    covariance
        Covariance at lags ``0, 1, ...`` frames (0 beyond its end), e.g. from
        :func:`autocovariance`.
    window, step
        Frames of data used each side, and their spacing.
    noise
        Standard deviation of the measurement noise (same unit as ``y``), > 0.
    relax
        With ``relax > 0`` (frames), the difference between the measured boundary
        values and the (smoothed) prediction there is added back, decaying with
        ``relax``, so that the fill joins the data continuously.
    trend
        A linear trend (True) or a constant mean (False, for one-sided data: far from
        the data the prediction relaxes to the mean of the data used).
    max_nodes
        Largest number of prediction nodes per gap.

    Returns
    -------
    frames
        Frames inside the gaps.
    values
        Predicted values there.
    """
    frames, which = gap_frames(a, b)
    if frames.size == 0:
        return frames, np.zeros(0)
    n = y.size
    step = max(1, int(step))
    h = (b - a).astype(np.float64)
    offsets = np.arange(0, max(int(window), 0) + 1, step)
    cand = np.concatenate((a[:, None] - offsets[::-1][None, :], b[:, None] + offsets[None, :]), 1)
    clipped = np.clip(cand, 0, n - 1)
    valid = (cand >= 0) & (cand < n) & has[clipped]
    values = np.where(valid, y[clipped], 0.0)
    m = cand.shape[1]
    n_nodes = np.clip(np.ceil(h / step), 1, max(1, max_nodes)).astype(np.int64)
    k = np.arange(int(n_nodes.max()) + 1)
    nodes = a[:, None] + np.minimum(k[None, :], n_nodes[:, None]) * (h / n_nodes)[:, None]

    def cov(lag: FloatArray) -> FloatArray:
        return np.interp(np.abs(lag), np.arange(covariance.size), covariance, right=0.0)

    both = valid[:, :, None] & valid[:, None, :]
    big = np.where(both, cov(cand[:, :, None] - cand[:, None, :]), 0.0)
    diagonal = np.where(valid, max(noise, 1e-9) ** 2, 1.0)
    big[:, np.arange(m), np.arange(m)] += diagonal
    centre = 0.5 * (a + b).astype(np.float64)
    scale = 0.5 * h + max(int(window), 1)
    t_cand = np.where(valid, (cand - centre[:, None]) / scale[:, None], 0.0)
    t_node = (nodes - centre[:, None]) / scale[:, None]
    n_trend = 2 if trend else 1
    system = np.zeros((a.size, m + n_trend, m + n_trend))
    system[:, :m, :m] = big
    system[:, :m, m] = valid
    system[:, m, :m] = valid
    rhs = np.empty((a.size, m + n_trend, k.size))
    rhs[:, :m] = np.where(valid[:, :, None], cov(cand[:, :, None] - nodes[:, None, :]), 0.0)
    rhs[:, m] = 1.0
    if trend:
        system[:, :m, m + 1] = t_cand
        system[:, m + 1, :m] = t_cand
        rhs[:, m + 1] = t_node
    weights = np.linalg.solve(system, rhs)[:, :m]
    predicted = np.einsum("gm,gmk->gk", values, weights)
    u = (frames - a[which]) / h[which] * n_nodes[which]
    k0 = np.minimum(np.floor(u).astype(np.int64), n_nodes[which] - 1)
    frac = u - k0
    out = predicted[which, k0] * (1 - frac) + predicted[which, k0 + 1] * frac
    if relax > 0:
        miss_a = np.where(a >= 0, y[np.clip(a, 0, n - 1)] - predicted[:, 0], 0.0)
        last = predicted[np.arange(a.size), n_nodes]
        miss_b = np.where(b < n, y[np.clip(b, 0, n - 1)] - last, 0.0)
        out += miss_a[which] * np.exp(-(frames - a[which]) / relax)
        out += miss_b[which] * np.exp(-(b[which] - frames) / relax)
    return frames, out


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
    """``d`` in the gaps by :func:`krige_gaps`, continuous with the boundary values.

    The covariance is the participant's own, over its span of data with the gaps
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
    """``s`` in the short gaps by :func:`krige_gaps`, blended into the Hermite curve.

    The covariance is that of the participant's ``s`` minus its moving mean (the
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
        ``"krige"`` (default): ``d`` by :func:`krige_gaps` with the participant's own
        autocovariance (over its span of data, gaps bridged linearly), about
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


#: With ``known``, neighbours are the participants with data on at least this
#: share of the frames to bridge (where any such participant exists).
KNOWN_SHARE = 0.2


def _neighbours(
    s_all: FloatArray,
    p: int,
    s_own: FloatArray,
    ref: IntArray,
    length: float,
    known: BoolArray | None = None,
    span: tuple[IntArray, IntArray] | None = None,
) -> tuple[IntArray, IntArray, FloatArray, FloatArray, BoolArray]:
    """Lane neighbours ahead and behind ``p`` at the frames ``ref`` (vectorised).

    Returns the participants ahead and behind, the offsets that carry their ``s``
    into ``p``'s lap (ahead within one lane length in front, behind within one
    behind), and whether any neighbour exists. With ``known`` (``(n, n_part)``
    frames whose ``s_all`` is measured or already well bridged) and ``span`` (first
    and last frame to bridge, per row of ``ref``), participants known on less than
    :data:`KNOWN_SHARE` of the span are passed over: two lane neighbours missing at
    once would otherwise each follow the other's rough first pass.
    """
    n_part = s_all.shape[1]
    others = np.array([j for j in range(n_part) if j != p], dtype=np.int64)
    if others.size == 0 or ref.size == 0:
        zeros = np.zeros(ref.size, dtype=np.int64)
        return zeros, zeros, np.zeros(ref.size), np.zeros(ref.size), np.zeros(ref.size, bool)
    values = s_all[ref][:, others]
    gap = np.mod(values - s_own[ref][:, None], length)
    finite = np.isfinite(gap)
    if known is not None and span is not None:
        n = known.shape[0]
        first = np.clip(span[0], 0, n - 1)
        last = np.clip(span[1], first, n - 1)
        counts = np.cumsum(known, axis=0, dtype=np.float64)
        cum: FloatArray = np.concatenate((np.zeros((1, n_part)), counts))[:, others]
        size = (last - first + 1).astype(np.float64)
        share = (cum[last + 1] - cum[first]) / size[:, None]
        seen = finite & (share >= KNOWN_SHARE)
        finite = np.where(seen.any(axis=1, keepdims=True), seen, finite)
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
    known: BoolArray | None = None,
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
    known
        ``(n, n_participants)`` frames where ``s_all`` is measured (or bridged
        already): neighbours known on too little of the gap are passed over (see
        :data:`KNOWN_SHARE`). None: the nearest, whatever they are.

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
    ahead, behind, k_ahead, k_behind, ok = _neighbours(
        s_all, p, s_own, ref, length, known, (lo, hi)
    )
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
    across: str = "krige",
    noise: float = ACROSS_NOISE,
) -> tuple[IntArray, FloatArray, FloatArray, FloatArray]:
    """Extend the series before its first and after its last sample along the lane.

    ``s`` moves at the lane speed of the nearest ``velocity_width`` frames (bounded by
    ``vmax`` metres per frame); ``z`` relaxes from the boundary value to the boundary
    level, and so does ``d`` with ``across="linear"``; by default ``d`` is kriged
    from the one side with data (:func:`krige_gaps` with a constant mean, the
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


def wave_delay(s_all: FloatArray, *, length: float, max_lag: int, smooth: int) -> int:
    """Delay (frames) with which a participant repeats its leader's speed changes.

    Walking single file, stop-and-go waves run backwards through the line: each
    participant slows down and speeds up about a reaction time after the one in
    front. The delay is the lag in ``0..max_lag`` that maximises the covariance of
    every participant's lane speed with its leader's speed that much earlier.

    Parameters
    ----------
    s_all
        ``(n, n_participants)`` gap-free unwrapped ``s`` (columns with NaN ignored).
    length
        Lane length.
    max_lag
        Largest delay tried, frames.
    smooth
        Width (frames) of the moving mean applied to the speeds (gait removed).

    Returns
    -------
    int
        The delay; 0 with fewer than two participants or too short a series.
    """
    n = s_all.shape[0]
    cols = np.flatnonzero(np.isfinite(s_all).all(axis=0))
    if cols.size < 2 or n < 2 * max_lag + 4:
        return 0
    s_ok = s_all[:, cols]
    speed = np.diff(s_ok, axis=0)
    width = max(1, min(int(smooth), speed.shape[0]))
    run = np.cumsum(np.vstack((np.zeros((1, cols.size)), speed)), axis=0)
    speed = (run[width:] - run[:-width]) / width
    direction = 1.0 if np.mean(s_ok[-1] - s_ok[0]) >= 0 else -1.0
    order = np.argsort(np.mod(direction * s_ok[n // 2], length))
    leader = np.roll(order, -1)
    m = speed.shape[0]
    if m < 2 * max_lag + 2:
        return 0
    every = max(1, width // 8)  # smoothed speeds: a sparse sample of frames suffices
    x = speed[max_lag:m:every, order]
    x = x - x.mean(axis=0)
    lags = np.arange(0, max_lag + 1, max(1, max_lag // 40))
    score = np.empty(lags.size)
    for i, lag in enumerate(lags.tolist()):
        y = speed[max_lag - lag : m - lag : every, leader]
        score[i] = float(np.mean(x * (y - y.mean(axis=0))))
    return int(lags[int(np.argmax(score))])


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
    delay: int | None = None,
    weight: float = 0.5,
    known: BoolArray | None = None,
) -> tuple[IntArray, FloatArray, BoolArray]:
    """``s`` in the gaps from the lane neighbours' motion, delayed, and the own bridge.

    Walking single file, a participant repeats its leader's speed changes
    ``delay`` frames later, and its follower repeats them ``delay`` frames later
    still (:func:`wave_delay`). So across a gap the participant follows the leader's
    ``s`` of ``delay`` frames before and the follower's of ``delay`` frames after,
    each plus an offset that moves linearly from its value at one boundary to its
    value at the other (held with one boundary only, at the trial ends); the mean of
    the two is blended (``weight``) with the participant's own smooth bridge (cubic
    Hermite between its boundary values and velocities, or with one boundary the
    boundary speed held).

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
    own_sums
        Precomputed :class:`WindowSums` of ``s_own`` (with ``has_own``).
    all_sums
        Unused (kept for the former signature).
    delay
        Frames of the wave delay; None estimates it from ``s_all`` with
        :func:`wave_delay` (lags up to ``4 * velocity_width``).
    weight
        Share of the neighbours' prediction (the rest is the own bridge).
    known
        As for :func:`fill_neighbours`.

    Returns
    -------
    frames, s_fill, ok
        As :func:`fill_neighbours`.
    """
    del all_sums
    n, n_part = s_all.shape
    lo = np.maximum(a + 1, 0)
    hi = np.minimum(b - 1, n - 1)
    frames, which = gap_frames(lo - 1, hi + 1)
    s_fill = np.full(frames.size, np.nan)
    if n_part < 2 or frames.size == 0:
        return frames, s_fill, np.zeros(frames.size, dtype=bool)
    if delay is None:
        delay = wave_delay(s_all, length=length, max_lag=4 * velocity_width, smooth=velocity_width)
    use_a = (a >= 0) & (sides != "after")
    use_b = (b < n) & (sides != "before")
    a_c, b_c = np.clip(a, 0, n - 1), np.clip(b, 0, n - 1)
    h = np.maximum(b - a, 1).astype(np.float64)

    sums = own_sums if own_sums is not None else _sums(s_own, has_own)
    idx = np.flatnonzero(has_own)
    va = _slope_left(sums, a_c, velocity_width, idx)
    vb = _slope_right(sums, b_c, velocity_width, idx)
    pa, pb = s_own[a_c], s_own[b_c]
    both = use_a & use_b
    chord = np.where(both, (pb - pa) / h, 0.0)
    dv = amax * h / 2
    va_l = np.where(both, _limit(va, chord, vmax, dv), np.clip(np.nan_to_num(va), -vmax, vmax))
    vb_l = np.where(both, _limit(vb, chord, vmax, dv), np.clip(np.nan_to_num(vb), -vmax, vmax))
    u = (frames - a[which]) / h[which]
    smooth = _hermite(u, h[which], pa[which], pb[which], va_l[which], vb_l[which])
    from_a = pa[which] + va_l[which] * (frames - a[which])
    from_b = pb[which] + vb_l[which] * (frames - b[which])
    own = np.where(both[which], smooth, np.where(use_a[which], from_a, from_b))

    ref = np.clip(np.where(use_a, a, b), 0, n - 1)
    ahead, behind, _, _, ok = _neighbours(s_all, p, s_own, ref, length, known, (lo, hi))
    ok &= use_a | use_b
    direction = 1 if np.nanmean(s_all[-1] - s_all[0]) >= 0 else -1
    total = np.zeros(frames.size)
    count = np.zeros(frames.size)
    # The lane offsets between the two need no laps: only their changes matter. A
    # neighbour's shifted frame outside the trial (near its ends) is not known.
    for mate, shift in ((ahead, -direction * delay), (behind, direction * delay)):
        off_a = pa - s_all[np.clip(a_c + shift, 0, n - 1), mate]
        off_b = pb - s_all[np.clip(b_c + shift, 0, n - 1), mate]
        off_a, off_b = np.where(use_a, off_a, off_b), np.where(use_b, off_b, off_a)
        shifted = frames + shift
        moved = s_all[np.clip(shifted, 0, n - 1), mate[which]]
        guess = moved + off_a[which] + u * (off_b - off_a)[which]
        known = (shifted >= 0) & (shifted < n) & np.isfinite(guess)
        total += np.where(known, guess, 0.0)
        count += known
    neighbours = total / np.maximum(count, 1)
    share = np.where(count > 0, weight, 0.0)
    s_fill = np.where(ok[which], share * neighbours + (1 - share) * own, np.nan)
    return frames, s_fill, np.isfinite(s_fill)
