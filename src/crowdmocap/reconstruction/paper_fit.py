"""The paper's local polynomial least squares with the adaptive window (section 3.3).

Eq. 4, ``Z_i(t) = X(t) + R_z(alpha(t)) L_i``, with the skeleton ``L_i`` and the
orientation known, is linear in ``X`` and decouples by axis: every measurement gives
a *marker-implied centre* ``c = Z_i - R_z(alpha) L_i``, and the fit of eq. 5 (a
polynomial of ``N_k`` coefficients per axis over the window ``[t - T/2, t + T/2]``)
is an ordinary least squares fit to those centres. Its value at ``t' = 0`` is the
estimate. The fit at every frame comes from windowed sums (:mod:`._windows`).

Window: ``T`` starts at ``T0`` and grows by ``T0`` until the window holds at least
``factor * max(N_k)`` measurements and data on both sides of ``t``. Where ``T(t)``
jumps it is overestimated on the side of the smaller value (the half-width may
change by at most one frame per frame, so the window edges never move backwards),
which keeps the estimate continuous.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from crowdmocap.reconstruction._windows import WindowSums

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

__all__ = ["adaptive_half_width", "fit_paper", "segment_bounds"]


def _cone_dilation(half: IntArray) -> IntArray:
    """Smallest ``h' >= h`` with ``|h'(t+1) - h'(t)| <= 1`` (vectorised)."""
    idx = np.arange(half.size)
    forward = np.maximum.accumulate(half + idx) - idx
    backward = (np.maximum.accumulate((half - idx)[::-1]))[::-1] + idx
    return np.maximum(forward, backward)


def adaptive_half_width(
    count: FloatArray,
    *,
    step: int,
    min_count: float,
    max_steps: int,
    mask: NDArray[np.bool_] | None = None,
) -> tuple[IntArray, NDArray[np.bool_]]:
    """Half-width (frames) of the paper's adaptive window at every frame.

    Parameters
    ----------
    count
        ``(n,)`` measurements per frame.
    step
        ``T0`` in frames (the window grows by ``T0``, its half-width by ``T0 / 2``).
    min_count
        Measurements the window must hold.
    max_steps
        Largest number of ``T0`` steps.
    mask
        Frames to fit (default all); the others (long gaps, left to the neighbours)
        get no window and do not widen their neighbours' windows.

    Returns
    -------
    half
        ``(n,)`` half-width in frames after the jump correction; windows that meet
        the count but not the both-sides condition within ``max_steps`` (trial ends,
        next to long gaps) are one-sided.
    ok
        ``(n,)`` True where some window met the count condition.
    """
    n = count.size
    cum = np.concatenate(([0.0], np.cumsum(count)))
    frames = np.arange(n)
    seg_lo, seg_hi = segment_bounds(n, mask)

    def total(lo: IntArray, hi: IntArray) -> FloatArray:
        lo_c = np.clip(np.maximum(lo, seg_lo), 0, n)
        hi_c = np.clip(np.minimum(hi, seg_hi) + 1, 0, n)
        return np.where(hi_c > lo_c, cum[hi_c] - cum[np.minimum(lo_c, hi_c)], 0.0)

    both_h = np.full(n, -1, dtype=np.int64)
    count_h = np.full(n, -1, dtype=np.int64)
    for k in range(1, max_steps + 1):
        h = max(1, round(k * step / 2))
        enough = total(frames - h, frames + h) >= min_count
        sides = (total(frames - h, frames - 1) > 0) & (total(frames + 1, frames + h) > 0)
        count_h = np.where((count_h < 0) & enough, h, count_h)
        both_h = np.where((both_h < 0) & enough & sides, h, both_h)
    half = np.where(both_h >= 0, both_h, count_h)
    if mask is not None:
        half = np.where(mask, half, -1)
    ok = half >= 0
    if ok.any():
        filled = np.where(ok, half, 0)
        half = np.where(ok, _cone_dilation(filled), -1)
    return half, ok


def segment_bounds(n: int, mask: NDArray[np.bool_] | None) -> tuple[IntArray, IntArray]:
    """First and last frame of the run of ``mask`` holding each frame.

    Frames outside ``mask`` (long gaps) split the trial into segments that are
    fitted independently: data across a long gap is not "data on the other side".
    """
    if mask is None:
        return np.zeros(n, dtype=np.int64), np.full(n, n - 1, dtype=np.int64)
    frames = np.arange(n)
    breaks = ~mask
    last_break = np.maximum.accumulate(np.where(breaks, frames, -1))
    next_break = np.minimum.accumulate(np.where(breaks, frames, n)[::-1])[::-1]
    return (last_break + 1).astype(np.int64), (next_break - 1).astype(np.int64)


def fit_paper(
    centres: FloatArray,
    visible: NDArray[np.bool_],
    *,
    frame_rate: float,
    t0_s: float,
    n_coefficients: tuple[int, int, int],
    min_samples_factor: int,
    max_window_s: float,
    mask: NDArray[np.bool_] | None = None,
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Fit one participant's position at every frame from marker-implied centres.

    Parameters
    ----------
    centres
        ``(n_frames, n_markers, 3)`` marker-implied centres ``Z_i - R_z(alpha) L_i``,
        NaN where the marker is not measured.
    visible
        ``(n_frames, n_markers)`` measured markers.
    frame_rate
        Frames per second.
    t0_s, n_coefficients, min_samples_factor, max_window_s
        The paper's parameters (see :class:`EstimationOptions`).
    mask
        Frames to fit (default all): see :func:`adaptive_half_width`.

    Returns
    -------
    position
        ``(n_frames, 3)`` estimate, NaN where no window met the count condition.
    ok
        ``(n_frames,)`` True where the fit was made.
    """
    count = visible.sum(axis=1).astype(np.float64)
    total = np.where(visible[..., None], centres, 0.0).sum(axis=1)
    step = max(1, round(t0_s * frame_rate))
    max_steps = max(1, int(np.ceil(max_window_s / t0_s)))
    half, ok = adaptive_half_width(
        count,
        step=step,
        min_count=min_samples_factor * max(n_coefficients),
        max_steps=max_steps,
        mask=mask,
    )
    n = count.size
    frames = np.arange(n)
    sums = WindowSums(count, total)
    seg_lo, seg_hi = segment_bounds(n, mask)
    lo = np.maximum(frames - half, seg_lo)
    hi = np.minimum(frames + half, seg_hi)
    value, _, _ = sums.fit(lo, hi, frames.astype(float), n_coefficients)
    value[~ok] = np.nan
    return value, ok
