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
    """Smallest ``h' >= h`` with ``|h'(t+1) - h'(t)| <= 1`` along axis 0 (vectorised)."""
    idx = np.arange(half.shape[0]).reshape((-1,) + (1,) * (half.ndim - 1))
    forward = np.maximum.accumulate(half + idx, axis=0) - idx
    backward = np.flip(np.maximum.accumulate(np.flip(half - idx, axis=0), axis=0), axis=0) + idx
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
        ``(n,)`` or ``(n, n_participants)`` measurements per frame.
    step
        ``T0`` in frames (the window grows by ``T0``, its half-width by ``T0 / 2``).
    min_count
        Measurements the window must hold.
    max_steps
        Largest number of ``T0`` steps.
    mask
        Frames to fit (default all), shaped like ``count``; the others (long gaps,
        left to the neighbours) get no window, do not widen their neighbours'
        windows, and split the trial into segments fitted independently.

    Returns
    -------
    half
        Half-width in frames after the jump correction (-1 where not fitted);
        windows that meet the count but not the both-sides condition within
        ``max_steps`` (trial ends, next to long gaps) are one-sided.
    ok
        True where some window met the count condition.
    """
    shape = count.shape
    n = shape[0]
    count2 = count.reshape(n, -1)
    n_cols = count2.shape[1]
    cols = np.arange(n_cols)[None, :]
    mask2 = None if mask is None else mask.reshape(n, -1)
    cum = np.concatenate((np.zeros((1, n_cols)), np.cumsum(count2, axis=0))).ravel()
    frames = np.arange(n)[:, None]
    seg_lo, seg_hi = segment_bounds(n, mask2, columns=n_cols)
    # Flat (frame, participant) cells; each step only revisits the cells whose
    # window is still growing (most are settled after the first step).
    f_all = np.broadcast_to(frames, count2.shape).ravel()
    c_all = np.broadcast_to(cols, count2.shape).ravel()
    lo_all, hi_all = seg_lo.ravel(), seg_hi.ravel()
    before = cum[f_all * n_cols + c_all]  # measurements before each frame
    after = cum[(f_all + 1) * n_cols + c_all]  # ... up to and including it
    own = count2.ravel()

    def left_right(cells: IntArray, h: int) -> tuple[FloatArray, FloatArray]:
        f, c = f_all[cells], c_all[cells]
        lo = np.maximum(f - h, lo_all[cells])
        hi = np.minimum(f + h, hi_all[cells])
        return (
            before[cells] - cum[lo * n_cols + c],
            cum[(hi + 1) * n_cols + c] - after[cells],
        )

    cells = np.arange(f_all.size) if mask2 is None else np.flatnonzero(mask2.ravel())
    # Cells that can ever meet each condition (the others stop growing early).
    left_all, right_all = left_right(cells, n)
    can_both = np.zeros(f_all.size, dtype=bool)
    can_count = np.zeros(f_all.size, dtype=bool)
    can_both[cells] = (left_all > 0) & (right_all > 0)
    can_count[cells] = left_all + right_all + own[cells] >= min_count
    both_flat = np.full(f_all.size, -1, dtype=np.int64)
    count_flat = np.full(f_all.size, -1, dtype=np.int64)
    cells = cells[can_both[cells] | can_count[cells]]
    for k in range(1, max_steps + 1):
        if cells.size == 0:
            break
        h = max(1, round(k * step / 2))
        left, right = left_right(cells, h)
        enough = left + right + own[cells] >= min_count
        sides = (left > 0) & (right > 0)
        new_count = (count_flat[cells] < 0) & enough
        count_flat[cells[new_count]] = h
        new_both = (both_flat[cells] < 0) & enough & sides
        both_flat[cells[new_both]] = h
        pending = ((both_flat[cells] < 0) & can_both[cells]) | (
            (count_flat[cells] < 0) & can_count[cells]
        )
        cells = cells[pending]
    both_h = both_flat.reshape(count2.shape)
    count_h = count_flat.reshape(count2.shape)
    half = np.where(both_h >= 0, both_h, count_h)
    if mask2 is not None:
        half = np.where(mask2, half, -1)
    ok = half >= 0
    if ok.any():
        half = np.where(ok, _cone_dilation(np.where(ok, half, 0)), -1)
    return half.reshape(shape), ok.reshape(shape)


def segment_bounds(
    n: int, mask: NDArray[np.bool_] | None, *, columns: int | None = None
) -> tuple[IntArray, IntArray]:
    """First and last frame of the run of ``mask`` holding each frame (along axis 0).

    Frames outside ``mask`` (long gaps) split the trial into segments that are
    fitted independently: data across a long gap is not "data on the other side".
    """
    if mask is None:
        shape = (n,) if columns is None else (n, columns)
        return np.zeros(shape, dtype=np.int64), np.full(shape, n - 1, dtype=np.int64)
    frames = np.arange(n).reshape((-1,) + (1,) * (mask.ndim - 1))
    breaks = ~mask
    last_break = np.maximum.accumulate(np.where(breaks, frames, -1), axis=0)
    next_break = np.flip(
        np.minimum.accumulate(np.flip(np.where(breaks, frames, n), axis=0), axis=0), axis=0
    )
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
    """Fit every participant's position at every frame from marker-implied centres.

    Parameters
    ----------
    centres
        ``(n_frames, n_participants, n_markers, 3)`` marker-implied centres
        ``Z_i - R_z(alpha) L_i``, NaN where the marker is not measured.
    visible
        ``(n_frames, n_participants, n_markers)`` measured markers.
    frame_rate
        Frames per second.
    t0_s, n_coefficients, min_samples_factor, max_window_s
        The paper's parameters (see :class:`EstimationOptions`).
    mask
        ``(n_frames, n_participants)`` frames to fit (default all): see
        :func:`adaptive_half_width`.

    Returns
    -------
    position
        ``(n_frames, n_participants, 3)`` estimate, NaN where no window met the
        count condition.
    ok
        ``(n_frames, n_participants)`` True where the fit was made.
    """
    count = visible.sum(axis=2).astype(np.float64)
    total = np.where(visible[..., None], centres, 0.0).sum(axis=2)
    step = max(1, round(t0_s * frame_rate))
    max_steps = max(1, int(np.ceil(max_window_s / t0_s)))
    half, ok = adaptive_half_width(
        count,
        step=step,
        min_count=min_samples_factor * max(n_coefficients),
        max_steps=max_steps,
        mask=mask,
    )
    n, n_part = count.shape
    frames = np.arange(n)
    seg_lo, seg_hi = segment_bounds(n, mask, columns=n_part)
    value = np.full((n, n_part, 3), np.nan)
    for p in range(n_part):
        sums = WindowSums(count[:, p], total[:, p])
        lo = np.maximum(frames - half[:, p], seg_lo[:, p])
        hi = np.minimum(frames + half[:, p], seg_hi[:, p])
        value[:, p], _, _ = sums.fit(lo, hi, frames.astype(float), n_coefficients)
    value[~ok] = np.nan
    return value, ok
