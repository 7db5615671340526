"""Degenerate scenes for labeling (issue 7): still people, common gaps, too many asked."""

from __future__ import annotations

import numpy as np
import pytest

from crowdmocap.geometry.lane import CircleLane
from crowdmocap.labeling import label_capture
from crowdmocap.labeling.linking import estimate_participant_count

from ._metrics import score_scene
from ._scenes import make_scene, single_file

LANE = CircleLane(2.0)


def test_a_still_participant_takes_the_crowd_direction(rng):
    """Three walkers go clockwise; a fourth, facing the same way out of their reach for
    the 3 s of the trial, sways back and forth in place (a jam) and gets nowhere. The
    sign of its steps says nothing: its L and R come from the crowd's direction."""
    n_frames = 360
    t = np.arange(n_frames) / 120.0
    spacing = LANE.length / 4
    s = np.empty((n_frames, 4))
    s[:, :3] = -(np.arange(3)[None, :] * spacing + 0.9 * t[:, None])
    s[:, 3] = 2.0 + 0.08 * np.sin(2 * np.pi * t / 1.2)
    d = np.zeros_like(s)
    scene = make_scene(s, d, rng=rng, direction=-1.0, loss=0.0)
    result = label_capture(scene.capture, LANE, n_participants=4)
    scores = score_scene(scene, result)
    assert scores.right_participant >= 0.999
    assert scores.right_name_strict >= 0.995
    assert np.all(np.asarray(result.info["direction"]) == -1.0)


@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_nobody_moves_the_direction_comes_from_the_body(rng, direction):
    """Four people stand still around the ring: nobody walks, so the side of N (next to
    R) and of L give each body's orientation."""
    n_frames = 240
    s = np.broadcast_to(np.arange(4) * LANE.length / 4, (n_frames, 4)).copy()
    d = np.zeros_like(s)
    scene = make_scene(s, d, rng=rng, direction=direction, loss=0.0, noise_m=0.001)
    result = label_capture(scene.capture, LANE, n_participants=4)
    scores = score_scene(scene, result)
    assert scores.right_participant >= 0.999
    assert scores.right_name_strict >= 0.995


def test_the_count_ignores_frames_where_nobody_is_seen():
    """Three walkers seen on the first and last 200 frames only, 600 frames with no one
    in between: the count is 3 (not 0, the count of the empty frames)."""
    n = 1000
    t = np.arange(n) / 120
    pos = np.full((n, 6), np.nan)
    for k in range(3):
        pos[:200, k] = 3.0 * k + t[:200]
        pos[800:, 3 + k] = 3.0 * k + t[800:]
    count, info = estimate_participant_count(pos, LANE.length)
    assert count == 3
    assert info["frames_without_anyone"] == 600


@pytest.mark.parametrize("given", [None, 5])
def test_a_long_gap_for_everyone_is_bridged_in_single_file_order(rng, given):
    """Five walkers in single file, nobody seen for 10 s (2 s to 12 s): the k-th walker
    after the gap is the k-th before it, the rotation fixed by the positions predicted
    at each walker's speed; the count is found, and a warning says so."""
    s, d = single_file(5, 14.0, rng=rng, frame_rate=60.0)
    hidden = np.zeros(s.shape, dtype=bool)
    hidden[120:720] = True
    scene = make_scene(s, d, rng=rng, frame_rate=60.0, loss=0.1, hidden=hidden)
    with pytest.warns(UserWarning, match="Nobody is seen for 10.0 s"):
        result = label_capture(scene.capture, LANE, n_participants=given)
    scores = score_scene(scene, result)
    assert scores.n_participants == 5
    assert scores.right_participant >= 0.99
    assert sum("gap where nobody is seen" in dec.detail for dec in result.decisions) == 5


def test_more_participants_asked_than_present_leaves_them_absent(rng):
    """Six walkers for 3 s, with dropouts, and eight asked for: pieces of a walker are
    not made into extra participants (they cannot coexist with their own walker), so
    six participants are found and all their samples go to the right one."""
    s, d = single_file(6, 3.0, rng=rng, frame_rate=60.0)
    hidden = np.zeros(s.shape, dtype=bool)
    hidden[70:100, 1] = True  # a 0.5 s whole-body dropout
    scene = make_scene(s, d, rng=rng, frame_rate=60.0, loss=0.2, hidden=hidden)
    result = label_capture(scene.capture, LANE, n_participants=8)
    assert result.info["n_participants_found"] == 6
    assert len(result.participants) == 8
    assert score_scene(scene, result).right_participant >= 0.99
    assert any("only 6 of 8" in dec.detail for dec in result.decisions)
