"""Weighted polynomial least squares over many frame windows at once.

A local fit of a constant or a line to samples ``y_f`` (weight ``w_f``) over the
frames ``lo..hi`` around a centre ``t`` needs only the windowed sums of ``w``,
``w (f - t)``, ``w (f - t)^2``, ``w y`` and ``w (f - t) y``. Cumulative sums give every
window's sums in O(1), so fits at every frame are a few vectorised array operations.
Frame numbers (not seconds) keep the cumulative sums exact for integer weights.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


class WindowSums:
    """Cumulative sums of weighted samples along frames.

    Parameters
    ----------
    weight
        ``(n,)`` non-negative weight of each frame (0 where there is no sample).
    value
        ``(n, k)`` weighted *sum* of the samples of each frame (``sum w_j y_j``; 0
        where the weight is 0).
    """

    def __init__(self, weight: FloatArray, value: FloatArray) -> None:
        weight = np.asarray(weight, dtype=np.float64)
        value = np.asarray(value, dtype=np.float64).reshape(weight.size, -1)
        frames = np.arange(weight.size, dtype=np.float64)
        zero = np.zeros(1)
        self.n = weight.size
        self.w0 = np.concatenate((zero, np.cumsum(weight)))
        self.w1 = np.concatenate((zero, np.cumsum(weight * frames)))
        self.w2 = np.concatenate((zero, np.cumsum(weight * frames * frames)))
        zeros = np.zeros((1, value.shape[1]))
        self.y0 = np.concatenate((zeros, np.cumsum(value, axis=0)))
        self.y1 = np.concatenate((zeros, np.cumsum(value * frames[:, None], axis=0)))

    def count(self, lo: IntArray, hi: IntArray) -> FloatArray:
        """Total weight over frames ``lo..hi`` (inclusive, clipped to the series)."""
        lo_c = np.clip(lo, 0, self.n)
        hi_c = np.clip(np.asarray(hi) + 1, 0, self.n)
        return np.where(hi_c > lo_c, self.w0[hi_c] - self.w0[np.minimum(lo_c, hi_c)], 0.0)

    def fit(
        self,
        lo: IntArray,
        hi: IntArray,
        centre: FloatArray,
        n_coefficients: tuple[int, ...] | int = 2,
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Fit a constant or a line over each window and evaluate it at its centre.

        Parameters
        ----------
        lo, hi
            ``(m,)`` first and last frame of each window (inclusive, clipped).
        centre
            ``(m,)`` frame at which each fit is evaluated.
        n_coefficients
            Coefficients per value column: 1 (constant) or 2 (line); a line with
            fewer than two distinct frames of data falls back to a constant.

        Returns
        -------
        value
            ``(m, k)`` fitted value at the centre, NaN where the window is empty.
        slope
            ``(m, k)`` fitted slope per frame (0 for constants), NaN where empty.
        weight
            ``(m,)`` total weight in each window.
        """
        lo_c = np.clip(np.asarray(lo), 0, self.n)
        hi_c = np.clip(np.asarray(hi) + 1, lo_c, self.n)
        t = np.asarray(centre, dtype=np.float64)
        s0 = self.w0[hi_c] - self.w0[lo_c]
        m1 = self.w1[hi_c] - self.w1[lo_c]
        m2 = self.w2[hi_c] - self.w2[lo_c]
        s1 = m1 - t * s0
        s2 = m2 - 2 * t * m1 + t * t * s0
        y0 = self.y0[hi_c] - self.y0[lo_c]
        y1 = (self.y1[hi_c] - self.y1[lo_c]) - t[:, None] * y0
        k = y0.shape[1]
        ncoef = np.broadcast_to(np.asarray(n_coefficients), (k,))
        with np.errstate(divide="ignore", invalid="ignore"):
            constant = y0 / s0[:, None]
            det = s0 * s2 - s1 * s1
            good = det > 1e-9 * np.maximum(s0 * s0, 1.0)
            safe = np.where(good, det, 1.0)
            intercept = (s2[:, None] * y0 - s1[:, None] * y1) / safe[:, None]
            slope = (s0[:, None] * y1 - s1[:, None] * y0) / safe[:, None]
        linear = (ncoef == 2)[None, :] & good[:, None]
        value = np.where(linear, intercept, constant)
        slope = np.where(linear, slope, 0.0)
        empty = s0 <= 0
        value[empty] = np.nan
        slope[empty] = np.nan
        return value, slope, s0
