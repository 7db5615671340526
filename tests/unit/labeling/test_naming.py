"""Marker naming (H, L, R, N) and the splitting of fragments that jump."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from crowdmocap.data import STATUS_LABELED, Capture
from crowdmocap.geometry.lane import CircleLane
from crowdmocap.labeling import LabelingOptions, label_capture, naming
from crowdmocap.labeling.naming import find_jumps, split_jumps

from . import _scenes
from ._metrics import score_scene
from ._scenes import make_scene, single_file

LANE = CircleLane(2.0)


@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_n_and_r_told_apart(rng, direction):
    """N (inner right shoulder) and R (outer) sit 10 cm apart: no swap in a clean scene.

    With 30 % loss, most frames show only some of the four markers: the body centre
    comes from the markers named so far, smoothed over time.
    """
    s, d = single_file(8, 10.0, rng=rng, direction=direction)
    scene = make_scene(s, d, rng=rng, direction=direction, loss=0.3)
    result = label_capture(scene.capture, LANE, n_participants=8)
    scores = score_scene(scene, result)
    assert scores.right_name_strict >= 0.995


def test_l_is_on_the_left_of_the_walking_direction(rng):
    """Clockwise walkers have L on the outside of the ring (larger radius)."""
    s, d = single_file(4, 6.0, rng=rng, direction=-1.0)
    scene = make_scene(s, d, rng=rng, direction=-1.0, loss=0.0)
    result = label_capture(scene.capture, LANE, n_participants=4)
    cap = result.capture
    radius = {}
    for name in ("L", "R"):
        frags = np.flatnonzero(result.marker == result.markers.index(name))
        rows = np.concatenate(
            [np.arange(cap.fragment_offset[f], cap.fragment_offset[f + 1]) for f in frags]
        )
        radius[name] = np.hypot(cap.samples[rows, 0], cap.samples[rows, 1]).mean()
    assert radius["L"] > radius["R"]


def test_find_and_split_jumps():
    """A 20 cm step between two frames splits the fragment; rows stay in order."""
    pos = np.zeros((10, 1, 3))
    pos[:, 0, 0] = np.arange(10) * 0.01
    pos[6:, 0, 1] = 0.2
    cap = Capture.from_dense(pos, ["*0"], 120.0, units="m")
    options = LabelingOptions()
    assert find_jumps(cap, options).tolist() == [6]
    split, parent = split_jumps(cap, options)
    assert split.n_fragments == 2
    assert split.fragment_start.tolist() == [0, 6]
    assert parent.tolist() == [0, 0]
    np.testing.assert_array_equal(split.samples, cap.samples)


def test_no_jump_in_a_smooth_fragment():
    """Walking speed (1 cm per frame) never splits a fragment."""
    pos = np.zeros((50, 1, 3))
    pos[:, 0, 0] = np.arange(50) * 0.012
    cap = Capture.from_dense(pos, ["*0"], 120.0, units="m")
    split, _ = split_jumps(cap, LabelingOptions())
    assert split is cap


def test_a_jump_to_a_marker_close_by_splits_the_fragment(rng):
    """A point passes from N to R, 5.6 cm away (an independent 16-person circle):
    under the 6 cm step limit, but the step differs from the steps before and after
    by as much. Measurement noise of 1 mm on a walker at 0.6 m/s splits nothing,
    nor does a 3.5 cm jump of another point (the limit is 4 cm)."""
    n = 200
    pos = np.zeros((n, 2, 3))
    pos[:, :, 0] = np.arange(n)[:, None] * 0.005
    pos += rng.normal(0.0, 0.001, pos.shape)
    pos[120:, 0, 1] += 0.056
    pos[80:, 1, 1] += 0.035
    cap = Capture.from_dense(pos, ["*0", "*1"], 120.0, units="m")
    assert find_jumps(cap, LabelingOptions()).tolist() == [120]
    assert find_jumps(cap, LabelingOptions(jump_change_m=0.06)).size == 0


def test_torsos_turned_from_the_lane_and_from_their_walk(monkeypatch):
    """Six walkers follow the lane but turn their torsos up to 40 degrees either way
    (a 4 s sway, each its own phase; 30 % loss): neither the lane nor the walking
    direction is the body's. Turned 40 degrees, a shoulder alone is 0.13 m along the
    lane from where it belongs, over the naming's misfit limit. The shoulder line
    measured by the named L and R reads the offsets along the body itself: 99.9 %
    right participant, 97.2 % without it (the chains' pooled fit keeps some of the
    turned pieces even so)."""
    rng = np.random.default_rng(1)
    s, d = single_file(6, 10.0, rng=rng)
    t = np.arange(s.shape[0])[:, None] / 120.0
    turn = np.radians(40.0) * np.sin(2 * np.pi * t / 4.0 + np.arange(6)[None, :])
    scene = make_scene(s, d, rng=rng, loss=0.3, turn=turn)
    scores = score_scene(scene, label_capture(scene.capture, LANE, n_participants=6))
    assert scores.right_participant >= 0.99
    assert scores.right_name_strict >= 0.99
    monkeypatch.setattr(naming, "_shoulder_heading", lambda *args: None)
    without = score_scene(scene, label_capture(scene.capture, LANE, n_participants=6))
    assert without.right_participant < scores.right_participant - 0.02


def _turning_scenes(
    turn_of: Callable[[np.ndarray, np.random.Generator], np.ndarray],
    former: LabelingOptions,
    **scene: float,
) -> tuple[list[float], list[float]]:
    """Right-participant shares of six walkers on three seeded scenes whose torsos turn
    by ``turn_of(t, rng)`` (30 % loss), with the default options and with ``former``."""
    now, before = [], []
    for seed in (1, 2, 3):
        rng = np.random.default_rng(seed)
        s, d = single_file(6, 10.0, rng=rng)
        t = np.arange(s.shape[0])[:, None] / 120.0
        case = make_scene(s, d, rng=rng, loss=0.3, turn=turn_of(t, rng), **scene)
        for options, out in ((LabelingOptions(), now), (former, before)):
            result = label_capture(case.capture, LANE, n_participants=6, options=options)
            out.append(score_scene(case, result).right_participant)
    return now, before


def test_long_fragments_of_torsos_turning_away_keep_their_names():
    """Six walkers turn their torsos from the lane by up to 55 degrees over the last
    4 s of a 10 s trial (30 % loss), as walkers slowing down at a trial's end may: a
    long shoulder fragment drifts from its role's offsets as the turn grows. Long
    fragments (0.5 s and more) are rarely ghosts and are held to a misfit limit 1.25
    times the short ones' (0.125 m); at the short ones' 0.1 m they fell out (three
    scenes: 98.8 against 97.8 % right participant on average)."""

    def turn(t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return np.radians(55.0) * np.clip((t - 6.0) / 4.0, 0.0, 1.0) * np.ones((1, 6))

    now, before = _turning_scenes(turn, LabelingOptions(name_long_misfit_factor=1.0))
    assert np.mean(now) >= 0.985
    assert np.mean(now) - np.mean(before) >= 0.005


@pytest.mark.parametrize("n", [1, 2, 7, 50])
def test_window_sums_from_shifted_slices_match_the_window_definition(rng, n):
    """Moving sums over ``2 half + 1`` frames, cut at both ends, for any half-window
    (none, shorter than the trial, as long, longer): the shifted slices give exactly the
    sum over ``[max(i - half, 0), min(i + half + 1, n))``, and a window holding the whole
    trial gives the overall weighted mean."""
    values = rng.normal(size=(n, 2))
    weight = rng.random((n, 2))
    sums = naming._Windows(values, weight)
    for half in (0, 1, 3, n - 1, n, n + 5):
        lo = np.clip(np.arange(n) - half, 0, n)
        hi = np.clip(np.arange(n) + half + 1, 0, n)
        expected = np.array([weight[a:b].sum(axis=0) for a, b in zip(lo, hi, strict=True)])
        np.testing.assert_allclose(naming._window_sum(weight, half), expected, rtol=1e-12)
        mean, total = sums.mean(half)
        np.testing.assert_allclose(total, expected, rtol=1e-12)
        num = np.array([(values * weight)[a:b].sum(axis=0) for a, b in zip(lo, hi, strict=True)])
        np.testing.assert_allclose(mean, num / expected, rtol=1e-10)
    overall = (values * weight).sum(axis=0) / weight.sum(axis=0)
    np.testing.assert_allclose(sums.overall(), np.repeat(overall[None], n, axis=0), rtol=1e-10)


def test_a_chain_that_fits_a_role_keeps_the_pieces_a_turn_moves_off_it():
    """Each of six walkers turns its torso once, up to 70 degrees and back over 3 s, at
    its own time (30 % loss in short bursts: a marker is a chain of many fragments).
    Mid-turn, a fragment of a chain can sit more than the misfit limit from its role,
    while the chain as a whole fits it: it is no misfit up to twice the limit
    (``name_chain_misfit_factor``). At 1.0 (the former rule) those pieces were ghosts:
    three scenes, 96.6 against 95.6 % right participant on average."""

    def turn(t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        start = rng.uniform(1.0, 8.0, 6)[None, :]
        x = np.clip((t - start) / 3.0, 0.0, 1.0)
        return np.radians(70.0) * np.sin(np.pi * x) * ((t >= start) & (t <= start + 3.0))

    now, before = _turning_scenes(turn, LabelingOptions(name_chain_misfit_factor=1.0), tau_s=0.1)
    assert all(a > b for a, b in zip(now, before, strict=True))
    assert np.mean(now) - np.mean(before) >= 0.005


def test_a_fifth_marker_at_shoulder_height_is_not_named_the_hidden_head():
    """A reflection off a walker's clothing moves with it at its shoulders' height,
    12 cm outside its left shoulder, for 0.5 s while its head is hidden (L, R and N
    seen): the only free role is H, 0.22 m higher. Named by the free role alone it
    was the head (a 28-person circle with dropouts, seed 7: 109 of its 359 ghost
    samples taken). A fragment takes only a free role at its level (within
    ``ROLE_LEVEL_M`` of the role's height): nobody's."""
    rng = np.random.default_rng(3)
    s, d = single_file(4, 8.0, rng=rng)
    heights = np.array([1.40, 1.45, 1.42, 1.38])
    pos = _scenes.bodies(s, d, LANE, 1.0, heights)
    pos += rng.normal(0.0, 0.002, pos.shape)
    hidden = slice(300, 360)
    pos[hidden, 0, 0] = np.nan  # walker 0's head
    ghost = np.full((pos.shape[0], 1, 3), np.nan)
    outward = pos[hidden, 0, 1] - pos[hidden, 0, 2]  # from R to L: to the left
    outward /= np.linalg.norm(outward, axis=-1, keepdims=True)
    ghost[hidden, 0] = pos[hidden, 0, 1] + 0.12 * outward
    dense = np.concatenate((pos.reshape(pos.shape[0], 16, 3), ghost), axis=1)
    cap = Capture.from_dense(dense, [f"*{k}" for k in range(17)], 120.0, units="m")
    result = label_capture(cap, LANE, n_participants=4)
    point = result.capture.fragment_point
    (g,) = np.flatnonzero(point == 16)
    assert result.marker[g] < 0
    assert result.status[g] != STATUS_LABELED
    for k in range(1, 4):  # walker 0's shoulders keep their names
        (f,) = np.flatnonzero(point == k)
        assert result.marker[f] == k
