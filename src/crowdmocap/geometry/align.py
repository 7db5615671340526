"""Floor levelling and lane fit composed: the input-to-lane-frame transform."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from crowdmocap.data import Capture
from crowdmocap.geometry.floor import FloorFit, fit_floor_details
from crowdmocap.geometry.lane import Alignment, Lane
from crowdmocap.geometry.lane_fit import LANE_POINTS, LaneFit, fit_lane_details
from crowdmocap.geometry.options import LaneOptions

__all__ = ["align_capture", "align_capture_details"]

IntArray = NDArray[np.int64]


#: A fragment lasting longer than this that stays within ``_STATIC_EXTENT_M`` in x and y
#: is static (a reflection, or someone standing): left out of the lane fit.
_STATIC_DURATION_S = 1.0
_STATIC_EXTENT_M = 0.10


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
    """
    floor = fit_floor_details(capture, options=options, groups=groups)
    moving = _moving_samples(capture)
    limit = min(moving.size, options.max_samples, LANE_POINTS)
    rows = moving[np.linspace(0, moving.size - 1, limit).astype(np.int64)]
    levelled = floor.alignment.apply(capture.samples[rows])
    lane_fit = fit_lane_details(levelled[:, :2], options=options)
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
