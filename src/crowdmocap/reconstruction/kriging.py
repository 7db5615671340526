"""Kriging (Gaussian-process) interpolation of a participant's series across gaps.

A participant's series in lane coordinates (the sway across the lane ``d``, the
step-to-step surges along it in ``s``) is a slow, nearly periodic oscillation
that a straight line across a gap of a stride or two misses entirely. Treated
as a stationary Gaussian process, its best linear predictor inside a gap from
the data on both sides follows that oscillation, and the covariance it needs
is estimated from the participant's own data.

* :func:`autocovariance`: the participant's own autocovariance (biased, so
  positive semi-definite) from a complete series.
* :func:`krige_gaps`: universal kriging (a linear trend, or a constant mean for
  one-sided data at the trial ends) of every gap at once, with that covariance
  plus a white-noise nugget.

The lane fillers (:func:`~crowdmocap.reconstruction.lane_fill.fill_lane`,
:func:`~crowdmocap.reconstruction.lane_fill.extend_ends`) use these to bridge
``d`` and short gaps in ``s``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from crowdmocap.reconstruction.gaps import gap_frames

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

#: At most this many prediction nodes per gap in :func:`krige_gaps` (longer gaps
#: get sparser nodes).
KRIGE_MAX_NODES = 64

__all__ = ["KRIGE_MAX_NODES", "autocovariance", "krige_gaps"]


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

    # Lags between data frames are whole frames: look them up (np.interp returns the
    # table value itself at its nodes, and 0 beyond its end).
    table = np.append(np.asarray(covariance, dtype=np.float64), 0.0)
    lags = np.minimum(np.abs(cand[:, :, None] - cand[:, None, :]), covariance.size)
    both = valid[:, :, None] & valid[:, None, :]
    big = np.where(both, table[lags], 0.0)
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
