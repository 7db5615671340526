"""Lane coordinates of 3-D lane-frame positions."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from crowdmocap.errors import InvalidDataError
from crowdmocap.geometry.lane import CircleLane, Lane

__all__ = ["to_cylindrical_coordinates", "to_lane_coordinates"]

FloatArray = NDArray[np.float64]


def _check(xyz: FloatArray) -> FloatArray:
    xyz = np.asarray(xyz, dtype=np.float64)
    if xyz.shape[-1:] != (3,):
        raise InvalidDataError(f"Expected positions of shape (..., 3), but got {xyz.shape}.")
    return xyz


def to_lane_coordinates(lane: Lane, xyz: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Return ``(s, d, z)`` of ``(..., 3)`` lane-frame positions.

    ``s`` (metres along the centre line, counter-clockwise, in ``[0, length)``) and
    ``d`` (metres across it, positive outwards) come from ``lane.to_lane``; ``z`` is
    passed through. NaN positions give NaN coordinates.
    """
    xyz = _check(xyz)
    s, d = lane.to_lane(xyz[..., :2])
    return np.asarray(s), np.asarray(d), xyz[..., 2].copy()


def to_cylindrical_coordinates(
    lane: Lane, xyz: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Return the paper's ``(theta, r, z)`` of ``(..., 3)`` lane-frame positions.

    For a circle these are the polar angle in ``[0, 2 pi)`` and the distance to the
    centre. For any lane they are ``theta = s / R`` and ``r = R + d`` with ``R =
    lane.mean_radius`` (the radius of the circle of the same length), so that the
    paper's distances ``r * |theta_1 - theta_2|`` stay distances along the lane.
    """
    s, d, z = to_lane_coordinates(lane, xyz)
    radius = lane.radius if isinstance(lane, CircleLane) else lane.mean_radius
    return s / radius, radius + d, z
