"""Single-file measures on hand-built scenes with known answers."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from crowdmocap.analysis import (
    ANALYSIS_COLUMNS,
    single_file_measures,
    walking_direction,
    write_analysis_csv,
)
from crowdmocap.data import Trajectories
from crowdmocap.errors import InvalidDataError
from crowdmocap.geometry.lane import CircleLane

RADIUS = 2.0


def ring_walkers(
    n_people: int, speed: float, *, n_frames: int = 400, rate: float = 100.0, phase: float = 0.3
) -> Trajectories:
    """``n_people`` equally spaced walkers at constant signed speed (m/s) on a 2 m ring."""
    t = np.arange(n_frames) / rate
    theta = (
        phase + 2 * np.pi * np.arange(n_people)[None, :] / n_people + speed / RADIUS * t[:, None]
    )
    positions = np.stack(
        (RADIUS * np.cos(theta), RADIUS * np.sin(theta), np.full_like(theta, 1.6)), axis=-1
    )
    shape = theta.shape
    return Trajectories(
        rate,
        tuple(f"P{i + 1:02d}" for i in range(n_people)),
        positions,
        np.zeros(shape, np.int8),
        np.full(shape, 4, np.int8),
    )


@pytest.mark.parametrize("speed", [0.8, -1.1])
@pytest.mark.parametrize("density", ["voronoi", "headway"])
def test_equally_spaced_walkers_either_direction(speed: float, density: str) -> None:
    lane = CircleLane(RADIUS)
    n = 7
    measures = single_file_measures(ring_walkers(n, speed), lane, density=density)
    assert int(measures["direction"]) == (1 if speed > 0 else -1)
    np.testing.assert_allclose(measures["speed_m_s"], abs(speed), rtol=1e-9)
    np.testing.assert_allclose(measures["ds_dt_m_s"], speed, rtol=1e-9)
    np.testing.assert_allclose(measures["headway_m"], lane.length / n, rtol=1e-9)
    np.testing.assert_allclose(measures["headway_behind_m"], lane.length / n, rtol=1e-9)
    np.testing.assert_allclose(measures["density_1_m"], n / lane.length, rtol=1e-9)
    np.testing.assert_allclose(measures["time_headway_s"], lane.length / n / abs(speed), rtol=1e-9)
    # The one ahead: next index when walking counter-clockwise, previous otherwise.
    step = 1 if speed > 0 else -1
    expected = (np.arange(n) + step) % n
    assert (measures["predecessor"] == expected[None, :]).all()
    np.testing.assert_allclose(measures["time_s"], np.arange(400) / 100.0)


def test_uneven_spacing_headways_and_voronoi_density() -> None:
    lane = CircleLane(RADIUS)
    length = lane.length
    s0 = np.array([0.0, 1.0, 3.0, 6.0])  # gaps ahead (ccw): 1, 2, 3, L - 6
    rate, n_frames, speed = 50.0, 100, 0.5
    s = s0[None, :] + speed * np.arange(n_frames)[:, None] / rate
    theta = s / RADIUS
    positions = np.stack((RADIUS * np.cos(theta), RADIUS * np.sin(theta), np.zeros_like(s)), -1)
    traj = Trajectories(
        rate,
        ("a", "b", "c", "d"),
        positions,
        np.zeros(s.shape, np.int8),
        np.zeros(s.shape, np.int8),
    )
    m = single_file_measures(traj, lane)
    ahead = np.array([1.0, 2.0, 3.0, length - 6.0])
    behind = np.roll(ahead, 1)
    np.testing.assert_allclose(m["headway_m"], np.broadcast_to(ahead, s.shape), atol=1e-9)
    np.testing.assert_allclose(m["headway_behind_m"], np.broadcast_to(behind, s.shape), atol=1e-9)
    np.testing.assert_allclose(m["density_1_m"][0], 2 / (ahead + behind), rtol=1e-9)
    m2 = single_file_measures(traj, lane, density="headway")
    np.testing.assert_allclose(m2["density_1_m"][0], 1 / ahead, rtol=1e-9)


def test_absent_participant_is_skipped_and_nan() -> None:
    lane = CircleLane(RADIUS)
    traj = ring_walkers(4, 1.0, n_frames=200)
    positions = np.array(traj.positions)
    positions[50:60, 1] = np.nan
    source = np.array(traj.source)
    source[50:60, 1] = 5
    gappy = Trajectories(traj.frame_rate, traj.participants, positions, source, traj.n_markers)
    m = single_file_measures(gappy, lane)
    assert np.isnan(m["headway_m"][50:60, 1]).all()
    assert np.isnan(m["speed_m_s"][55, 1])
    assert (m["predecessor"][50:60, 1] == -1).all()
    # Participant 0 (behind the absent one) now reaches participant 2: half the ring.
    np.testing.assert_allclose(m["headway_m"][55, 0], lane.length / 2, rtol=1e-9)
    assert (m["predecessor"][55, 0] == 2).all()
    np.testing.assert_allclose(m["headway_m"][100], lane.length / 4, rtol=1e-9)


def test_stopped_walkers_have_no_time_headway() -> None:
    m = single_file_measures(ring_walkers(3, 0.0, n_frames=20), CircleLane(RADIUS))
    assert np.isnan(m["time_headway_s"]).all()
    np.testing.assert_allclose(m["speed_m_s"], 0.0, atol=1e-12)


def test_options_are_checked() -> None:
    traj = ring_walkers(2, 1.0, n_frames=10)
    with pytest.raises(InvalidDataError, match="density"):
        single_file_measures(traj, CircleLane(RADIUS), density="kernel")
    with pytest.raises(InvalidDataError, match="direction"):
        single_file_measures(traj, CircleLane(RADIUS), direction=0)
    with pytest.raises(InvalidDataError, match="speed_window_s"):
        single_file_measures(traj, CircleLane(RADIUS), speed_window_s=0.0)
    assert walking_direction(np.array([np.nan])) == 1
    assert walking_direction(np.array([-1.0, -2.0, 3.0])) == -1


def test_analysis_csv_round_trip(tmp_path) -> None:
    lane = CircleLane(RADIUS)
    traj = ring_walkers(5, -0.9, n_frames=30, rate=120.0)
    path = tmp_path / "analysis.csv"
    write_analysis_csv(path, traj, lane)
    with path.open(newline="") as handle:
        rows = list(csv.reader(handle))
    assert tuple(rows[0]) == ANALYSIS_COLUMNS
    assert len(rows) == 1 + 5 * 30
    assert rows[1][:3] == ["P01", "0", "0.000000"]
    assert rows[31][:2] == ["P02", "0"]
    body = np.array([[float(v) for v in row[2:]] for row in rows[1:]])
    np.testing.assert_allclose(body[:, 2], 0.9, atol=1e-4)
    np.testing.assert_allclose(body[:, 3], lane.length / 5, atol=1e-4)
    np.testing.assert_allclose(body[:, 5], 5 / lane.length, atol=1e-4)
    np.testing.assert_allclose(body[1, 0], 1 / 120.0, atol=1e-6)
    first = path.read_bytes()
    write_analysis_csv(path, traj, lane)
    assert path.read_bytes() == first
