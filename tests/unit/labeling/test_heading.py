"""Bodies that face where they walk, not along the lane.

A walker drifting across the lane at half its speed along it faces 26.6 degrees off
the lane's direction (when its torso follows its walk): its shoulders, 0.4 m apart,
are 0.18 m apart along the lane, beyond the paper's 0.13 m grouping rule.
"""

from __future__ import annotations

import numpy as np

from crowdmocap.data import Capture
from crowdmocap.geometry.lane import CircleLane
from crowdmocap.labeling._tables import SampleTable, walking_heading
from crowdmocap.labeling.assignment import ParticipantTracks, track_heading
from crowdmocap.labeling.grouping import group_fragments
from crowdmocap.labeling.options import LabelingOptions

RATE = 120.0
SLOPE = 0.5  # across the lane per metre along it


def _walker(lane: CircleLane, s0: float, n: int, *, faces_walk: bool = True) -> np.ndarray:
    """H, L, R, N of a walker at 0.5 m/s drifting outwards; ``(n, 4, 3)`` metres."""
    t = np.arange(n) / RATE
    s = s0 + 0.5 * t
    d = -0.25 + SLOPE * 0.5 * t
    phi = np.arctan(SLOPE) if faces_walk else 0.0
    forward = np.array([np.cos(phi), np.sin(phi)])  # in (s, d)
    left = np.array([np.sin(phi), -np.cos(phi)])  # d points outwards: left is inwards
    rig = [(0.0, 0.0, 1.7), (0.0, 0.2, 1.4), (0.0, -0.2, 1.4), (-0.03, -0.12, 1.41)]
    out = np.empty((n, 4, 3))
    for k, (f, lat, z) in enumerate(rig):
        off = f * forward + lat * left
        out[:, k, :2] = lane.from_lane(s + off[0], d + off[1])
        out[:, k, 2] = z
    return out


def _capture(dense: np.ndarray) -> Capture:
    return Capture.from_dense(dense, [f"*{k}" for k in range(dense.shape[1])], RATE, units="m")


def test_walking_heading_of_a_drifting_marker_and_of_a_standing_one():
    lane = CircleLane(2.0)
    n = 240
    dense = np.full((n, 2, 3), np.nan)
    dense[:, 0] = _walker(lane, 1.0, n)[:, 0]
    dense[:, 1, :2] = lane.from_lane(np.full(n, 5.0), np.zeros(n))  # standing
    dense[:, 1, 2] = 1.7
    cap = _capture(dense)
    table = SampleTable.build(cap, lane)
    heading = walking_heading(cap, table)
    walking = table.fragment == 0
    np.testing.assert_allclose(heading[walking], np.arctan(SLOPE), atol=0.01)
    assert np.all(heading[~walking] == 0.0)


def test_track_heading_follows_the_centre_and_is_zero_where_unseen():
    n = 240
    s = 0.5 * np.arange(n)[:, None] / RATE
    d = SLOPE * s
    d[:50] = np.nan
    seen = np.isfinite(d)
    seen[150:170] = False  # the walker hidden: its track there is a guess
    ptracks = ParticipantTracks(s, d, seen, 12.0)
    heading = track_heading(ptracks, RATE)[:, 0]
    np.testing.assert_allclose(heading[100:150], np.arctan(SLOPE), atol=1e-9)
    np.testing.assert_allclose(heading[170:200], np.arctan(SLOPE), atol=1e-9)
    assert np.all(heading[:50] == 0.0)
    assert np.all(heading[150:170] == 0.0)


def test_shoulders_of_a_turned_body_group_and_two_walkers_do_not():
    """Two walkers 0.6 m apart along the lane, both turned 26.6 degrees with their
    walk, their heads unseen: each one's three shoulder markers make one group
    (measured along the lane, L is 0.17 m from N and 0.18 m from R, and was kept
    apart), and no group holds markers of both."""
    lane = CircleLane(2.0)
    n = 240
    shoulders = [1, 2, 3]
    dense = np.concatenate(
        (_walker(lane, 1.0, n)[:, shoulders], _walker(lane, 1.6, n)[:, shoulders]), axis=1
    )
    cap = _capture(dense)
    table = SampleTable.build(cap, lane)
    options = LabelingOptions()
    grouping = group_fragments(cap, table, eligible=np.ones(6, bool), options=options)
    first, second = grouping.group[:3], grouping.group[3:]
    assert np.all(first == first[0])
    assert np.all(second == second[0])
    assert first[0] != second[0]
