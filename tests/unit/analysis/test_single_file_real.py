"""Single-file measures on real Jülich CroMa trajectories (16 walkers on an oval).

The file is ``ring/croma_female_16_1.txt`` of ``../shared/data`` (PeTrack text, 25 fps,
metres; the oval has 2.3 m straights and 1.65 m end radius, its long axis along y).
"""

from __future__ import annotations

import numpy as np

from crowdmocap.analysis import single_file_measures
from crowdmocap.data import SOURCE_ABSENT, SOURCE_MARKERS, Trajectories
from crowdmocap.geometry.lane import OvalLane


def _croma_trajectories(path) -> Trajectories:
    data = np.loadtxt(path, comments="#")
    ids = np.unique(data[:, 0]).astype(int)
    frames = data[:, 1].astype(int)
    n_frames = int(frames.max()) + 1
    xyz = data[:, 2:5]
    centre = 0.5 * (xyz[:, :2].min(axis=0) + xyz[:, :2].max(axis=0))
    # Long axis along x, centred on the oval: rotate by -90 degrees.
    lane_xy = np.stack((xyz[:, 1] - centre[1], -(xyz[:, 0] - centre[0])), axis=1)
    positions = np.full((n_frames, ids.size, 3), np.nan)
    who = np.searchsorted(ids, data[:, 0].astype(int))
    positions[frames, who, :2] = lane_xy
    positions[frames, who, 2] = xyz[:, 2]
    present = np.isfinite(positions[..., 0])
    source = np.where(present, SOURCE_MARKERS, SOURCE_ABSENT).astype(np.int8)
    return Trajectories(
        25.0, tuple(f"{i}" for i in ids), positions, source, present.astype(np.int8)
    )


def test_croma_headways_tile_the_lane_and_speeds_are_walking(shared_data):
    traj = _croma_trajectories(shared_data / "ring" / "croma_female_16_1.txt")
    lane = OvalLane(2.3, 1.65)
    m = single_file_measures(traj, lane)
    complete = np.isfinite(traj.positions[..., 0]).all(axis=1)
    assert complete.sum() > 1000
    # Exact invariant: the headways of all walkers on a frame add up to the lane length.
    np.testing.assert_allclose(m["headway_m"][complete].sum(axis=1), lane.length, rtol=1e-9)
    np.testing.assert_allclose(
        (1 / m["density_1_m"][complete]).sum(axis=1), lane.length, rtol=1e-9
    )
    # Everybody walks one way, at a walking pace, and nobody is ahead of itself.
    speed = m["speed_m_s"][complete]
    assert 0.1 < float(np.median(speed)) < 1.5
    assert float(np.mean(speed > 0)) > 0.95
    ahead = m["predecessor"][complete]
    assert (ahead != np.arange(traj.n_participants)[None, :]).all()
    # 16 walkers: the mean density is 16 / length.
    np.testing.assert_allclose(
        np.mean(1 / m["density_1_m"][complete]), lane.length / 16, rtol=1e-9
    )
