"""Continuity of markers and groups: a marker lost for a few frames is the same marker.

Two scenes from the real-walking oval trials (raw20-oval-real):

- a walker seen only by its left shoulder for seconds while drifting across the lane:
  judged alone, the marker sits where the inner right shoulder N would; it starts
  where the walker's L ended a few frames before, so it is L;
- a short ghost moving with part of a walker, grouped with it first, made the walker's
  two groups hold five markers at once: the merge was refused and the walker split
  into two overlapping chains for seconds. The ghost now leaves the group instead.
"""

from __future__ import annotations

import numpy as np
import pytest

from crowdmocap.data import STATUS_LABELED, Capture
from crowdmocap.geometry.lane import CircleLane, OvalLane
from crowdmocap.labeling import label_capture
from crowdmocap.labeling._tables import SampleTable
from crowdmocap.labeling.continuity import continuations
from crowdmocap.labeling.grouping import group_fragments
from crowdmocap.labeling.options import LabelingOptions

from ._scenes import bodies

RATE = 120.0


def _capture(dense: np.ndarray) -> Capture:
    return Capture.from_dense(dense, [f"*{k}" for k in range(dense.shape[1])], RATE, units="m")


def test_continuations_link_only_the_marker_that_resumes():
    """A marker lost for 5 frames resumes where it was heading; its neighbour does not.

    Point 0 walks at 1 m/s on frames 0-99 and point 1 continues it on 105-199; point 2
    starts on frame 105 10 cm to the side (another marker of the body), point 3 is a
    marker seen since frame 0. Only 1 continues 0; nothing continues a marker
    that is still seen, and nothing is continued across more than ``max_gap_s``.
    """
    n = 200
    x = np.arange(n) / RATE
    dense = np.full((n, 4, 3), np.nan)
    dense[:100, 0] = np.column_stack((x, np.zeros(n), np.full(n, 1.4)))[:100]
    dense[105:, 1] = np.column_stack((x, np.zeros(n), np.full(n, 1.4)))[105:]
    dense[105:, 2] = np.column_stack((x, np.full(n, -0.1), np.full(n, 1.42)))[105:]
    dense[:, 3] = np.column_stack((x, np.full(n, 0.2), np.full(n, 1.4)))
    cap = _capture(dense)
    frags = np.arange(cap.n_fragments)
    out = continuations(cap, frags, max_gap_s=0.25, max_distance_m=0.03)
    point = cap.fragment_point
    assert out[point == 1].tolist() == [int(np.flatnonzero(point == 0)[0])]
    assert out[point != 1].tolist() == [-1, -1, -1]
    # A gap of 5 frames is over a max_gap_s of 2 frames.
    assert np.all(continuations(cap, frags, max_gap_s=2 / RATE, max_distance_m=0.03) == -1)


def test_continuation_needs_a_clear_winner():
    """Two markers 2 cm apart both end on frame 99; a marker resumes between them.

    Either could have resumed: neither is chosen (the runner-up is not twice as far).
    """
    n = 200
    x = np.arange(n) / RATE
    dense = np.full((n, 3, 3), np.nan)
    for k, y in enumerate((0.0, 0.02)):
        dense[:100, k] = np.column_stack((x, np.full(n, y), np.full(n, 1.4)))[:100]
    dense[103:, 2] = np.column_stack((x, np.full(n, 0.01), np.full(n, 1.4)))[103:]
    cap = _capture(dense)
    out = continuations(cap, np.arange(cap.n_fragments), max_gap_s=0.25, max_distance_m=0.03)
    assert np.all(out == -1)


