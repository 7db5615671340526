"""Position error statistics, participant matching and the section 4.2 figures."""

from __future__ import annotations

import numpy as np
import pytest

from crowdmocap.data import Trajectories
from crowdmocap.errors import InvalidDataError
from crowdmocap.evaluation.metrics import (
    floor_tilt_error,
    match_by_distance,
    match_participants,
    position_error,
    position_errors,
    theta_r_differences,
)
from crowdmocap.geometry import CircleLane, OvalLane


def _trajectories(positions: np.ndarray, ids: list[str]) -> Trajectories:
    shape = positions.shape[:2]
    return Trajectories(
        100.0, tuple(ids), positions, np.zeros(shape, np.int8), np.full(shape, 4, np.int8)
    )


def _ring(n_frames: int = 200, n: int = 5, radius: float = 2.0) -> np.ndarray:
    """n people evenly spread on a circle walking at 1 m/s, z = 1.3 m."""
    t = np.arange(n_frames) / 100.0
    theta = (t[:, None] / radius) + np.linspace(0, 2 * np.pi, n, endpoint=False)[None, :]
    return np.stack(
        (radius * np.cos(theta), radius * np.sin(theta), np.full(theta.shape, 1.3)), axis=-1
    )


IDS = ["A", "B", "C", "D", "E"]


def test_identical_gives_zero() -> None:
    truth = _trajectories(_ring(), IDS)
    stats = position_error(truth, truth)
    for key in ("mean_m", "median_m", "p99_m", "max_m", "rms_m"):
        assert stats[key] == 0.0
    assert stats["n_evaluated"] == 200 * 5
    assert stats["n_missing"] == 0


def test_relabelled_participants_give_zero_error(rng: np.random.Generator) -> None:
    positions = _ring()
    truth = _trajectories(positions, IDS)
    order = rng.permutation(5)
    estimate = _trajectories(positions[:, order], [f"P{k:02d}" for k in range(1, 6)])
    mapping = match_participants(truth, estimate)
    assert mapping == {IDS[j]: f"P{k + 1:02d}" for k, j in enumerate(order)}
    assert position_error(truth, estimate)["max_m"] == 0.0


def test_known_offsets_and_missing_samples() -> None:
    positions = _ring()
    truth = _trajectories(positions, IDS)
    moved = positions.copy()
    moved[..., 0] += 0.03  # 3 cm in x
    moved[..., 2] += 0.04  # 4 cm in z
    moved[:10, 0] = np.nan  # 10 frames of participant A missing
    truth_missing = positions.copy()
    truth_missing[-5:, 1] = np.nan  # the truth of B is missing on 5 frames: not counted
    stats = position_error(_trajectories(truth_missing, IDS), _trajectories(moved, IDS))
    assert stats["mean_m"] == pytest.approx(0.03)
    assert stats["max_m"] == pytest.approx(0.03)
    assert stats["n_missing"] == 10
    assert stats["n_evaluated"] == 1000 - 10 - 5
    assert stats["missing_share"] == pytest.approx(10 / 995)
    three_d = position_error(truth, _trajectories(moved, IDS), horizontal=False)
    assert three_d["mean_m"] == pytest.approx(0.05)
    errors = position_errors(truth, _trajectories(moved, IDS))
    assert np.isinf(errors[:10, 0]).all()


def test_match_by_distance_leaves_out_partners_never_seen_together() -> None:
    positions = _ring(n_frames=20, n=3)
    truth, estimate = positions.copy(), positions[:, [2, 0]].copy()
    truth[10:, 1] = np.nan
    estimate[:10, 0] = np.nan  # truth 2 is seen on frames 10.. only: paired
    assert match_by_distance(truth, estimate).tolist() == [1, -1, 0]
    # The only partner of a participant is seen only where it is not.
    assert match_by_distance(truth[:, 1:2], estimate[:, 0:1]).tolist() == [-1]


