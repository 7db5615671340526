"""Floor levelling: exact on hand-built tilted scenes, and the paper's regression bias."""

from __future__ import annotations

import numpy as np
import pytest
from geometry_scenes import make_scene, tilt_error_deg

from crowdmocap.data import Capture
from crowdmocap.errors import ConfigError, EstimationError, InvalidDataError
from crowdmocap.geometry import CircleLane, LaneOptions, OvalLane, fit_floor, fit_floor_details
from crowdmocap.geometry.floor import _height_groups, rotation_to_vertical

ROBUST = LaneOptions()
REGRESSION = LaneOptions(floor="regression")


def test_rotation_to_vertical(rng: np.random.Generator) -> None:
    for _ in range(20):
        normal = rng.normal(size=3)
        normal[2] = abs(normal[2]) + 0.1
        rotation = rotation_to_vertical(normal)
        np.testing.assert_allclose(rotation @ rotation.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(rotation) == pytest.approx(1.0)
        np.testing.assert_allclose(
            rotation @ normal / np.linalg.norm(normal), [0, 0, 1], atol=1e-12
        )
        # The turn is about a horizontal axis: that axis is left unchanged.
        axis = np.cross(normal, [0, 0, 1])
        np.testing.assert_allclose(rotation @ axis, axis, atol=1e-12)


@pytest.mark.parametrize("tilt", [0.5, 1.5, 3.0])
def test_noise_free_scene_is_levelled_exactly(rng: np.random.Generator, tilt: float) -> None:
    """No noise and no bob: every fragment lies exactly in a plane parallel to the floor."""
    scene = make_scene(rng, tilt_deg=tilt, noise_m=0.0, bob_m=0.0, n_moving_ghosts=0, seconds=10)
    fit = fit_floor_details(scene.capture, options=ROBUST)
    assert tilt_error_deg(fit.alignment, scene.truth) < 1e-6
    assert fit.tilt_deg == pytest.approx(tilt, abs=1e-6)
    # The input origin lies on the true floor, so the "origin" rule gives exact heights.
    assert fit.height_rule == "origin"
    heights = fit.alignment.apply(scene.capture.samples)[:, 2]
    true = scene.truth.apply(scene.capture.samples)[:, 2]
    np.testing.assert_allclose(heights, true, atol=1e-9)


@pytest.mark.parametrize("lane", [CircleLane(2.0), OvalLane(2.3, 1.65)], ids=["circle", "oval"])
@pytest.mark.parametrize("tilt", [0.5, 1.5, 3.0])
def test_robust_levels_within_005_degrees(
    rng: np.random.Generator, lane: CircleLane | OvalLane, tilt: float
) -> None:
    """Noise, gait bob, ghosts, 20 % loss: the robust fit stays far below 0.05 degrees."""
    scene = make_scene(rng, lane=lane, tilt_deg=tilt, azimuth_deg=rng.uniform(0, 360))
    error = tilt_error_deg(fit_floor(scene.capture, options=ROBUST), scene.truth)
    assert error < 0.02


@pytest.mark.parametrize("lane", [CircleLane(2.0), OvalLane(2.3, 1.65)], ids=["circle", "oval"])
@pytest.mark.parametrize("tilt", [0.5, 3.0])
def test_regression_is_biased_where_robust_is_not(
    rng: np.random.Generator, lane: CircleLane | OvalLane, tilt: float
) -> None:
    """A slow crowd in order of stature: the tall stay on one side of the lane, so one
    plane through every sample leans towards them; per-fragment intercepts do not."""
    scene = make_scene(rng, lane=lane, tilt_deg=tilt, jam=True, speed=0.3)
    robust = tilt_error_deg(fit_floor(scene.capture, options=ROBUST), scene.truth)
    regression = tilt_error_deg(fit_floor(scene.capture, options=REGRESSION), scene.truth)
    assert robust < 0.05
    assert regression > 0.5


def test_fragments_that_jump_between_markers(rng: np.random.Generator) -> None:
    """Some fragments switch to another marker half-way (a 0.3 m step in height): the
    Huber weights keep them from tilting the floor."""
    scene = make_scene(rng, tilt_deg=2.0)
    capture = scene.capture
    samples = capture.samples.copy()
    up = scene.truth.rotation[2]  # true vertical in the input frame
    lengths = capture.fragment_length
    for k in np.flatnonzero(lengths > 50)[::5]:
        start, stop = capture.fragment_offset[k], capture.fragment_offset[k + 1]
        samples[(start + stop) // 2 : stop] += 0.3 * up
    jumped = capture.with_samples(samples)
    error = tilt_error_deg(fit_floor(jumped, options=ROBUST), scene.truth)
    assert error < 0.05


def test_known_marker_groups_sharpen_a_jam(rng: np.random.Generator) -> None:
    """At 0.1 m/s each fragment travels centimetres; once fragments are known to hold
    the same marker (after labeling), all of a marker's fragments share one height."""
    scene = make_scene(rng, jam=True, speed=0.1, tilt_deg=1.5)
    n_markers = scene.markers_lane.shape[1] * 4
    point = scene.capture.fragment_point
    groups = np.where(point < n_markers, point, -1)
    grouped = tilt_error_deg(fit_floor(scene.capture, options=ROBUST, groups=groups), scene.truth)
    assert grouped < 0.01
    with pytest.raises(InvalidDataError, match="one per fragment"):
        fit_floor(scene.capture, options=ROBUST, groups=groups[:-1])


def test_height_groups() -> None:
    """A fragment cut where its height jumps; groups share only the first piece."""
    fragment = np.array([0, 0, 0, 0, 1, 1, 1, 2, 2])
    z = np.array([1.0, 1.0, 1.3, 1.3, 1.5, 1.5, 1.5, 1.0, 1.0])
    np.testing.assert_array_equal(
        _height_groups(fragment, z, None, 3), [0, 0, 1, 1, 2, 2, 2, 3, 3]
    )
    np.testing.assert_array_equal(
        _height_groups(fragment, z, np.array([7, -1, 7]), 3), [0, 0, 1, 1, 2, 2, 2, 0, 0]
    )


def test_head_rule_and_auto_fallback(rng: np.random.Generator) -> None:
    scene = make_scene(rng, tilt_deg=1.0, bob_m=0.0)
    # Head rule: the median head-marker level is put at head_height.
    options = LaneOptions(floor_height="head", head_height=1.80)
    fit = fit_floor_details(scene.capture, options=options)
    assert fit.height_rule == "head"
    heights = fit.alignment.apply(scene.capture.samples)[:, 2]
    assert np.quantile(heights, 0.875) == pytest.approx(1.80, abs=1e-9)
    # An input origin 5 m below the floor gives implausible heights: auto uses the head rule.
    lifted = scene.capture.with_samples(scene.capture.samples + 5.0 * scene.truth.rotation[2])
    fit = fit_floor_details(lifted, options=LaneOptions())
    assert fit.height_rule == "head"
    heads = fit.alignment.apply(lifted.samples)[:, 2]
    assert np.quantile(heads, 0.875) == pytest.approx(1.70, abs=1e-9)
    # Same data with the origin rule forced keeps the origin.
    forced = fit_floor_details(lifted, options=LaneOptions(floor_height="origin"))
    assert forced.height_rule == "origin"
    assert forced.alignment.translation[2] == 0.0


def test_static_capture_cannot_be_levelled() -> None:
    positions = np.tile(np.array([[[0.0, 0.0, 1.5], [1.0, 0.0, 1.4]]]), (100, 1, 1))
    capture = Capture.from_dense(positions, ["*0", "*1"], 100.0)
    with pytest.raises(EstimationError, match="do not travel"):
        fit_floor(capture, options=ROBUST)
    tiny = Capture.from_dense(positions[:3, :1], ["*0"], 100.0)
    with pytest.raises(EstimationError, match="at least 10"):
        fit_floor(tiny, options=ROBUST)


def test_summary_dict(rng: np.random.Generator) -> None:
    scene = make_scene(rng, seconds=5)
    summary = fit_floor_details(scene.capture, options=ROBUST).to_dict()
    assert summary["method"] == "robust"
    assert summary["tilt_deg"] == pytest.approx(2.0, abs=0.05)
    assert set(summary) >= {"height_rule", "normal", "residual_scale_m", "n_fragments"}


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"floor": "plane"}, "lane.floor"),
        ({"shape": "square"}, "lane.shape"),
        ({"floor_height": "sky"}, "lane.floor_height"),
        ({"radius": -1.0}, "lane.radius"),
        ({"straight_length": -1.0}, "straight_length"),
        ({"shape": "circle", "straight_length": 2.0}, "no straights"),
        ({"head_height": 4.0}, "head_height"),
        ({"max_samples": 5}, "max_samples"),
    ],
)
def test_options_are_validated(changes: dict[str, object], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        LaneOptions(**changes)  # type: ignore[arg-type]
