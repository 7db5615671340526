"""Two parts of one turned body, grouped apart, are joined; neighbours are not."""

from __future__ import annotations

import numpy as np
import pytest

from crowdmocap.data import Capture
from crowdmocap.geometry.lane import CircleLane
from crowdmocap.labeling._tables import SampleTable
from crowdmocap.labeling.grouping import find_fragment_pairs, group_fragments
from crowdmocap.labeling.options import LabelingOptions
from crowdmocap.labeling.parallel_groups import head_offset, join_parallel_groups
from crowdmocap.labeling.tracks import build_group_tracks

RATE = 120.0
LANE = CircleLane(2.0)
#: H, L, R, N: forward offset, offset to the left, height (m).
RIG = ((0.04, 0.0, 1.62), (0.0, 0.2, 1.42), (0.0, -0.2, 1.42), (-0.03, -0.1, 1.43))


def _body(
    s: np.ndarray, turn_deg: float, *, shoulders: float = 1.42, d0: float = 0.0
) -> np.ndarray:
    """``(n, 4, 3)`` markers of a walker at ``s`` and ``d0`` across the lane, its torso
    turned ``turn_deg`` from the lane's direction."""
    phi = np.radians(turn_deg)
    forward = np.array([np.cos(phi), np.sin(phi)])  # in (s, d)
    left = np.array([np.sin(phi), -np.cos(phi)])  # d points outwards: left is inwards
    out = np.empty((s.size, 4, 3))
    for k, (f, lat, z) in enumerate(RIG):
        off = f * forward + lat * left
        out[:, k, :2] = LANE.from_lane(s + off[0], np.full(s.size, d0 + off[1]))
        out[:, k, 2] = z + shoulders - 1.42
    return out


def _join(
    dense: np.ndarray, options: LabelingOptions | None = None
) -> tuple[np.ndarray, np.ndarray, int]:
    """Groups of the points of ``dense`` (one fragment each) before and after the join."""
    cap = Capture.from_dense(dense, [f"*{k}" for k in range(dense.shape[1])], RATE, units="m")
    table = SampleTable.build(cap, LANE)
    options = options or LabelingOptions()
    eligible = np.ones(cap.n_fragments, dtype=bool)
    pairs = find_fragment_pairs(cap, table, eligible=eligible, options=options)
    grouping = group_fragments(cap, table, eligible=eligible, options=options, pairs=pairs)
    tracks = build_group_tracks(cap, table, grouping.group, grouping.n_groups)
    joined, n_groups, _ = join_parallel_groups(table, grouping.group, tracks, pairs, options, RATE)
    point = cap.fragment_point
    return grouping.group[np.argsort(point)], joined[np.argsort(point)], n_groups


def test_a_body_turned_60_degrees_is_one_group_again():
    """A walker creeping at 0.2 m/s with its torso turned 60 degrees from the lane:
    its shoulders, 0.4 m apart, are 0.35 m apart along the lane, beyond the paper's
    rules (0.13 m mean, 0.33 m at most). The grouping leaves the left shoulder alone
    beside the head and right-shoulder markers; the two groups are joined."""
    n = 120
    s = 1.0 + 0.2 * np.arange(n) / RATE
    before, after, n_groups = _join(_body(s, 60.0))
    assert len(set(before.tolist())) == 2
    assert before[0] == before[2] == before[3]
    assert n_groups == 1
    assert np.all(after == after[0])


def test_neighbours_with_shoulders_at_other_heights_stay_apart():
    """A neighbour's lone left shoulder 0.25 m behind a walker's head and right
    shoulders (lane-facing, so they group as usual), its shoulders 8 cm lower: the
    centres are close enough along the lane to be one turned body, the heights are
    not. At the walker's shoulder level the head tells them apart: it stands 0.17 m
    from the middle of the neighbour's left and the walker's right shoulder, not above
    it; without the head rule (``parallel_max_head_offset_m`` 1 m) it is taken."""
    n = 120
    s = 1.0 + 0.2 * np.arange(n) / RATE
    for drop, head, joined in ((0.08, 0.15, False), (0.0, 0.15, False), (0.0, 1.0, True)):
        walker = _body(s, 0.0)
        neighbour = _body(s - 0.25, 0.0, shoulders=1.42 - drop)
        dense = np.concatenate((walker[:, [0, 2, 3]], neighbour[:, [1]]), axis=1)
        before, after, _ = _join(dense, LabelingOptions(parallel_max_head_offset_m=head))
        assert len(set(before.tolist())) == 2, drop
        assert bool(after[3] == after[0]) is joined, (drop, head)