def test_statistics_on_a_known_distribution() -> None:
    positions = np.zeros((100, 1, 3))
    estimate = positions.copy()
    estimate[:, 0, 1] = np.arange(1, 101) / 1000.0  # errors 1..100 mm
    stats = position_error(_trajectories(positions, ["A"]), _trajectories(estimate, ["A"]))
    assert stats["mean_m"] == pytest.approx(0.0505)
    assert stats["median_m"] == pytest.approx(0.0505)
    assert stats["max_m"] == pytest.approx(0.1)
    assert stats["p99_m"] == pytest.approx(np.quantile(np.arange(1, 101) / 1000, 0.99))
    assert stats["rms_m"] == pytest.approx(np.sqrt(np.mean((np.arange(1, 101) / 1000) ** 2)))


def test_fewer_estimated_participants_count_as_missing() -> None:
    positions = _ring()
    truth = _trajectories(positions, IDS)
    estimate = _trajectories(positions[:, [3, 0, 1]], ["x", "y", "z"])
    assert match_participants(truth, estimate) == {"D": "x", "A": "y", "B": "z"}
    stats = position_error(truth, estimate)
    assert stats["max_m"] == 0.0
    assert stats["n_missing"] == 2 * 200


def test_frames_must_agree() -> None:
    with pytest.raises(InvalidDataError, match="same frames"):
        position_error(_trajectories(_ring(10), IDS), _trajectories(_ring(11), IDS))


def test_theta_r_on_a_circle() -> None:
    lane = CircleLane(2.0)
    reference = _ring()
    # Turned by 0.01 rad and pushed 5 cm outwards; one participant sits across theta = 0.
    theta = np.arctan2(reference[..., 1], reference[..., 0]) + 0.01
    r = np.hypot(reference[..., 0], reference[..., 1]) + 0.05
    estimate = reference.copy()
    estimate[..., 0], estimate[..., 1] = r * np.cos(theta), r * np.sin(theta)
    figures = theta_r_differences(
        _trajectories(reference, IDS), _trajectories(estimate, IDS), lane
    )
    assert figures["theta_mean_diff_rad"] == pytest.approx(0.01)
    assert figures["theta_std_rad"] == pytest.approx(0.0, abs=1e-9)
    assert figures["theta_max_rad"] == pytest.approx(0.01)
    assert figures["r_mean_diff_m"] == pytest.approx(0.05)
    assert figures["r_max_m"] == pytest.approx(0.05)
    assert figures["n_evaluated"] == 1000


def test_theta_r_on_an_oval_uses_s_over_mean_radius() -> None:
    lane = OvalLane(2.3, 1.65)
    s = np.linspace(0, lane.length, 50, endpoint=False)[:, None]
    reference = np.concatenate((lane.from_lane(s, 0.1 * np.ones_like(s)), np.ones((50, 1, 1))), -1)
    shifted = lane.from_lane(s + 0.2, np.zeros_like(s))  # 0.2 m along, 0.1 m across
    estimate = np.concatenate((shifted, np.ones((50, 1, 1))), -1)
    figures = theta_r_differences(
        _trajectories(reference, ["A"]), _trajectories(estimate, ["A"]), lane
    )
    assert figures["theta_mean_diff_rad"] == pytest.approx(0.2 / lane.mean_radius)
    assert figures["theta_max_rad"] == pytest.approx(0.2 / lane.mean_radius)
    assert figures["r_mean_diff_m"] == pytest.approx(0.1)


def test_floor_tilt_error() -> None:
    angle = np.radians(0.03)
    tilted = np.array(
        [[1, 0, 0], [0, np.cos(angle), -np.sin(angle)], [0, np.sin(angle), np.cos(angle)]]
    )
    assert floor_tilt_error(np.eye(3), tilted) == pytest.approx(0.03, rel=1e-9)
    yaw = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
    assert floor_tilt_error(np.eye(3), yaw) == 0.0
    with pytest.raises(InvalidDataError, match=r"\(3, 3\)"):
        floor_tilt_error(np.eye(2), np.eye(3))
