"""Lane coordinates of 3-D positions."""

from __future__ import annotations

import numpy as np
import pytest

from crowdmocap.errors import InvalidDataError
from crowdmocap.geometry import (
    CircleLane,
    OvalLane,
    to_cylindrical_coordinates,
    to_lane_coordinates,
)


def test_circle_gives_the_papers_theta_and_r() -> None:
    lane = CircleLane(2.0)
    xyz = np.array([[2.0, 0.0, 1.7], [0.0, 2.5, 1.4], [-1.0, -1.0, 1.5], [np.nan, 0.0, 1.0]])
    theta, r, z = to_cylindrical_coordinates(lane, xyz)
    np.testing.assert_allclose(theta[:3], [0.0, np.pi / 2, 1.25 * np.pi])
    np.testing.assert_allclose(r[:3], [2.0, 2.5, np.sqrt(2)])
    np.testing.assert_array_equal(z, xyz[:, 2])
    assert np.isnan(theta[3])
    assert np.isnan(r[3])
    s, d, _ = to_lane_coordinates(lane, xyz)
    np.testing.assert_allclose(s[:3], 2.0 * theta[:3])
    np.testing.assert_allclose(d[:3], r[:3] - 2.0)


def test_oval_pseudo_angle(rng: np.random.Generator) -> None:
    lane = OvalLane(2.3, 1.65)
    s = rng.uniform(0, lane.length, 100)
    d = rng.uniform(-0.3, 0.3, 100)
    xyz = np.concatenate((lane.from_lane(s, d), rng.uniform(1, 2, (100, 1))), axis=1)
    theta, r, _z = to_cylindrical_coordinates(lane, xyz)
    np.testing.assert_allclose(theta, s / lane.mean_radius, atol=1e-9)
    np.testing.assert_allclose(r, lane.mean_radius + d, atol=1e-9)
    assert theta.max() < 2 * np.pi


def test_shape_checked() -> None:
    with pytest.raises(InvalidDataError, match=r"\(\.\.\., 3\)"):
        to_lane_coordinates(CircleLane(1.0), np.zeros((4, 2)))