def _lone_left_shoulder_scene() -> tuple[Capture, OvalLane, int]:
    """Three walkers on an oval; walker 0 is seen only through L from 6 s to 10 s.

    Meanwhile it drifts 0.3 m towards its right and back: from the body centre of the
    frames around, the lone marker lies 0.11 m to the right, where N would be. Its L
    fragment before the stretch ends 5 frames before the lone one starts.
    """
    rng = np.random.default_rng(4)
    lane = OvalLane(straight_length=1.65, radius=1.69)
    n_frames = round(16 * RATE)
    t = np.arange(n_frames) / RATE
    s = 0.8 * t[:, None] + lane.length * np.arange(3)[None, :] / 3
    d = np.zeros((n_frames, 3))
    d[:, 0] = np.interp(t, [0, 6.2, 6.8, 9.5, 10, 16], [0, 0, -0.3, -0.3, 0, 0])
    pos = bodies(s, d, lane, 1.0, np.array([1.35, 1.42, 1.48]))
    pos += rng.normal(0, 0.002, pos.shape)
    solo = (t >= 6.0) & (t < 10.0)
    for role in (0, 2, 3):  # only L (index 1) is seen
        pos[solo, 0, role] = np.nan
    lost = round(6.0 * RATE) - 5
    pos[lost : lost + 5, 0, 1] = np.nan  # L lost for 5 frames as the others vanish
    pos[round(10.0 * RATE), 0, 1] = np.nan  # and the stretch ends
    dense = pos.reshape(n_frames, 12, 3)
    return _capture(dense), lane, lost + 5


def test_lone_left_shoulder_continuing_l_is_named_l():
    """The lone stretch of walker 0, drifting across the lane, stays its L."""
    cap, lane, first = _lone_left_shoulder_scene()

    def lone_marker(options: LabelingOptions) -> int:
        result = label_capture(cap, lane, n_participants=3, options=options)
        c = result.capture
        f = np.flatnonzero((c.fragment_point == 1) & (c.fragment_start == first))
        assert f.size == 1
        assert result.status[f[0]] == STATUS_LABELED
        return int(result.marker[f[0]])

    assert lone_marker(LabelingOptions()) == 1  # L


def test_chain_pools_the_evidence_of_its_fragments():
    """A lone fragment (no informed sample) that alone fits N best continues an L.

    Fragment 0: 300 samples, all seen with other markers, clearly L. Fragment 1: 600
    samples, all alone, a little closer to N than to L. Chained, both read L: the
    informed samples count five times more than the lone ones. Fragment 2, not
    chained, keeps its own costs.
    """
    from crowdmocap.labeling.naming import _chains, _pooled_cost

    cost = np.array(
        [[0.09, 0.001, 0.09, 0.05], [0.09, 0.03, 0.09, 0.02], [0.09, 0.03, 0.09, 0.02]]
    )
    w = np.array([300.0, 600.0, 600.0])
    w_inf = np.array([300.0, 0.0, 0.0])
    fit = cost * (w_inf / w)[:, None]
    chain = _chains(np.array([-1, 0, -1]), np.array([0, 310, 0]))
    assert chain.tolist() == [0, 0, 2]
    chained = np.bincount(chain, minlength=3)[chain] >= 2
    pooled = _pooled_cost(cost, fit, w, w_inf, chain, chained)
    assert np.argmin(pooled[1]) == 1  # L
    np.testing.assert_allclose(pooled[0], pooled[1])
    np.testing.assert_allclose(pooled[2], cost[2])
    # The pooled cost is the weighted mean: (300 * 0.001 + 0.2 * 600 * 0.03) / 420.
    assert pooled[1, 1] == pytest.approx((300 * 0.001 + 0.2 * 600 * 0.03) / 420)


