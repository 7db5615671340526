"""Statures: each group's head height and main level, and the link costs of their differences."""

from __future__ import annotations

import numpy as np
import pytest

from crowdmocap.data import Capture
from crowdmocap.geometry.lane import CircleLane
from crowdmocap.labeling import LabelingOptions
from crowdmocap.labeling._tables import SampleTable
from crowdmocap.labeling.linking import link_groups
from crowdmocap.labeling.stature import (
    MAX_HEIGHT_COST_M,
    group_head_heights,
    group_levels,
    height_penalty,
    level_penalty,
)
from crowdmocap.labeling.tracks import FlowField, build_group_tracks

from ._scenes import lane_pieces

LANE = CircleLane(2.0)
RATE = 120.0


def _capture(pieces: list[tuple[int, int, float, float, float]]) -> Capture:
    """One point per piece, standing (the levels are exact)."""
    return lane_pieces(pieces, LANE, RATE)


def test_a_group_has_a_head_height_only_when_it_shows_its_head_above_its_shoulders():
    """Group 0: a head at 1.70 m seen 60 frames over L and R (1.40, 1.39 m): 1.70. Group
    1: shoulders only; group 2: a head alone (its level says nothing by itself); group
    3: the head seen 20 frames, under 0.2 s: unknown. Group 4: two head pieces (1.75 m
    on 30 frames, 1.76 m on 90) over a shoulder: their sample-weighted mean. The last
    piece is in no group."""
    pieces = [
        (0, 60, 1.0, 0.0, 1.70), (0, 200, 1.0, 0.2, 1.40), (0, 200, 1.0, -0.2, 1.39),
        (0, 200, 3.0, 0.2, 1.40), (0, 200, 3.0, -0.2, 1.41),
        (0, 200, 5.0, 0.0, 1.70),
        (0, 20, 7.0, 0.0, 1.70), (0, 200, 7.0, 0.2, 1.40),
        (0, 30, 9.0, 0.0, 1.75), (30, 120, 9.0, 0.0, 1.76), (0, 200, 9.0, 0.2, 1.45),
        (0, 200, 11.0, 0.0, 1.70),
    ]  # fmt: skip
    cap = _capture(pieces)
    table = SampleTable.build(cap, LANE)
    group = np.array([0, 0, 0, 1, 1, 2, 3, 3, 4, 4, 4, -1])
    head = group_head_heights(cap, table, group, 5)
    assert head[0] == pytest.approx(1.70)
    assert np.isnan(head[1:4]).all()
    assert head[4] == pytest.approx((1.75 * 30 + 1.76 * 90) / 120)


def test_the_height_cost_beyond_the_tolerance_is_capped_and_zero_where_unknown():
    """Heads 1 cm apart cost nothing (1.5 cm tolerance), 3 cm apart 10 x 1.5 cm = 0.15 m,
    20 cm apart the cap; an unknown head costs nothing."""
    head_z = np.array([1.70, 1.71, 1.73, 1.90, np.nan])
    cost = height_penalty(
        head_z, np.zeros(4, dtype=np.int64), np.arange(1, 5), tolerance_m=0.015, weight=10.0
    )
    assert cost == pytest.approx([0.0, 0.15, MAX_HEIGHT_COST_M, 0.0])


