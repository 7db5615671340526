"""The oval lane of the simulated scenes: straights along x, half circles at the ends."""

from __future__ import annotations

import numpy as np
import pytest

from crowdmocap.errors import InvalidDataError
from crowdmocap.geometry.lane import Lane, OvalLane
from crowdmocap.simulation.lanes import make_lane


@pytest.fixture
def oval() -> Lane:
    """The simulator's oval lane (the CroMa oval)."""
    return make_lane("oval", radius=2.0, straight_length=2.3, end_radius=1.65)


def test_length_of_the_croma_oval(oval: Lane):
    assert oval.length == pytest.approx(2 * 2.3 + 2 * np.pi * 1.65)


def test_key_points(oval: Lane):
    s1 = 1.65 * np.pi / 2
    points = oval.from_lane(np.array([0.0, s1, s1 + 2.3, oval.length - s1]), np.zeros(4))
    expected = [[1.15 + 1.65, 0.0], [1.15, 1.65], [-1.15, 1.65], [1.15, -1.65]]
    np.testing.assert_allclose(points, expected, atol=1e-12)
    np.testing.assert_allclose(oval.tangent(np.array([s1 + 1.0])), [[-1.0, 0.0]], atol=1e-12)


def test_round_trip_and_outward_offset(oval: Lane, rng: np.random.Generator):
    s = rng.uniform(0, oval.length, 500)
    d = rng.uniform(-0.4, 0.4, 500)
    s2, d2 = oval.to_lane(oval.from_lane(s, d))
    np.testing.assert_allclose(d2, d, atol=1e-9)
    np.testing.assert_allclose(np.mod(s2 - s + 1, oval.length) - 1, 0, atol=1e-9)
    # d > 0 lies farther from the centre than the centre line.
    outer = np.linalg.norm(oval.from_lane(s, np.full(500, 0.3)), axis=-1)
    inner = np.linalg.norm(oval.from_lane(s, np.full(500, -0.3)), axis=-1)
    assert np.all(outer > inner)


def test_tangent_is_the_unit_derivative(oval: Lane, rng: np.random.Generator):
    s = rng.uniform(0, oval.length, 200)
    h = 1e-6
    numeric = (oval.from_lane(s + h, 0 * s) - oval.from_lane(s - h, 0 * s)) / (2 * h)
    np.testing.assert_allclose(oval.tangent(s), numeric, atol=1e-5)
    np.testing.assert_allclose(np.linalg.norm(oval.tangent(s), axis=-1), 1.0)


def test_make_lane_and_validation():
    assert make_lane("circle", radius=2.0, straight_length=0, end_radius=1).length == (
        pytest.approx(4 * np.pi)
    )
    assert make_lane("oval", radius=2.0, straight_length=2.3, end_radius=1.65).kind == "oval"
    with pytest.raises(InvalidDataError, match="end radius"):
        OvalLane(2.3, 0.0)
