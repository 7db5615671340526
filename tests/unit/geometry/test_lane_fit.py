"""Lane fit: exact on noise-free points, robust to ghosts, shape chosen correctly."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from crowdmocap.errors import EstimationError, InvalidDataError
from crowdmocap.geometry import CircleLane, LaneOptions, OvalLane, fit_lane, fit_lane_details
from crowdmocap.geometry.lane import Lane

CENTRE = np.array([1.3, -0.4])


def _band(
    lane: Lane, rng: np.random.Generator, n: int, *, coverage: float = 1.0, width: float = 0.2
) -> np.ndarray:
    """Points along the lane, at offsets -width, 0, +width in turn (0: on the line)."""
    s = np.sort(rng.uniform(0, coverage * lane.length, n))
    d = np.resize([-width, 0.0, width], n)
    return lane.from_lane(s, d)


def _place(xy: np.ndarray, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return xy @ np.array([[c, s], [-s, c]]) + CENTRE


def _ghosts(rng: np.random.Generator, n: int) -> np.ndarray:
    """Uniform ghosts over the capture area plus a static reflection at the centre."""
    uniform = rng.uniform(-4, 4, (n, 2)) + CENTRE
    static = CENTRE + np.array([0.3, 0.2]) + rng.normal(0, 0.002, (n, 2))
    return np.concatenate((uniform, static))


def test_noise_free_circle(rng: np.random.Generator) -> None:
    xy = _place(_band(CircleLane(2.1), rng, 5000, width=0.0), 0.0)
    fit = fit_lane_details(xy, options=LaneOptions(shape="circle"))
    assert isinstance(fit.lane, CircleLane)
    assert fit.lane.radius == pytest.approx(2.1, abs=1e-6)
    np.testing.assert_allclose(fit.center, CENTRE, atol=1e-6)
    moved = fit.alignment.apply(np.column_stack((xy, np.ones(len(xy)))))
    np.testing.assert_allclose(moved[:, 2], 1.0)
    np.testing.assert_allclose(np.hypot(*moved[:, :2].T), 2.1, atol=1e-6)


@pytest.mark.parametrize("angle", [0.0, 0.4, -1.2, 1.5])
def test_noise_free_oval(rng: np.random.Generator, angle: float) -> None:
    truth = OvalLane(2.3, 1.65)
    xy = _place(_band(truth, rng, 8000, width=0.0), angle)
    fit = fit_lane_details(xy, options=LaneOptions(shape="oval"))
    assert isinstance(fit.lane, OvalLane)
    assert fit.lane.straight_length == pytest.approx(2.3, abs=1e-6)
    assert fit.lane.radius == pytest.approx(1.65, abs=1e-6)
    np.testing.assert_allclose(fit.center, CENTRE, atol=1e-6)
    # Straights along x: the angle is found modulo pi.
    assert np.mod(fit.angle - angle + np.pi / 2, np.pi) - np.pi / 2 == pytest.approx(0, abs=1e-6)
    moved = fit.alignment.apply(np.column_stack((xy, np.zeros(len(xy)))))
    _, d = fit.lane.to_lane(moved[:, :2])
    np.testing.assert_allclose(d, 0.0, atol=1e-6)


@pytest.mark.parametrize("truth", [CircleLane(2.0), OvalLane(2.3, 1.65)])
def test_noise_free_band(rng: np.random.Generator, truth: Lane) -> None:
    """A band of markers +-0.2 m about the centre line gives the centre line to 1 mm."""
    xy = _place(_band(truth, rng, 30000), 0.9)
    fit = fit_lane_details(xy, options=LaneOptions())
    assert fit.lane.kind == truth.kind
    np.testing.assert_allclose(fit.center, CENTRE, atol=1e-4)
    expected = truth.to_dict()
    for key, value in fit.lane.to_dict().items():
        if key != "kind":
            assert value == pytest.approx(expected[key], abs=1e-3)


@pytest.mark.parametrize("truth", [CircleLane(2.0), OvalLane(2.3, 1.65), OvalLane(4.0, 1.85)])
def test_auto_picks_the_shape(rng: np.random.Generator, truth: Lane) -> None:
    xy = _place(_band(truth, rng, 20000) + rng.normal(0, 0.05, (20000, 2)), 0.7)
    fit = fit_lane_details(xy, options=LaneOptions())
    assert fit.lane.kind == truth.kind
    assert set(fit.scores) == {"circle", "oval"}
    np.testing.assert_allclose(fit.center, CENTRE, atol=3e-3)


@pytest.mark.parametrize("truth", [CircleLane(2.0), OvalLane(2.3, 1.65)])
def test_robust_to_ghosts_and_reflections(rng: np.random.Generator, truth: Lane) -> None:
    """5 % uniform ghosts and a 5 % static reflection inside the lane area."""
    people = _place(_band(truth, rng, 20000) + rng.normal(0, 0.03, (20000, 2)), 0.3)
    xy = rng.permutation(np.concatenate((people, _ghosts(rng, 1000))))
    fit = fit_lane_details(xy, options=LaneOptions())
    assert fit.lane.kind == truth.kind
    np.testing.assert_allclose(fit.center, CENTRE, atol=5e-3)
    expected = truth.to_dict()
    for key, value in fit.lane.to_dict().items():
        if key != "kind":
            assert value == pytest.approx(expected[key], abs=0.01)


def test_partial_coverage_of_an_oval(rng: np.random.Generator) -> None:
    """A jam: people only ever cover 60 % of the oval."""
    xy = _place(_band(OvalLane(2.3, 1.65), rng, 20000, coverage=0.6, width=0.0), -0.5)
    fit = fit_lane_details(xy, options=LaneOptions())
    assert isinstance(fit.lane, OvalLane)
    assert fit.lane.straight_length == pytest.approx(2.3, abs=1e-4)
    np.testing.assert_allclose(fit.center, CENTRE, atol=1e-4)


def test_given_values_are_used(rng: np.random.Generator) -> None:
    xy = _place(_band(CircleLane(2.0), rng, 5000, width=0.0), 0.0)
    given = LaneOptions(shape="circle", center=(1.0, 0.0), radius=3.0)
    lane, alignment = fit_lane(xy, options=given)
    assert lane == CircleLane(3.0)
    np.testing.assert_allclose(alignment.apply(np.array([1.0, 0.0, 2.0])), [0, 0, 2.0])
    lane, _ = fit_lane(xy, options=LaneOptions(center=(1.3, -0.4)))
    assert isinstance(lane, CircleLane)
    assert lane.radius == pytest.approx(2.0, abs=1e-6)
    oval_xy = _place(_band(OvalLane(2.3, 1.65), rng, 5000, width=0.0), 0.2)
    fit = fit_lane_details(oval_xy, options=LaneOptions(straight_length=2.3, radius=1.65))
    assert fit.lane == OvalLane(2.3, 1.65)
    assert fit.angle == pytest.approx(0.2, abs=1e-6)
    np.testing.assert_allclose(fit.center, CENTRE, atol=1e-6)


def test_errors() -> None:
    with pytest.raises(InvalidDataError, match=r"\(n, 2\)"):
        fit_lane(np.zeros((10, 3)), options=LaneOptions())
    with pytest.raises(EstimationError, match="at least 10"):
        fit_lane(np.full((50, 2), np.nan), options=LaneOptions())
    line = np.column_stack((np.linspace(0, 1, 50), np.zeros(50)))
    with pytest.raises(EstimationError, match="centre"):
        fit_lane(line, options=LaneOptions(shape="circle"))


@pytest.mark.shared
def test_real_oval_walking(shared_data: Path) -> None:
    """Jülich CroMa single-file trials: an oval of 2.3 m straights and 1.65 m end radius
    (walkers cut the corners, so the walked straights come out a little shorter),
    straights along y."""
    path = shared_data / "ring" / "croma_female_24_1.txt"
    if not path.is_file():
        pytest.skip(f"{path} is absent")
    xy = np.loadtxt(path, comments="#")[:, 2:4]
    fit = fit_lane_details(xy, options=LaneOptions())
    assert isinstance(fit.lane, OvalLane)
    assert 1.9 < fit.lane.straight_length < 2.5
    assert 1.55 < fit.lane.radius < 1.75
    assert abs(abs(fit.angle) - np.pi / 2) < 0.05
