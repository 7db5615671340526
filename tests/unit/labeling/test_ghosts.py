"""Ghost rules: the paper's duration rule, implausible markers, static reflections."""

from __future__ import annotations

import numpy as np

from crowdmocap.data import Capture
from crowdmocap.geometry.lane import CircleLane
from crowdmocap.labeling._tables import SampleTable
from crowdmocap.labeling.ghosts import (
    implausible_fragments,
    short_fragments,
    static_fragments,
    static_reflections,
    still_in_moving_crowd,
)
from crowdmocap.labeling.options import LabelingOptions
from crowdmocap.labeling.tracks import FlowField, build_group_tracks

LANE = CircleLane(2.0)


def _capture(tracks: list[tuple[int, np.ndarray]], n_frames: int) -> Capture:
    dense = np.full((n_frames, len(tracks), 3), np.nan)
    for k, (start, pos) in enumerate(tracks):
        dense[start : start + len(pos), k] = pos
    return Capture.from_dense(dense, [f"*{k}" for k in range(len(tracks))], 120.0, units="m")


def _static(n: int, s: float = 1.0, d: float = 0.0, z: float = 1.4) -> np.ndarray:
    xy = LANE.from_lane(np.full(n, s), np.full(n, d))
    return np.column_stack((xy, np.full(n, z)))


def test_duration_rule():
    """The paper: fragments under one second are ghosts (119 frames yes, 120 no)."""
    cap = _capture([(0, _static(119)), (200, _static(120))], 400)
    assert short_fragments(cap, 1.0).tolist() == [True, False]


def test_implausible_markers():
    """On the floor, above any head, or outside the lane: no body carries them."""
    cap = _capture(
        [
            (0, _static(10, z=0.1)),
            (0, _static(10, z=2.8)),
            (0, _static(10, d=1.5)),
            (0, _static(10)),
        ],
        20,
    )
    table = SampleTable.build(cap, LANE)
    assert implausible_fragments(cap, table, LabelingOptions()).tolist() == [
        True,
        True,
        True,
        False,
    ]


def test_reflection_in_a_moving_crowd_but_not_in_a_jam():
    """A static marker is a reflection only when the crowd's flow around it moves.

    The same static marker in a still crowd (a jam) could be a participant standing.
    """
    cap = _capture([(0, _static(600)), (0, _static(100))], 600)
    table = SampleTable.build(cap, LANE)
    options = LabelingOptions()
    still = static_fragments(cap, options)
    assert still.tolist() == [True, False]  # the short one is not long-lived
    moving = FlowField(np.full((40, 25), 0.8), 0.25, LANE.length / 25, LANE.length)
    jam = FlowField(np.zeros((40, 25)), 0.25, LANE.length / 25, LANE.length)
    assert still_in_moving_crowd(cap, table, still, moving, options).tolist() == [True, False]
    assert still_in_moving_crowd(cap, table, still, jam, options).tolist() == [False, False]


def test_swaying_marker_is_not_static():
    """A marker that moves more than the static radius is not static."""
    n = 600
    pos = _static(n)
    pos[:, 0] += 0.1 * np.sin(np.arange(n) / 60)
    cap = _capture([(0, pos)], n)
    assert not static_fragments(cap, LabelingOptions())[0]


def test_flickering_reflection_pieces_are_reflections_in_a_moving_crowd():
    """A reflection that flickers comes back every 1.2 s as a new, lone fragment: each
    piece, shorter than ``static_min_duration_s`` (2 s), would be kept as a track and
    could head a walker's chain. As a group (one marker at a time) static for 1 s or
    more while the crowd around it moves, it is a reflection; in a jam it is not, nor
    is a piece of 0.5 s."""
    cap = _capture([(0, _static(144)), (200, _static(60))], 400)
    table = SampleTable.build(cap, LANE)
    tracks = build_group_tracks(cap, table, np.array([0, 1]), 2)
    moving = FlowField(np.full((40, 25), 0.8), 0.25, LANE.length / 25, LANE.length)
    jam = FlowField(np.zeros((40, 25)), 0.25, LANE.length / 25, LANE.length)
    options = LabelingOptions()
    assert static_reflections(tracks, moving, 120.0, options).tolist() == [True, False]
    assert static_reflections(tracks, jam, 120.0, options).tolist() == [False, False]
    longer = LabelingOptions(static_group_min_duration_s=2.0)
    assert static_reflections(tracks, moving, 120.0, longer).tolist() == [False, False]
