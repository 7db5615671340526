"""The paper's two-state Markov model of marker loss (section 4.1).

State 1: the marker is visible; state 0: it is lost. At each frame of duration
``dt = 1 / frame_rate`` the chain jumps from 0 to 1 with probability ``dt / tau`` and
from 1 to 0 with probability ``a dt / ((1 - a) tau)``; it starts visible with
probability ``1 - a``, the steady share. Hence the share of lost samples is ``a`` and
a loss lasts ``tau`` on average.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from crowdmocap.errors import InvalidDataError

__all__ = ["markov_visibility"]


def _runs(p: float, n_frames: int, rng: np.random.Generator, size: int) -> NDArray[np.int64]:
    """Draw ``size`` geometric run lengths (frames) with per-frame leaving probability p."""
    if p <= 0:
        return np.full(size, n_frames + 1, dtype=np.int64)
    return rng.geometric(min(p, 1.0), size=size).astype(np.int64)


def markov_visibility(
    n_frames: int,
    n_series: int,
    *,
    a: float,
    tau_s: float,
    frame_rate: float,
    rng: np.random.Generator,
) -> NDArray[np.bool_]:
    """Draw visibility series from the two-state Markov model.

    Parameters
    ----------
    n_frames
        Number of frames of each series.
    n_series
        Number of independent series (markers).
    a
        Steady share of lost samples, in ``[0, 1)``.
    tau_s
        Mean duration of a loss in seconds (at least one frame).
    frame_rate
        Frames per second.
    rng
        Source of randomness.

    Returns
    -------
    numpy.ndarray
        ``(n_frames, n_series)`` boolean, True where the marker is visible.
    """
    if not 0 <= a < 1:
        raise InvalidDataError(f"Expected 0 <= a < 1, but got {a}.")
    if not np.isfinite(tau_s) or tau_s <= 0 or not np.isfinite(frame_rate) or frame_rate <= 0:
        raise InvalidDataError(
            f"Expected positive tau_s and frame_rate, but got {tau_s} and {frame_rate}."
        )
    if n_frames < 0 or n_series < 0:
        raise InvalidDataError(f"Expected n_frames, n_series >= 0, got {n_frames}, {n_series}.")
    out = np.ones((n_frames, n_series), dtype=bool)
    if a == 0 or n_frames == 0:
        return out
    dt = 1.0 / frame_rate
    p_on = dt / tau_s  # 0 -> 1
    p_off = a * dt / ((1 - a) * tau_s)  # 1 -> 0
    # Enough alternating runs to cover the series, with a margin.
    mean_cycle = 1.0 / min(p_on, 1.0) + 1.0 / min(p_off, 1.0)
    n_cycles = int(n_frames / mean_cycle * 1.5) + 10
    for series in range(n_series):
        state = bool(rng.random() >= a)  # visible with probability 1 - a
        while True:
            visible_runs = _runs(p_off, n_frames, rng, n_cycles)
            lost_runs = _runs(p_on, n_frames, rng, n_cycles)
            first, second = (visible_runs, lost_runs) if state else (lost_runs, visible_runs)
            lengths = np.column_stack((first, second)).ravel()
            if lengths.sum() >= n_frames:
                break
            n_cycles *= 2
        states = np.tile(np.array([state, not state]), n_cycles)
        out[:, series] = np.repeat(states, lengths)[:n_frames]
    return out