def test_short_ghost_does_not_split_a_walker_into_two_groups():
    """One walker: H and R seen on frames 0-600, L and N on 300-900; a ghost 3 cm from L.

    The ghost (frames 400-430) moves with L and joins the L-N group first (closest pair).
    Merging that group with H-R would hold five markers on frames 400-430: the ghost
    leaves the group, the walker's four markers make one group.
    """
    lane = CircleLane(2.0)
    n_frames = 900
    s = (1.0 + 1.0 * np.arange(n_frames) / RATE)[:, None]
    pos = bodies(s, np.zeros_like(s), lane, 1.0, np.array([1.4]))[:, 0]
    dense = np.full((n_frames, 5, 3), np.nan)
    dense[:600, 0] = pos[:600, 0]  # H
    dense[:600, 1] = pos[:600, 2]  # R
    dense[300:, 2] = pos[300:, 1]  # L
    dense[300:, 3] = pos[300:, 3]  # N
    dense[400:430, 4] = pos[400:430, 1] + np.array([0.0, 0.0, 0.03])  # ghost above L
    cap = _capture(dense)
    table = SampleTable.build(cap, lane)
    grouping = group_fragments(cap, table, eligible=np.ones(5, bool), options=LabelingOptions())
    walker = grouping.group[:4]
    assert np.all(walker == walker[0])
    assert grouping.group[4] != walker[0]
    assert grouping.n_evicted == 1


def test_body_level_across_a_lone_stretch_is_interpolated_in_time():
    """A walker's level across the lane, known on frames 0-99 (0 m) and 300-399 (0.3 m).

    On frames 100-299 nothing but a lone marker (no weight) is seen: the level runs
    linearly from where it was to where it will be, not at the mean of the seconds
    around (0.15 m everywhere).
    """
    from crowdmocap.labeling.naming import _adaptive_centre

    n = 400
    values = np.zeros((n, 1))
    values[300:, 0] = 0.3
    weight = np.zeros((n, 1))
    weight[:100, 0] = weight[300:, 0] = 2.0  # two markers seen
    centre = _adaptive_centre(values, weight, [10, 60, 240, n])[:, 0]
    known_end, known_start = 99 - 10, 300 + 10  # the short window is full of weight
    np.testing.assert_allclose(centre[:known_end], 0.0, atol=1e-12)
    np.testing.assert_allclose(centre[known_start:], 0.3, atol=1e-12)
    assert centre[150] < centre[200] < centre[250]
    assert abs(centre[200] - 0.15) < 0.02
    assert centre[120] < 0.05
    assert centre[280] > 0.25


def test_a_resuming_marker_links_two_tracks_that_a_ghost_made_overlap():
    """Track A: a walker's L on frames 0-99 and a ghost left where L was at frame 90,
    static, until frame 130. Track B: the same L again from frame 105.

    The tracks overlap on 105-130 with their centres 0.3 m apart (the ghost against
    the walker), so the overlapping link is refused; the L resuming 5 frames after it
    was lost links A to B at the cost of its resume distance.
    """
    from crowdmocap.labeling.linking import continuity_links, score_candidates
    from crowdmocap.labeling.tracks import build_flow_field, build_group_tracks

    lane = CircleLane(2.0)
    n = 300
    s = 1.0 + np.arange(n) / RATE  # 1 m/s along the lane
    xy = lane.from_lane(s, np.zeros(n))
    dense = np.full((n, 3, 3), np.nan)
    dense[:100, 0, :2], dense[:100, 0, 2] = xy[:100], 1.4
    dense[90:131, 1, :2], dense[90:131, 1, 2] = xy[90], 1.45  # the ghost, static
    dense[105:, 2, :2], dense[105:, 2, 2] = xy[105:], 1.4
    cap = _capture(dense)
    table = SampleTable.build(cap, lane)
    group = np.array([0, 0, 1])
    tracks = build_group_tracks(cap, table, group, 2)
    keep = np.array([0, 1])
    options = LabelingOptions()
    links = continuity_links(cap, group, tracks, keep, options)
    assert links.before.tolist() == [0]
    assert links.after.tolist() == [1]
    assert links.distance[0] < 0.01
    flow = build_flow_field(table, np.arange(cap.n_samples), RATE, n)
    plain = score_candidates(tracks, keep, flow, RATE, options)
    assert not np.any((plain.before == 0) & (plain.after == 1))
    joined = score_candidates(tracks, keep, flow, RATE, options, continuity=links)
    pick = (joined.before == 0) & (joined.after == 1)
    assert pick.sum() == 1
    assert joined.cost[pick][0] == pytest.approx(links.distance[0])
