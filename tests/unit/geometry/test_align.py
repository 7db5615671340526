"""align_capture on hand-built tilted scenes: the lane frame is recovered."""

from __future__ import annotations

import numpy as np
import pytest
from geometry_scenes import make_scene, tilt_error_deg

from crowdmocap.geometry import (
    CircleLane,
    LaneOptions,
    OvalLane,
    align_capture,
    align_capture_details,
    to_cylindrical_coordinates,
    to_lane_coordinates,
)


def test_circle_scene(rng: np.random.Generator) -> None:
    scene = make_scene(rng, tilt_deg=2.5, shift=(3.0, -2.0))
    alignment, lane = align_capture(scene.capture, options=LaneOptions())
    assert isinstance(lane, CircleLane)
    assert tilt_error_deg(alignment, scene.truth) < 0.02
    # The true lane centre (input frame) lands on the origin; heights are exact.
    centre_input = scene.truth.invert(np.zeros(3))
    np.testing.assert_allclose(alignment.apply(centre_input), 0.0, atol=5e-3)
    true = scene.markers_lane.reshape(-1, 3)
    estimate = alignment.apply(scene.truth.invert(true))
    np.testing.assert_allclose(estimate[:, 2], true[:, 2], atol=2e-3)
    theta, r, _z = to_cylindrical_coordinates(lane, estimate)
    np.testing.assert_allclose(r, np.hypot(*true[:, :2].T), atol=5e-3)
    assert np.all((theta >= 0) & (theta < 2 * np.pi))


def test_oval_scene(rng: np.random.Generator) -> None:
    scene = make_scene(rng, lane=OvalLane(2.3, 1.65), tilt_deg=1.0, yaw_deg=65.0)
    alignment, floor, lane_fit = align_capture_details(scene.capture, options=LaneOptions())
    assert isinstance(lane_fit.lane, OvalLane)
    assert floor.method == "robust"
    true = scene.markers_lane.reshape(-1, 3)
    estimate = alignment.apply(scene.truth.invert(true))
    # The lane frame of an oval is defined up to a half turn about z.
    if np.mean(estimate[:, 0] * true[:, 0]) < 0:
        estimate[:, :2] *= -1
    np.testing.assert_allclose(estimate, true, atol=0.02)
    assert np.median(np.abs(estimate - true)) < 5e-3
    s, _d, z = to_lane_coordinates(lane_fit.lane, estimate)
    assert np.all((s >= 0) & (s < lane_fit.lane.length))
    np.testing.assert_array_equal(z, estimate[:, 2])


def test_paper_options(rng: np.random.Generator) -> None:
    scene = make_scene(rng, tilt_deg=1.0, seconds=10)
    alignment, lane = align_capture(
        scene.capture, options=LaneOptions(shape="circle", floor="regression")
    )
    assert isinstance(lane, CircleLane)
    assert tilt_error_deg(alignment, scene.truth) < 5.0


def test_crowd_of_28_for_60_s() -> None:
    """About 650k samples: the whole alignment costs well under a second of CPU."""
    scene = make_scene(
        np.random.default_rng(7),
        n_people=28,
        seconds=60,
        frame_rate=120,
        loss=0.3,
        n_moving_ghosts=200,
    )
    assert scene.capture.n_samples > 500_000
    alignment, _ = align_capture(scene.capture, options=LaneOptions())
    assert tilt_error_deg(alignment, scene.truth) < 0.02  # speed: make bench


@pytest.mark.parametrize("lane", [CircleLane(2.0), OvalLane(2.3, 1.65)], ids=["circle", "oval"])
def test_equivariance_to_the_input_frame(rng: np.random.Generator, lane: CircleLane) -> None:
    """Moving the input rigidly moves the alignment with it: same lane-frame heights.

    (With the head rule: the origin rule depends on where the input origin is. The lane
    fit keeps one point per 2 cm cell of the input grid, so horizontal positions move
    with the input to about a millimetre, not exactly.)
    """
    scene = make_scene(rng, lane=lane, tilt_deg=1.0, seconds=10)
    options = LaneOptions(floor_height="head")
    first, lane_a = align_capture(scene.capture, options=options)
    angle = 0.7
    turn = np.array(
        [[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]]
    )
    moved = scene.capture.with_samples(scene.capture.samples @ turn.T + [5.0, -1.0, 0.0])
    second, lane_b = align_capture(moved, options=options)
    a = first.apply(scene.capture.samples)
    b = second.apply(moved.samples)
    np.testing.assert_allclose(a[:, 2], b[:, 2], atol=1e-6)
    np.testing.assert_allclose(np.hypot(*a[:, :2].T), np.hypot(*b[:, :2].T), atol=3e-3)
    assert lane_a.length == pytest.approx(lane_b.length, abs=1e-2)
