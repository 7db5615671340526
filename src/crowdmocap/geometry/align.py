"""Floor levelling and lane fit composed: the input-to-lane-frame transform."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from crowdmocap.data import Capture
from crowdmocap.errors import InvalidDataError
from crowdmocap.geometry.floor import FloorFit, fit_floor_details
from crowdmocap.geometry.lane import Alignment, Lane
from crowdmocap.geometry.lane_fit import LANE_POINTS, LaneFit, fit_lane_details
from crowdmocap.geometry.options import LaneOptions

__all__ = ["align_capture", "align_capture_details"]

IntArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]


#: A fragment lasting longer than this that stays within ``_STATIC_EXTENT_M`` in x and y
#: is static (a reflection, or someone standing): left out of the lane fit.
_STATIC_DURATION_S = 1.0
_STATIC_EXTENT_M = 0.10

#: Plausibility of a crowd capture in metres, to catch wrong units (issue 7): no
#: coordinate beyond this distance from the origin of the capture volume...
_MAX_COORDINATE_M = 1.0e4
#: ... a lane between these lengths (a ring of 2 m radius is 12.6 m) ...
_MIN_LANE_LENGTH_M = 2.0
_MAX_LANE_LENGTH_M = 1000.0
#: ... and markers (heads and shoulders) within this height range (5th to 95th
#: percentile; about 0.5 m in a crowd of adults, 1.2 m with children).
_MAX_HEIGHT_SPREAD_M = 3.0
#: Typical height range of the markers used to guess the factor of a wrong unit.
_TYPICAL_HEIGHT_SPREAD_M = 0.5
_UNIT_METRES: dict[str, float] = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}


def _units_hint(capture: Capture, factor: float) -> str:
    """Suggest the ``--units`` that would bring the coordinates ``factor`` times down."""
    source = _UNIT_METRES.get(capture.units, 1e-3)
    wanted = source / factor
    best = min(_UNIT_METRES, key=lambda u: abs(np.log10(_UNIT_METRES[u] / wanted)))
    if best != capture.units and abs(np.log10(_UNIT_METRES[best] / wanted)) < 0.5:
        return (
            f"the file says {capture.units!r} but its coordinates look like {best!r}: "
            f"pass --units {best} (or units={best!r})"
        )
    return "check the file's units (--units mm|cm|m) and that it holds a crowd capture"


def _check_coordinates(capture: Capture) -> None:
    """Refuse samples too far away for any capture volume (corrupt data, wrong units)."""
    if capture.n_samples == 0:
        return
    # Two reductions over every coordinate first (NaN left out): the rows are looked
    # at only when some coordinate lies too far.
    high = float(np.fmax.reduce(capture.samples, axis=None))
    low = float(np.fmin.reduce(capture.samples, axis=None))
    if not (high > _MAX_COORDINATE_M or -low > _MAX_COORDINATE_M):
        return
    far = np.abs(capture.samples).max(axis=1) > _MAX_COORDINATE_M
    if far.any():
        worst = float(np.abs(capture.samples).max())
        raise InvalidDataError(
            f"Expected coordinates within {_MAX_COORDINATE_M:g} m of the origin, but "
            f"{int(far.sum())} of {capture.n_samples} samples lie farther (up to "
            f"{worst:.3g} m)",
            path=capture.source or None,
            hint=_units_hint(capture, worst / _MAX_COORDINATE_M)
            if far.mean() > 0.5
            else "the file holds corrupted samples; remove them in the capture software",
        )


def _check_scale(capture: Capture, heights: FloatArray, lane: Lane) -> None:
    """Refuse a lane or marker heights of an absurd size (wrong units, most likely)."""
    low, high = np.percentile(heights, [5.0, 95.0]) if heights.size else (0.0, 0.0)
    spread = float(high - low)
    if spread > _MAX_HEIGHT_SPREAD_M or lane.length > _MAX_LANE_LENGTH_M:
        factor = max(spread / _TYPICAL_HEIGHT_SPREAD_M, lane.length / _MAX_LANE_LENGTH_M, 1.0)
    elif lane.length < _MIN_LANE_LENGTH_M:
        factor = lane.length / (2 * np.pi * 2.0)  # against a ring of 2 m radius
    else:
        return
    raise InvalidDataError(
        f"Expected a lane {_MIN_LANE_LENGTH_M:g} to {_MAX_LANE_LENGTH_M:g} m long with "
        f"markers within {_MAX_HEIGHT_SPREAD_M:g} m of height of each other, but the lane "
        f"is {lane.length:.4g} m long and the markers spread over {spread:.4g} m of height",
        path=capture.source or None,
        hint=_units_hint(capture, factor),
    )


def _moving_samples(capture: Capture) -> IntArray:
    """Rows of the samples of fragments that are not static.

    A long static reflection would otherwise pull the lane towards it; people standing
    still are left out too, which does not matter while others walk. When fewer than
    half the samples move (a crowd at rest), every sample is kept.
    """
    starts = capture.fragment_offset[:-1]
    extent = np.maximum.reduceat(capture.samples[:, :2], starts) - np.minimum.reduceat(
        capture.samples[:, :2], starts
    )
    long = capture.fragment_length > _STATIC_DURATION_S * capture.frame_rate
    static = long & (extent.max(axis=1) < _STATIC_EXTENT_M)
    keep = ~static[capture.sample_fragment()]
    if keep.sum() < 0.5 * capture.n_samples:
        return np.arange(capture.n_samples, dtype=np.int64)
    return np.flatnonzero(keep).astype(np.int64)


def align_capture_details(
    capture: Capture, *, options: LaneOptions, groups: IntArray | None = None
) -> tuple[Alignment, FloorFit, LaneFit]:
    """Level the floor, then fit the lane in the levelled frame.

    The lane is fitted to the samples of fragments that move (see
    ``_moving_samples``), evenly subsampled.

    Parameters
    ----------
    capture
        The capture in metres, input frame.
    options
        Floor and lane options.
    groups
        Optional ``(n_fragments,)`` id of the marker each fragment holds (-1: unknown),
        e.g. after labeling; see :func:`~crowdmocap.geometry.floor.fit_floor_details`.

    Returns
    -------
    alignment
        Input frame to lane frame (z up, ``z = 0`` on the floor, origin at the lane
        centre, an oval's straights along x).
    floor, lane_fit
        The two fits, for the report.

    Raises
    ------
    InvalidDataError
        When coordinates lie beyond 10 km, or the lane is over 1 km long, or the
        markers spread over more than 3 m of height: the units are wrong (a file in
        millimetres read as metres gives a 2000 m lane) or the data are corrupted.
    """
    _check_coordinates(capture)
    floor = fit_floor_details(capture, options=options, groups=groups)
    moving = _moving_samples(capture)
    limit = min(moving.size, options.max_samples, LANE_POINTS)
    rows = moving[np.linspace(0, moving.size - 1, limit).astype(np.int64)]
    levelled = floor.alignment.apply(capture.samples[rows])
    lane_fit = fit_lane_details(levelled[:, :2], options=options)
    _check_scale(capture, levelled[:, 2], lane_fit.lane)
    return floor.alignment.compose(lane_fit.alignment), floor, lane_fit


def align_capture(
    capture: Capture, *, options: LaneOptions, groups: IntArray | None = None
) -> tuple[Alignment, Lane]:
    """Return the input-to-lane-frame transform and the lane of a capture.

    ``alignment.apply(capture.samples)`` gives lane-frame coordinates: z up, ``z = 0``
    on the floor (see ``LaneOptions.floor_height``), origin at the lane centre, an
    oval's straights parallel to x. See :func:`align_capture_details`.
    """
    alignment, _, lane_fit = align_capture_details(capture, options=options, groups=groups)
    return alignment, lane_fit.lane