def test_two_walkers_abreast_stay_apart_by_the_head():
    """Two walkers abreast in a jam, as on a CroMa replay (24_1 from 60 s, seed 1):
    one shows its head (on a quarter of the frames) and left shoulder, the other,
    0.28 m ahead along the lane and 0.28 m outwards, only its left shoulder, 2 cm
    lower. Centres close along the lane, one shoulder level, never more than four
    markers: one turned body for every other test (joined without the head rule). But
    the head stands 0.19 m from the middle of the two shoulders, not above it: apart.
    (The turned body of the first test, head above the middle, is joined.)"""
    n = 48
    t = np.arange(n) / RATE
    s = 6.68 + 0.3 * t

    dense = np.full((n, 3, 3), np.nan)
    dense[:, 0, :2] = LANE.from_lane(s, np.full(n, -0.46))  # its left shoulder
    dense[:, 0, 2] = 1.37
    dense[:, 1, :2] = LANE.from_lane(s + 0.28, np.full(n, -0.18))  # the other's
    dense[:, 1, 2] = 1.35
    head = slice(12, 24)
    dense[head, 2, :2] = LANE.from_lane(s[head] - 0.04, np.full(12, -0.25))
    dense[head, 2, 2] = 1.67
    for limit, joined in ((0.15, False), (1.0, True)):
        before, after, _ = _join(dense, LabelingOptions(parallel_max_head_offset_m=limit))
        assert before[0] == before[2] != before[1], limit
        assert bool(after[0] == after[1]) is joined, limit


def test_parts_showing_more_markers_than_a_body_stay_apart():
    """The turned body of the first test with a ghost moving 3 cm from its right
    shoulder all along: the head and right-shoulder group holds four markers, and with
    the left shoulder it would show five at once on every frame. It stays apart; a body
    of five markers (``max_markers=5``) is joined."""
    n = 120
    s = 1.0 + 0.2 * np.arange(n) / RATE
    body = _body(s, 60.0)
    ghost = body[:, [2]] + np.array([0.0, 0.03, 0.0])
    dense = np.concatenate((body, ghost), axis=1)
    before, after, _ = _join(dense)
    assert np.bincount(before).max() == 4
    assert after[1] != after[0]
    _, five, _ = _join(dense, LabelingOptions(max_markers=5))
    assert np.all(five == five[0])


def test_a_doubled_point_for_two_frames_does_not_keep_the_parts_apart():
    """The turned body of the first test, its right shoulder seen twice (3 cm apart)
    on 2 of its 120 frames: five markers at once on 1.7 % of the frames. The parts are
    still joined (up to ``parallel_max_crowded_share``, 2 %), not when none is allowed."""
    n = 120
    s = 1.0 + 0.2 * np.arange(n) / RATE
    body = _body(s, 60.0)
    double = np.full((n, 1, 3), np.nan)
    double[60:62, 0] = body[60:62, 2] + (0.0, 0.03, 0.0)
    dense = np.concatenate((body, double), axis=1)
    for share, joined in ((0.02, True), (0.0, False)):
        _, after, _ = _join(dense, LabelingOptions(parallel_max_crowded_share=share))
        assert bool(after[0] == after[1]) is joined, share


