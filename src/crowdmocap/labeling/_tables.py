"""Per-sample lane coordinates shared by the labeling stages."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from crowdmocap.data import Capture
from crowdmocap.geometry.lane import Lane

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


def circular_difference(a: FloatArray, b: FloatArray, period: float) -> FloatArray:
    """Return ``a - b`` wrapped into ``[-period / 2, period / 2)``."""
    return np.mod(np.asarray(a) - np.asarray(b) + period / 2, period) - period / 2


def unwrap_segments(values: FloatArray, segment_start: IntArray, period: float) -> FloatArray:
    """Unwrap a concatenation of series, each restarting at the rows ``segment_start``.

    Parameters
    ----------
    values
        ``(n,)`` wrapped values (NaN not allowed).
    segment_start
        Sorted row indices where a new series begins (must include 0 when ``n > 0``).
    period
        Period of the wrapped values.

    Returns
    -------
    FloatArray
        ``(n,)`` values continuous within each series; the first value of a series
        is kept as is.
    """
    values = np.asarray(values, dtype=np.float64)
    if values.size == 0:
        return values.copy()
    step = np.zeros_like(values)
    step[1:] = circular_difference(values[1:], values[:-1], period)
    step[segment_start] = 0.0
    np.cumsum(step, out=step)
    # Row r belongs to the last segment starting at or before it (as a right-sided
    # search would find), in linear time.
    starts = np.asarray(segment_start, dtype=np.int64)
    first = np.repeat(starts, np.diff(np.append(starts, values.size)))
    out = values[first]
    out += step
    out -= step[first]
    return out


@dataclass(frozen=True)
class SampleTable:
    """Lane coordinates of every sample of a capture.

    Parameters
    ----------
    frame
        ``(n_samples,)`` frame of each sample.
    fragment
        ``(n_samples,)`` fragment of each sample.
    s
        ``(n_samples,)`` position along the lane, unwrapped within each fragment.
    s_wrapped
        ``(n_samples,)`` position along the lane in ``[0, length)``.
    d
        ``(n_samples,)`` signed distance from the centre line (outwards).
    z
        ``(n_samples,)`` height above the floor.
    period
        Length of the lane.
    """

    frame: IntArray
    fragment: IntArray
    s: FloatArray
    s_wrapped: FloatArray
    d: FloatArray
    z: FloatArray
    period: float

    @classmethod
    def build(cls, capture: Capture, lane: Lane) -> SampleTable:
        """Compute the table for ``capture`` (lane frame) on ``lane``."""
        samples = capture.samples
        s_wrapped, d = lane.to_lane(samples[:, :2])
        s_wrapped = np.asarray(s_wrapped, dtype=np.float64)
        s = unwrap_segments(s_wrapped, capture.fragment_offset[:-1], lane.length)
        return cls(
            frame=capture.sample_frame(),
            fragment=capture.sample_fragment(),
            s=s,
            s_wrapped=s_wrapped,
            d=np.asarray(d, dtype=np.float64),
            z=samples[:, 2],  # a view: the capture's samples are never changed
            period=float(lane.length),
        )


#: Half-window (s) of the walking direction of a marker, and the least distance (m)
#: along the lane over the window for it to count as walking (else along the lane).
HEADING_HALF_WINDOW_S = 0.25
HEADING_MIN_TRAVEL_M = 0.05
#: Largest angle (rad) between a walking direction and the lane.
HEADING_MAX_RAD = np.radians(45.0)


def walking_heading(capture: Capture, table: SampleTable) -> FloatArray:
    """Angle (rad) of each sample's own walking direction from the lane's direction.

    From the slope of ``d`` against ``s`` over :data:`HEADING_HALF_WINDOW_S` either
    side within its fragment (either walking direction gives the same angle); 0 where
    the marker travels less than :data:`HEADING_MIN_TRAVEL_M` along the lane over the
    window (standing) and at most :data:`HEADING_MAX_RAD` either way. A person's
    markers turn with the body, and a body faces where it walks: replayed real walking
    drifts across the lane by about 19 degrees (sd over 0.5 s) on the CroMa ovals.
    """
    half = max(1, round(HEADING_HALF_WINDOW_S * capture.frame_rate))
    offset = capture.fragment_offset
    frag = table.fragment
    idx = np.arange(frag.size)
    lo = np.maximum(idx - half, offset[:-1][frag])
    hi = np.minimum(idx + half, offset[1:][frag] - 1)
    return heading_from_travel(table.s[hi] - table.s[lo], table.d[hi] - table.d[lo])


def heading_from_travel(
    ds: FloatArray, dd: FloatArray, valid: np.ndarray | None = None
) -> FloatArray:
    """Angle (rad) from the lane of a travel ``ds`` along it and ``dd`` across it.

    At most :data:`HEADING_MAX_RAD` either way; 0 where the travel along the lane is
    under :data:`HEADING_MIN_TRAVEL_M`, not finite, or ``valid`` is False.
    """
    with np.errstate(invalid="ignore"):
        moving = np.isfinite(ds) & np.isfinite(dd) & (np.abs(ds) >= HEADING_MIN_TRAVEL_M)
    if valid is not None:
        moving &= valid
    angle = np.arctan(np.where(moving, dd, 0.0) / np.where(moving, ds, 1.0))
    return np.where(moving, np.clip(angle, -HEADING_MAX_RAD, HEADING_MAX_RAD), 0.0)


def fragment_mean(values: FloatArray, offset: IntArray) -> FloatArray:
    """Mean of ``values`` over each fragment's block of rows (``offset`` as in Capture)."""
    if offset.size < 2:
        return np.zeros(0)
    sums = np.add.reduceat(values, offset[:-1])
    return sums / np.diff(offset)


def circular_mean(values: FloatArray, index: IntArray, n: int, period: float) -> FloatArray:
    """Circular mean of ``values`` grouped by ``index`` (``n`` bins), in ``[0, period)``.

    Empty bins are NaN.
    """
    angle = 2 * np.pi * np.asarray(values) / period
    cos = np.bincount(index, np.cos(angle), minlength=n)
    sin = np.bincount(index, np.sin(angle), minlength=n)
    count = np.bincount(index, minlength=n)
    out = np.mod(np.arctan2(sin, cos), 2 * np.pi) * period / (2 * np.pi)
    out[count == 0] = np.nan
    return out
