"""Single-file walking: order kept, no overlap, speed falls with density like real data."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from crowdmocap.errors import ConfigError, InvalidDataError
from crowdmocap.simulation import SceneOptions
from crowdmocap.simulation.lanes import make_lane
from crowdmocap.simulation.walking import (
    equilibrium_speed,
    read_petrack,
    simulate_walk,
    walk_from_trajectories,
)


def _walk(n: int, rng: np.random.Generator, seconds: float = 60.0, direction: int = 1):
    options = SceneOptions(n_participants=n, duration_s=seconds, direction=direction)
    lane = make_lane("circle", radius=2.0, straight_length=0.0, end_radius=1.0)
    return simulate_walk(options, lane, int(seconds * 120), rng=rng), lane


@pytest.mark.parametrize("direction", [1, -1])
def test_order_is_kept_and_people_never_overlap(rng: np.random.Generator, direction: int):
    walk, lane = _walk(28, rng, seconds=30.0, direction=direction)
    progress = direction * walk.s
    gaps = np.diff(progress, axis=1)
    wrap = progress[:, 0] + lane.length - progress[:, -1]
    assert np.all(gaps > 0.2)  # ahead of the follower by more than 0.8 x min spacing
    assert np.all(wrap > 0.2)
    assert np.all(np.diff(progress, axis=0) > -1e-3)  # never walks backwards
    assert np.all(walk.speed >= 0)


def test_stop_and_go_at_high_density(rng: np.random.Generator):
    walk, _ = _walk(28, rng)
    stopped = (walk.speed < 0.05).mean()
    assert 0.02 < stopped < 0.9
    assert walk.speed.max() > 0.2


def test_speed_falls_with_density(rng: np.random.Generator):
    speeds = [float(_walk(n, rng)[0].speed.mean()) for n in (8, 16, 28)]
    assert speeds[0] > speeds[1] > speeds[2]
    # Against the real single-file data (binned means of the Jülich corpus, 1/m -> m/s):
    # rho 0.64 -> ~0.9-1.1, rho 1.27 -> ~0.3-0.5, rho 2.23 -> ~0.05-0.15.
    assert 0.7 < speeds[0] < 1.3
    assert 0.25 < speeds[1] < 0.6
    assert 0.03 < speeds[2] < 0.2


def test_equilibrium_speed_is_the_collision_free_speed_function():
    v = equilibrium_speed(
        np.array([0.5, 1.0, 2.0, 3.0]), time_gap_s=1.0, min_spacing_m=0.36, desired_speed_mps=1.2
    )
    np.testing.assert_allclose(v, [1.2, 0.64, 0.14, 0.0])


@pytest.mark.shared
def test_matches_the_real_speed_density_relation(shared_data: Path, rng: np.random.Generator):
    """Simulated mean speed per density within 0.15 m/s of the real data's median."""
    real = np.concatenate(
        [
            np.loadtxt(shared_data / "fundamental_diagrams" / name, comments="#")
            for name in (
                "01_FD_germany_seyfried2005_all.txt",
                "21_stopAndGoWavesCaserne_germany_seyfried2010_all.txt",
                "09_gender_mixed_palestine_subaih2019_all.txt",
            )
        ]
    )
    for n in (16, 24, 28):
        walk, lane = _walk(n, rng)
        rho = n / lane.length
        near = np.abs(real[:, 0] - rho) < 0.1
        assert abs(walk.speed.mean() - np.median(real[near, 1])) < 0.15


@pytest.mark.shared
def test_replays_real_oval_trajectories(shared_data: Path, rng: np.random.Generator):
    path = shared_data / "ring" / "croma_female_08_1.txt"
    rows, rate = read_petrack(path)
    assert rate == 25.0
    options = SceneOptions(lane="oval", from_trajectories=str(path), duration_s=10.0)
    lane = make_lane("oval", radius=2.0, straight_length=2.3, end_radius=1.65)
    walk = walk_from_trajectories(options, lane, rng=rng)
    assert walk.s.shape == (1200, np.unique(rows[:, 0]).size)
    assert np.all(np.abs(walk.d) <= 0.4 - 0.15 + 1e-9)
    progress = walk.s - walk.s[0, 0]
    assert np.all(np.diff(progress[:, 0]) > -0.01)  # walks forward (counter-clockwise)
    assert 0.2 < walk.speed.mean() < 1.6


@pytest.mark.shared
def test_replay_may_start_later_in_the_file(shared_data: Path):
    """``trajectories_start_s`` replays the same walk from later on (the jams of a
    trial under way); a start beyond the file's common span is refused."""
    path = str(shared_data / "ring" / "croma_female_08_1.txt")
    lane = make_lane("oval", radius=2.0, straight_length=2.3, end_radius=1.65)

    def walk(start: float):
        options = SceneOptions(
            lane="oval", from_trajectories=path, duration_s=10.0, trajectories_start_s=start
        )
        return walk_from_trajectories(options, lane, rng=np.random.default_rng(3))

    early, late = walk(0.0), walk(5.0)
    assert late.s.shape == early.s.shape
    np.testing.assert_allclose(late.s[:600], early.s[600:], atol=1e-9)
    np.testing.assert_allclose(late.d[:600], early.d[600:], atol=1e-9)
    assert late.info["start_time_s"] == pytest.approx(early.info["start_time_s"] + 5.0)
    with pytest.raises(InvalidDataError, match="trajectories_start_s"):
        walk(1e4)
    with pytest.raises(ConfigError, match="trajectories_start_s"):
        SceneOptions(lane="oval", from_trajectories=path, trajectories_start_s=-1.0)
