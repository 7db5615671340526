"""OvalLane and lane_from_dict: exact geometry, round trips, continuity."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from crowdmocap.errors import InvalidDataError
from crowdmocap.geometry import CircleLane, OvalLane, lane_from_dict

LANE = OvalLane(2.3, 1.65)

dims = st.tuples(st.floats(0.0, 10.0), st.floats(0.3, 5.0))


def test_length_and_landmarks() -> None:
    L, R = 2.3, 1.65
    assert LANE.length == pytest.approx(2 * L + 2 * np.pi * R)
    assert LANE.mean_radius == pytest.approx(LANE.length / (2 * np.pi))
    quarter = np.pi * R / 2
    landmarks = {
        0.0: (L / 2 + R, 0.0),
        quarter: (L / 2, R),
        quarter + L: (-L / 2, R),
        quarter + L + np.pi * R / 2: (-L / 2 - R, 0.0),
        quarter + L + np.pi * R: (-L / 2, -R),
        quarter + 2 * L + np.pi * R: (L / 2, -R),
    }
    for s, xy in landmarks.items():
        np.testing.assert_allclose(LANE.from_lane(s, 0.0), xy, atol=1e-12)
        s_back, d_back = LANE.to_lane(np.array(xy))
        assert float(np.mod(s_back, LANE.length)) == pytest.approx(s, abs=1e-12)
        assert float(d_back) == pytest.approx(0.0, abs=1e-12)
    # Tangents: counter-clockwise, -x on the top straight, +x on the bottom one.
    np.testing.assert_allclose(LANE.tangent(quarter + L / 2), [-1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(LANE.tangent(quarter + 1.5 * L + np.pi * R), [1.0, 0.0])
    np.testing.assert_allclose(LANE.tangent(0.0), [0.0, 1.0], atol=1e-12)
    # d is positive outwards on every piece.
    for xy, d in (((0.0, 2.0), 0.35), ((0.0, -1.0), -0.65), ((L / 2 + R + 0.2, 0.0), 0.2)):
        assert float(LANE.to_lane(np.array(xy))[1]) == pytest.approx(d)


def test_zero_straight_is_the_circle(rng: np.random.Generator) -> None:
    circle, oval = CircleLane(2.0), OvalLane(0.0, 2.0)
    xy = rng.normal(0, 3, (500, 2))
    for a, b in zip(circle.to_lane(xy), oval.to_lane(xy), strict=True):
        np.testing.assert_allclose(a, b, atol=1e-12)
    s, d = rng.uniform(-20, 20, 300), rng.uniform(-1, 1, 300)
    np.testing.assert_allclose(circle.from_lane(s, d), oval.from_lane(s, d), atol=1e-12)
    np.testing.assert_allclose(circle.tangent(s), oval.tangent(s), atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(dims, st.lists(st.floats(-50.0, 50.0), min_size=1, max_size=30), st.floats(-0.95, 2.0))
def test_round_trip(dim: tuple[float, float], s: list[float], share: float) -> None:
    lane = OvalLane(*dim)
    s_arr = np.asarray(s)
    d = np.full_like(s_arr, share * lane.radius)
    xy = lane.from_lane(s_arr, d)
    s_back, d_back = lane.to_lane(xy)
    assert np.all((s_back >= 0) & (s_back < lane.length))
    gap = np.abs(np.mod(s_back - s_arr + lane.length / 2, lane.length) - lane.length / 2)
    np.testing.assert_allclose(gap, 0.0, atol=1e-9)
    np.testing.assert_allclose(d_back, d, atol=1e-9)
    np.testing.assert_allclose(lane.from_lane(s_back, d_back), xy, atol=1e-9)


@settings(max_examples=30, deadline=None)
@given(dims, st.floats(-0.9, 1.0))
def test_continuity_over_the_whole_lane(dim: tuple[float, float], share: float) -> None:
    """from_lane is continuous in s (every piece joint, and across s = 0) and its
    derivative is (1 + d * curvature) times the unit tangent."""
    lane = OvalLane(*dim)
    d = share * lane.radius
    step = lane.length / 20000
    s = np.arange(-200, 20200) * step  # crosses s = 0 and s = length
    xy = lane.from_lane(s, np.full_like(s, d))
    jumps = np.hypot(*np.diff(xy, axis=0).T)
    assert jumps.max() <= step * (1 + abs(d) / lane.radius) + 1e-9
    tangent = lane.tangent(s)
    np.testing.assert_allclose(np.hypot(*tangent.T), 1.0, atol=1e-12)
    numeric = (xy[2:] - xy[:-2]) / (2 * step)
    speed = np.hypot(*numeric.T)[:, None]
    # Direction matches the tangent except within one step of a piece joint.
    cos = (numeric / speed * tangent[1:-1]).sum(axis=1)
    assert np.mean(cos > 1 - 1e-6) > 0.999
    # s from to_lane never jumps except at the single wrap.
    s_back = lane.to_lane(xy)[0]
    assert np.sum(np.abs(np.diff(s_back)) > 10 * step) == 2


def test_d_is_the_distance_to_the_centre_line(rng: np.random.Generator) -> None:
    dense = LANE.from_lane(np.linspace(0, LANE.length, 200001), np.zeros(200001))
    xy = rng.uniform(-4, 4, (200, 2))
    _, d = LANE.to_lane(xy)
    nearest = np.min(np.hypot(*(xy[:, None, :] - dense[None, ::10, :]).transpose(2, 0, 1)), 1)
    outside = d > -LANE.radius
    np.testing.assert_allclose(np.abs(d[outside]), nearest[outside], atol=2e-3)


def test_unwrapped_s_and_shapes(rng: np.random.Generator) -> None:
    s = rng.uniform(0, LANE.length, (7, 3))
    d = rng.uniform(-0.5, 0.5, (7, 3))
    base = LANE.from_lane(s, d)
    assert base.shape == (7, 3, 2)
    np.testing.assert_allclose(LANE.from_lane(s + 3 * LANE.length, d), base, atol=1e-9)
    np.testing.assert_allclose(LANE.from_lane(s - 2 * LANE.length, d), base, atol=1e-9)
    s_back, d_back = LANE.to_lane(base)
    assert s_back.shape == (7, 3)
    np.testing.assert_allclose(d_back, d, atol=1e-12)
    unwrapped = LANE.unwrap(np.mod(np.linspace(0, 3 * LANE.length, 301), LANE.length))
    np.testing.assert_allclose(unwrapped, np.linspace(0, 3 * LANE.length, 301), atol=1e-9)


def test_lane_from_dict_round_trip() -> None:
    for lane in (CircleLane(2.5), OvalLane(2.3, 1.65), OvalLane(0.0, 1.0)):
        assert lane_from_dict(lane.to_dict()) == lane
    assert lane_from_dict({"kind": "oval", "straight_length": 1, "radius": 2, "x": 0}) == (
        OvalLane(1.0, 2.0)
    )


@pytest.mark.parametrize(
    ("description", "match"),
    [
        ({"kind": "square", "radius": 1.0}, "lane kind"),
        ({"radius": 1.0}, "lane kind"),
        ({"kind": "oval", "radius": 1.0}, "straight_length"),
        ({"kind": "circle", "radius": "2"}, "radius"),
        ({"kind": "circle", "radius": -1.0}, "positive"),
    ],
)
def test_lane_from_dict_errors(description: dict[str, object], match: str) -> None:
    with pytest.raises(InvalidDataError, match=match):
        lane_from_dict(description)


def test_invalid_oval() -> None:
    with pytest.raises(InvalidDataError, match="end radius"):
        OvalLane(2.0, 0.0)
    with pytest.raises(InvalidDataError, match="straight length"):
        OvalLane(-1.0, 1.0)
    with pytest.raises(InvalidDataError, match="straight length"):
        OvalLane(float("nan"), 1.0)