def test_head_offset_reads_the_head_against_the_middle_of_both_sides():
    """Exact distances: a head 0.1 m ahead of the middle of two shoulders 0.4 m apart
    (0.1 m); NaN where fewer than three frames show the three, or where the head and
    both shoulders all belong to one of the two groups (the other holding only a
    marker 5 cm from one shoulder)."""
    n = 10
    s = 1.0 + np.zeros(n)
    dense = np.full((n, 4, 3), np.nan)
    rig = ((0.0, -0.2, 1.4), (0.0, 0.2, 1.4), (0.1, 0.0, 1.65), (0.0, 0.15, 1.41))
    for k, (ds, d, z) in enumerate(rig):
        dense[:, k, :2] = LANE.from_lane(s + ds, np.full(n, d))
        dense[:, k, 2] = z
    cap = Capture.from_dense(dense, ["a", "b", "h", "n"], RATE, units="m")
    table = SampleTable.build(cap, LANE)
    rows = [np.flatnonzero(table.fragment == np.flatnonzero(cap.fragment_point == k)[0])
            for k in range(4)]  # fmt: skip
    one = np.concatenate((rows[0], rows[2]))
    assert head_offset(table, one, rows[1], 0.12) == pytest.approx(0.1, abs=1e-9)
    assert np.isnan(head_offset(table, one[[0, 1, n, n + 1]], rows[1][:2], 0.12))
    assert np.isnan(head_offset(table, np.concatenate(rows[:3]), rows[3], 0.12))


def test_a_shoulder_between_two_walkers_does_not_chain_them_into_one():
    """Three shoulders at one level in a jam, as on a CroMa replay (24_1 from 0 s, seed
    12): a walker's lone left shoulder, a neighbour's 0.4 m ahead along the lane, and
    between them, 0.18 m ahead of the first, a third walker's shoulder. The middle one
    fits one turned body with either outer one (each pair alone is joined); the outer
    two, 0.4 m apart along the lane, do not. Complete linkage: the middle one joins the
    nearer (the first), and the second stays apart, not chained in through it. (Each
    join rests on one pair of lone markers, which ``parallel_min_pairs`` refuses by
    default: allowed here to test the linkage.)"""
    n = 120
    s = 1.0 + 0.2 * np.arange(n) / RATE
    dense = np.full((n, 3, 3), np.nan)
    for k, (ds, d) in enumerate(((0.0, 0.0), (0.18, 0.05), (0.4, 0.0))):
        dense[:, k, :2] = LANE.from_lane(s + ds, np.full(n, d))
        dense[:, k, 2] = 1.42
    one_pair = LabelingOptions(parallel_min_pairs=1)
    for pair in ((0, 1), (1, 2)):
        before, after, _ = _join(dense[:, pair], one_pair)
        assert before[0] != before[1], pair
        assert after[0] == after[1], pair
    before, after, n_groups = _join(dense, one_pair)
    assert len(set(before.tolist())) == 3
    assert after[0] == after[1] != after[2]
    assert n_groups == 2


def test_two_lone_markers_side_by_side_are_not_joined():
    """Two lone shoulder-level markers 0.18 m apart along the lane (a walker's shoulder
    and a neighbour's, or a ghost): one pair of fragments, no sign of one body. On
    lane-facing replays of the real oval 14 of 15 joins were two walkers or a walker and
    a ghost, 11 of them on one pair; on walk-facing ones 66 of 67 right joins rested on
    two pairs or more. Not joined by default, joined with ``parallel_min_pairs`` 1; the
    turned body of the first test (three pairs) is joined either way."""
    n = 120
    s = 1.0 + 0.2 * np.arange(n) / RATE
    dense = np.full((n, 2, 3), np.nan)
    for k, (ds, d) in enumerate(((0.0, 0.0), (0.18, 0.05))):
        dense[:, k, :2] = LANE.from_lane(s + ds, np.full(n, d))
        dense[:, k, 2] = 1.42
    before, after, _ = _join(dense)
    assert before[0] != before[1]
    assert after[0] != after[1]
    _, after, _ = _join(dense, LabelingOptions(parallel_min_pairs=1))
    assert after[0] == after[1]
    _, after, n_groups = _join(_body(s, 60.0))
    assert n_groups == 1