def test_two_walkers_hidden_side_by_side_are_told_apart_by_their_heads():
    """Two walkers standing abreast at s = 1 m (0.25 m either side of the lane's
    centre line), heads at 1.70 and 1.75 m, hidden together for 2 s; each reappears at
    the same place along the lane, so their lane distances tie, and a third walker 3 m
    ahead is seen all along. With the statures each track links to the one with its
    head's height; the cost of the crossed pair is 10 x (0.05 - 0.015) m higher; without
    the height cost the two pairings tie."""
    stand, back, n = 200, 440, 640
    pieces = []
    for a, b in ((0, stand), (back, n)):
        for d, head in ((0.25, 1.70), (-0.25, 1.75)):
            if a == back:
                d = -d  # the two reappear on each other's side of the lane
            pieces += [(a, b, 1.0, d, head), (a, b, 1.0, d + 0.2, 1.4), (a, b, 1.0, d - 0.2, 1.4)]
    pieces += [(0, n, 4.0, 0.0, 1.75), (0, n, 4.0, 0.2, 1.45)]
    cap = _capture(pieces)
    table = SampleTable.build(cap, LANE)
    # Tracks 0, 1 before the gap (heads 1.70, 1.75), 2, 3 after (heads 1.75, 1.70).
    group = np.repeat(np.array([0, 1, 3, 2, 4]), [3, 3, 3, 3, 2])
    tracks = build_group_tracks(cap, table, group, 5)
    head_z = group_head_heights(cap, table, group, 5)
    assert head_z[:4] == pytest.approx([1.70, 1.75, 1.75, 1.70])
    n_s = int(LANE.length // 0.5)
    flow = FlowField(np.zeros((n // 30 + 2, n_s)), 0.25, LANE.length / n_s, LANE.length)
    keep = np.arange(5)
    linked = link_groups(tracks, keep, flow, RATE, LabelingOptions(), head_z=head_z)
    assert linked.chain[0] == linked.chain[3] != linked.chain[1] == linked.chain[2]
    cand = linked.candidates
    cost = {(a, b): c for a, b, c in zip(cand.before, cand.after, cand.cost, strict=True)}
    assert cost[(0, 2)] - cost[(0, 3)] == pytest.approx(10 * (0.05 - 0.015))
    off = LabelingOptions(link_height_weight_m_per_m=0.0)
    plain = link_groups(tracks, keep, flow, RATE, off, head_z=head_z).candidates
    tie = {(a, b): c for a, b, c in zip(plain.before, plain.after, plain.cost, strict=True)}
    assert tie[(0, 2)] == pytest.approx(tie[(0, 3)])


def test_a_group_level_is_its_shoulders_height_or_a_lone_heads():
    """Group 0: a head (1.70 m, 60 frames) over two shoulders (1.40, 1.39 m, 200
    frames each): the level is a shoulder's. Group 1: a head alone: its height. Group
    2: two shoulder pieces, 1.45 m on 50 frames and 1.47 m on 150: the one holding the
    sample-weighted median. Group 3 holds no fragment: unknown."""
    pieces = [
        (0, 60, 1.0, 0.0, 1.70), (0, 200, 1.0, 0.2, 1.40), (0, 200, 1.0, -0.2, 1.39),
        (0, 200, 3.0, 0.0, 1.72),
        (0, 50, 5.0, 0.2, 1.45), (50, 200, 5.0, 0.2, 1.47),
    ]  # fmt: skip
    cap = _capture(pieces)
    table = SampleTable.build(cap, LANE)
    level = group_levels(cap, table, np.array([0, 0, 0, 1, 2, 2]), 4)
    assert level[:3] == pytest.approx([1.40, 1.72, 1.47])
    assert np.isnan(level[3])


def test_the_level_cost_reads_a_level_without_a_head_as_shoulders_or_a_lone_head():
    """Group 0 shows its head: its level 1.40 m is its shoulders'. A group at 1.45 m
    showing its head too costs 10 x (0.05 - 0.03) m; a lone level 0.25 m above (a head
    alone over those shoulders) costs nothing, 0.10 m above (neither the shoulders'
    height nor a head's) 10 x (0.05 - 0.03) m (0.05 m short of a head's rise). Two
    groups without a head 2 cm apart cost nothing, 0.30 m apart nothing either (one may
    be the other's head), 0.6 m apart the cap; an unknown level costs nothing."""
    level = np.array([1.40, 1.45, 1.65, 1.50, 1.60, 1.62, 1.90, 2.20, np.nan])
    head = np.array([1.70, 1.75, np.nan, np.nan, np.nan, np.nan, np.nan, np.nan, np.nan])
    before = np.array([0, 0, 0, 4, 4, 4, 0])
    after = np.array([1, 2, 3, 5, 6, 7, 8])
    cost = level_penalty(level, head, before, after, tolerance_m=0.03, weight=10.0)
    assert cost == pytest.approx([0.2, 0.0, 0.2, 0.0, 0.0, MAX_HEIGHT_COST_M, 0.0])


def test_two_headless_walkers_hidden_side_by_side_are_told_apart_by_their_shoulders():
    """As above, with no head seen: each walker shows its two shoulders only, at 1.40
    and 1.46 m. The shoulders' levels link each track to its own walker's; the crossed
    pair costs 10 x (0.06 - 0.03) m more; without the level cost the pairings tie."""
    stand, back, n = 200, 440, 640
    pieces = []
    for a, b in ((0, stand), (back, n)):
        for d, shoulders in ((0.25, 1.40), (-0.25, 1.46)):
            if a == back:
                d = -d
            pieces += [(a, b, 1.0, d + 0.2, shoulders), (a, b, 1.0, d - 0.2, shoulders)]
    pieces += [(0, n, 4.0, 0.0, 1.75), (0, n, 4.0, 0.2, 1.45)]
    cap = _capture(pieces)
    table = SampleTable.build(cap, LANE)
    group = np.repeat(np.array([0, 1, 3, 2, 4]), 2)
    tracks = build_group_tracks(cap, table, group, 5)
    head_z = group_head_heights(cap, table, group, 5)
    level = group_levels(cap, table, group, 5)
    assert np.isnan(head_z[:4]).all()
    assert level[:4] == pytest.approx([1.40, 1.46, 1.46, 1.40])
    n_s = int(LANE.length // 0.5)
    flow = FlowField(np.zeros((n // 30 + 2, n_s)), 0.25, LANE.length / n_s, LANE.length)
    keep = np.arange(5)
    linked = link_groups(tracks, keep, flow, RATE, LabelingOptions(), head_z=head_z, level=level)
    assert linked.chain[0] == linked.chain[3] != linked.chain[1] == linked.chain[2]
    cand = linked.candidates
    cost = {(a, b): c for a, b, c in zip(cand.before, cand.after, cand.cost, strict=True)}
    assert cost[(0, 2)] - cost[(0, 3)] == pytest.approx(10 * (0.06 - 0.03))
    off = LabelingOptions(link_level_weight_m_per_m=0.0)
    plain = link_groups(tracks, keep, flow, RATE, off, head_z=head_z, level=level).candidates
    tie = {(a, b): c for a, b, c in zip(plain.before, plain.after, plain.cost, strict=True)}
    assert tie[(0, 2)] == pytest.approx(tie[(0, 3)])
