"""trajectories.csv, markers.csv and the PedPy text export."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from io_builders import make_capture

from crowdmocap.data import SOURCES, Labeling, Trajectories
from crowdmocap.geometry.lane import CircleLane
from crowdmocap.io import (
    read_markers_csv,
    read_trajectories_csv,
    to_pedpy,
    write_markers_csv,
    write_pedpy_txt,
    write_trajectories_csv,
)

ABSENT = SOURCES.index("absent")


def _trajectories(rng: np.random.Generator, n_frames: int = 30, n: int = 3) -> Trajectories:
    angle = np.linspace(0, 2, n_frames)[:, None] + np.arange(n)[None, :]
    positions = np.stack(
        (2 * np.cos(angle), 2 * np.sin(angle), 1.7 + 0.01 * rng.normal(size=angle.shape)), -1
    )
    source = rng.integers(0, ABSENT, size=(n_frames, n)).astype(np.int8)
    source[:4, 1] = ABSENT
    positions[:4, 1] = np.nan
    n_markers = rng.integers(0, 5, size=(n_frames, n)).astype(np.int8)
    return Trajectories(
        25.0, tuple(f"P{k + 1:02d}" for k in range(n)), positions, source, n_markers
    )


def test_trajectories_csv_round_trip(tmp_path: Path, rng: np.random.Generator) -> None:
    traj = _trajectories(rng)
    path = tmp_path / "trajectories.csv"
    write_trajectories_csv(path, traj, lane=CircleLane(2.0))
    lines = path.read_text().splitlines()
    assert lines[0] == ("participant,frame,time_s,x,y,z,source,n_markers,s_m,d_m,theta_rad,r_m")
    assert lines[1].startswith("P01,0,0.000000,2.000000,0.000000,")
    absent = lines[1 + 30]  # P02, frame 0
    assert absent.startswith("P02,0,0.000000,,,,absent,")
    assert absent.endswith(",,,,")
    row = lines[1 + 30 + 10].split(",")  # P02 frame 10
    theta, r = float(row[10]), float(row[11])
    assert theta == pytest.approx(
        np.mod(np.arctan2(float(row[4]), float(row[3])), 2 * np.pi), abs=1e-6
    )
    assert r == pytest.approx(2.0, abs=1e-6)
    back = read_trajectories_csv(path)
    assert back.participants == traj.participants
    assert back.frame_rate == pytest.approx(25.0, rel=1e-9)
    np.testing.assert_allclose(back.positions, traj.positions, atol=5e-7)
    np.testing.assert_array_equal(back.source, traj.source)
    np.testing.assert_array_equal(back.n_markers, traj.n_markers)
    # Deterministic bytes.
    other = tmp_path / "again.csv"
    write_trajectories_csv(other, traj, lane=CircleLane(2.0))
    assert other.read_bytes() == path.read_bytes()


def test_trajectories_csv_of_a_long_trial(tmp_path: Path, rng: np.random.Generator) -> None:
    traj = _trajectories(rng, n_frames=18_000, n=28)  # a quarter of a 12-minute trial
    write_trajectories_csv(tmp_path / "big.csv", traj)  # speed: make bench
    with (tmp_path / "big.csv").open() as handle:
        assert sum(1 for _ in handle) == 28 * 18_000 + 1


def test_markers_csv_round_trip(tmp_path: Path, rng: np.random.Generator) -> None:
    capture = make_capture(rng, labels=("A,1", "*1", '"q"', "*3", "*4"))
    n = capture.n_fragments
    participant = rng.integers(0, 2, n)
    status = rng.integers(0, 3, n).astype(np.int8)
    labeling = Labeling(
        capture, ("Alice", "Bob"), ("H", "L", "R", "N"), participant, rng.integers(0, 4, n), status
    )
    path = tmp_path / "markers.csv"
    write_markers_csv(path, labeling)
    assert path.read_text().splitlines()[0] == (
        "point,first_frame,last_frame,label,participant,marker,status"
    )
    table = read_markers_csv(path)
    assert len(table) == n
    np.testing.assert_array_equal(table.point, capture.fragment_point)
    np.testing.assert_array_equal(table.first_frame, capture.fragment_start)
    np.testing.assert_array_equal(table.last_frame, capture.fragment_stop - 1)
    assert list(table.label) == [capture.labels[p] for p in capture.fragment_point]
    labeled = status == 0
    assert list(table.status) == [("labeled", "ghost", "unassigned")[s] for s in status]
    assert set(table.participant[~labeled]) <= {""}
    assert list(table.participant[labeled]) == [("Alice", "Bob")[p] for p in participant[labeled]]


def test_pedpy_text_and_trajectory_data(tmp_path: Path, rng: np.random.Generator) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        pedpy = pytest.importorskip("pedpy")
    traj = _trajectories(rng)
    traj = Trajectories(
        65.0533447265625, traj.participants, traj.positions, traj.source, traj.n_markers
    )
    path = tmp_path / "trajectories.txt"
    write_pedpy_txt(path, traj)
    loaded = pedpy.load_trajectory_from_txt(trajectory_file=path)
    assert loaded.frame_rate == traj.frame_rate
    data = loaded.data.sort_values(["id", "frame"])
    assert sorted(set(data["id"])) == [1, 2, 3]
    assert len(data) == 3 * 30 - 4
    p2 = data[data["id"] == 2]
    assert p2["frame"].min() == 4
    np.testing.assert_allclose(p2["x"], traj.positions[4:, 1, 0], atol=5e-7)
    np.testing.assert_allclose(p2["y"], traj.positions[4:, 1, 1], atol=5e-7)
    memory = to_pedpy(traj)
    assert isinstance(memory, pedpy.TrajectoryData)
    assert memory.frame_rate == traj.frame_rate
    assert len(memory.data) == len(data)
