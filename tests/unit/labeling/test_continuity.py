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

import itertools

import numpy as np
import pytest

from crowdmocap.data import STATUS_LABELED, Capture
from crowdmocap.geometry.lane import CircleLane, OvalLane
from crowdmocap.labeling import label_capture
from crowdmocap.labeling._tables import SampleTable
from crowdmocap.labeling.continuity import claim_continuations, continuations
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


def test_a_marker_resuming_twice_in_a_row_is_one_chain():
    """A marker lost 8 frames resumes for 3 frames, is lost 4 more and resumes again
    (a real-oval replay: a left shoulder seen alone for 4 s, then so; both resumptions
    within centimetres of where it was heading, so each looked like the other's rival
    and the lone part, left out of the chain, was named N).

    The later piece starts after the earlier one ends: it may continue it in turn, and
    is no rival. 0 -> 1 -> 2 is one chain. Two pieces starting together (the clear
    winner test above) stay rivals.
    """
    n = 200
    x = np.arange(n) / RATE
    walk = np.column_stack((x, np.zeros(n), np.full(n, 1.4)))
    dense = np.full((n, 3, 3), np.nan)
    dense[:100, 0] = walk[:100]
    dense[108:111, 1] = walk[108:111]
    dense[115:, 2] = walk[115:]
    cap = _capture(dense)
    out = continuations(cap, np.arange(cap.n_fragments), max_gap_s=0.25, max_distance_m=0.05)
    point = cap.fragment_point
    first = {int(p): int(np.flatnonzero(point == p)[0]) for p in range(3)}
    assert out[first[1]] == first[0]
    assert out[first[2]] == first[1]
    assert out[first[0]] == -1


def _resuming_pieces() -> tuple[Capture, dict[int, int]]:
    """One marker walking at 1 m/s in five pieces with gaps of 3-5 frames, and a
    marker 0.3 m to its side seen throughout (another walker's). Returns the capture
    and the fragment of each point."""
    n = 260
    x = np.arange(n) / RATE
    walk = np.column_stack((x, np.zeros(n), np.full(n, 1.4)))
    dense = np.full((n, 6, 3), np.nan)
    for k, (a, b) in enumerate(((0, 50), (54, 100), (103, 150), (155, 200), (204, 260))):
        dense[a:b, k] = walk[a:b]
    dense[:, 5] = walk + np.array([0.0, 0.3, 0.0])
    cap = _capture(dense)
    return cap, {int(p): int(np.flatnonzero(cap.fragment_point == p)[0]) for p in range(6)}


def test_claims_follow_a_chain_of_resumptions_both_ways():
    """The middle piece is participant 0's; the pieces before and after are nobody's.

    Each resumes where the one before was heading: the claims pass along the chain,
    forwards and backwards (two steps each way), and the marker beside them, seen
    throughout and continuing nothing, stays with its own participant.
    """
    cap, frag = _resuming_pieces()
    participant = np.full(cap.n_fragments, -1)
    participant[frag[2]] = 0
    participant[frag[5]] = 1
    candidates = participant < 0
    claimed, distance = claim_continuations(
        cap, participant, candidates, max_gap_s=0.25, max_distance_m=0.05
    )
    assert [int(claimed[frag[p]]) for p in range(6)] == [0, 0, -1, 0, 0, -1]
    # Straight walking: the extrapolated ends meet (noise-free) exactly.
    assert np.allclose(distance[[frag[p] for p in (0, 1, 3, 4)]], 0.0, atol=1e-9)
    assert np.isnan(distance[frag[2]])


def test_claims_need_a_candidate_and_agreeing_ends():
    """A piece that may not be claimed (ruled a ghost) stops the chain; a piece between
    two participants' fragments is claimed by neither; a marker resuming 10 cm off
    where it was heading is nobody's."""
    cap, frag = _resuming_pieces()
    participant = np.full(cap.n_fragments, -1)
    participant[frag[0]] = 0
    candidates = participant < 0
    candidates[frag[2]] = False
    claimed, _ = claim_continuations(
        cap, participant, candidates, max_gap_s=0.25, max_distance_m=0.05
    )
    assert [int(claimed[frag[p]]) for p in range(5)] == [-1, 0, -1, -1, -1]
    participant[frag[4]] = 1  # 0 ... 4 of another participant: 3 is between 1's and 0's
    candidates = participant < 0
    claimed, _ = claim_continuations(
        cap, participant, candidates, max_gap_s=0.25, max_distance_m=0.05
    )
    # Piece 2 is reached from both ends with different owners in the second round.
    assert claimed[frag[2]] == -1
    assert claimed[frag[1]] == 0
    assert claimed[frag[3]] == 1
    n = 120
    x = np.arange(n) / RATE
    dense = np.full((n, 2, 3), np.nan)
    dense[:60, 0] = np.column_stack((x, np.zeros(n), np.full(n, 1.4)))[:60]
    dense[63:, 1] = np.column_stack((x, np.full(n, 0.1), np.full(n, 1.4)))[63:]
    off = _capture(dense)
    claimed, _ = claim_continuations(
        off, np.array([0, -1]), np.array([False, True]), max_gap_s=0.25, max_distance_m=0.05
    )
    assert claimed.tolist() == [-1, -1]


def _three_walkers_on_an_oval(
    drift_times: list[float], drift_m: list[float]
) -> tuple[np.ndarray, np.ndarray, OvalLane]:
    """Three walkers 16 s on an oval; walker 0 drifts across the lane by ``drift_m`` at
    ``drift_times`` (linear in between). Returns marker positions ``(frames, 3, 4, 3)``,
    the times and the lane."""
    rng = np.random.default_rng(4)
    lane = OvalLane(straight_length=1.65, radius=1.69)
    n_frames = round(16 * RATE)
    t = np.arange(n_frames) / RATE
    s = 0.8 * t[:, None] + lane.length * np.arange(3)[None, :] / 3
    d = np.zeros((n_frames, 3))
    d[:, 0] = np.interp(t, drift_times, drift_m)
    pos = bodies(s, d, lane, 1.0, np.array([1.35, 1.42, 1.48]))
    pos += rng.normal(0, 0.002, pos.shape)
    return pos, t, lane


def _marker_of_fragment(
    cap: Capture, lane: OvalLane, point: int, first: int, options: LabelingOptions
) -> int:
    """Label the scene; the role given to the fragment of ``point`` starting at ``first``."""
    result = label_capture(cap, lane, n_participants=3, options=options)
    c = result.capture
    f = np.flatnonzero((c.fragment_point == point) & (c.fragment_start == first))
    assert f.size == 1
    assert result.status[f[0]] == STATUS_LABELED
    return int(result.marker[f[0]])


def _lone_left_shoulder_scene() -> tuple[Capture, OvalLane, int]:
    """Three walkers on an oval; walker 0 is seen only through L from 6 s to 10 s.

    Meanwhile it drifts 0.3 m towards its right and back: from the body centre of the
    frames around, the lone marker lies 0.11 m to the right, where N would be. Its L
    fragment before the stretch ends 5 frames before the lone one starts.
    """
    pos, t, lane = _three_walkers_on_an_oval([0, 6.2, 6.8, 9.5, 10, 16], [0, 0, -0.3, -0.3, 0, 0])
    solo = (t >= 6.0) & (t < 10.0)
    for role in (0, 2, 3):  # only L (index 1) is seen
        pos[solo, 0, role] = np.nan
    lost = round(6.0 * RATE) - 5
    pos[lost : lost + 5, 0, 1] = np.nan  # L lost for 5 frames as the others vanish
    pos[round(10.0 * RATE), 0, 1] = np.nan  # and the stretch ends
    return _capture(pos.reshape(t.size, 12, 3)), lane, lost + 5


def test_lone_left_shoulder_continuing_l_is_named_l():
    """The lone stretch of walker 0, drifting across the lane, stays its L."""
    cap, lane, first = _lone_left_shoulder_scene()
    assert _marker_of_fragment(cap, lane, 1, first, LabelingOptions()) == 1  # L


def test_chain_pools_the_evidence_of_its_fragments():
    """A lone fragment (no informed sample) that alone fits N best continues an L.

    Fragment 0: 300 samples, all seen with other markers, clearly L. Fragment 1: 600
    samples, all alone, a little closer to N than to L. Chained, both read L: the
    informed samples count five times more than the lone ones. Fragment 2, not
    chained and all alone, keeps its own costs. Fragment 3, not chained, fits L on its
    100 informed samples and N on its 200 lone ones (the level guessed wrong): its own
    informed samples win too.
    """
    from crowdmocap.labeling.naming import _chains, _pooled_cost

    cost = np.array(
        [
            [0.09, 0.001, 0.09, 0.05],
            [0.09, 0.03, 0.09, 0.02],
            [0.09, 0.03, 0.09, 0.02],
            [0.09, (100 * 0.002 + 200 * 0.09) / 300, 0.09, (100 * 0.09 + 200 * 0.002) / 300],
        ]
    )
    w = np.array([300.0, 600.0, 600.0, 300.0])
    w_inf = np.array([300.0, 0.0, 0.0, 100.0])
    fit = cost * (w_inf / w)[:, None]
    fit[3] = np.array([0.09, 0.002, 0.09, 0.09]) * (100 / 300)
    chain = _chains(np.array([-1, 0, -1, -1]), np.array([0, 310, 0, 0]))
    assert chain.tolist() == [0, 0, 2, 3]
    pooled = _pooled_cost(cost, fit, w, w_inf, chain)
    assert np.argmin(pooled[1]) == 1  # L
    np.testing.assert_allclose(pooled[0], pooled[1])
    np.testing.assert_allclose(pooled[2], cost[2])
    # The pooled cost is the weighted mean: (300 * 0.001 + 0.2 * 600 * 0.03) / 420.
    assert pooled[1, 1] == pytest.approx((300 * 0.001 + 0.2 * 600 * 0.03) / 420)
    # All samples: N looks best; informed first: L, (100 * 0.002 + 0.2 * 200 * 0.09) / 140.
    assert np.argmin(cost[3]) == 3
    assert np.argmin(pooled[3]) == 1
    assert pooled[3, 1] == pytest.approx((100 * 0.002 + 0.2 * 200 * 0.09) / 140)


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


def test_a_short_burst_of_two_markers_sets_the_level_then():
    """Level known on frames 0-99 and 500-599 (0 m, four markers); on frames 300-309 two
    markers are seen together, at 0.3 m. The burst is too short to fill the 121-frame
    window, but it says where the body is then: 0.3 m on the burst (not the 0 m
    interpolated from the long stretches), and the level runs to it and back."""
    from crowdmocap.labeling.naming import _adaptive_centre

    n = 600
    values = np.zeros((n, 1))
    values[300:310, 0] = 0.3
    weight = np.zeros((n, 1))
    weight[:100, 0] = weight[500:, 0] = 12.0
    weight[300:310, 0] = 2.0
    centre = _adaptive_centre(values, weight, [60, 180, 720, n])[:, 0]
    np.testing.assert_allclose(centre[300:310], 0.3, atol=1e-12)
    assert 0.0 < centre[200] < 0.3
    assert 0.0 < centre[400] < 0.3
    np.testing.assert_allclose(centre[:40], 0.0, atol=1e-12)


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


def _reappearance_scene(lateral_after: float, *, seen_between: bool = False) -> Capture:
    """One walker at 1 m/s: H and L on frames 0-249, L alone on 250-299, nobody on
    300-419, then one marker alone from frame 420, ``lateral_after`` across from L
    (point 2). With ``seen_between`` the head shows on frames 350-360 (point 3)."""
    n = 600
    x = np.arange(n) / RATE
    dense = np.full((n, 4, 3), np.nan)
    dense[:250, 0] = np.column_stack((x, np.full(n, 0.1), np.full(n, 1.7)))[:250]
    dense[:300, 1] = np.column_stack((x, np.full(n, 0.2), np.full(n, 1.4)))[:300]
    dense[420:, 2] = np.column_stack((x, np.full(n, 0.2 - lateral_after), np.full(n, 1.41)))[420:]
    if seen_between:
        dense[350:361, 3] = np.column_stack((x, np.full(n, 0.1), np.full(n, 1.7)))[350:361]
    return _capture(dense)


def _taken_over(cap: Capture, **kw: float) -> dict[int, int]:
    """Point -> point it takes over from (only the fragments that take over)."""
    from crowdmocap.labeling.continuity import reappearances

    options = {"max_gap_s": 2.0, "max_lateral_m": 0.12, "max_height_m": 0.04} | kw
    frags = np.arange(cap.n_fragments)
    samples = cap.samples
    out, _ = reappearances(cap, frags, samples[:, 1], samples[:, 2], **options)
    point = cap.fragment_point
    return {int(point[f]): int(point[g]) for f, g in enumerate(out.tolist()) if g >= 0}


def test_reappearance_takes_over_the_marker_last_seen():
    """The walker hidden 1 s reappears through one marker 3 cm from where L was: L.

    Not when it reappears 0.3 m across (the other shoulder), nor when it was hidden
    longer than ``max_gap_s``, nor at another height, nor when part of the walker was
    seen in between (then the last marker seen is not L).
    """
    assert _taken_over(_reappearance_scene(0.03)) == {2: 1}
    assert _taken_over(_reappearance_scene(0.3)) == {}
    assert _taken_over(_reappearance_scene(0.03), max_gap_s=0.5) == {}
    assert _taken_over(_reappearance_scene(0.03), max_height_m=0.005) == {}
    assert 1 not in _taken_over(_reappearance_scene(0.03, seen_between=True)).values()


def test_reappearance_needs_both_ends_alone():
    """L is last seen together with the head (both end on frame 299): no taking over."""
    n = 600
    x = np.arange(n) / RATE
    both = np.full((n, 3, 3), np.nan)
    both[:300, 0] = np.column_stack((x, np.full(n, 0.1), np.full(n, 1.7)))[:300]
    both[:300, 1] = np.column_stack((x, np.full(n, 0.2), np.full(n, 1.4)))[:300]
    both[420:, 2] = np.column_stack((x, np.full(n, 0.19), np.full(n, 1.4)))[420:]
    assert _taken_over(_capture(both)) == {}


def test_lone_role_log_odds():
    """Markers seen alone were L 100 times, never the others: the others are 50 times
    less likely (smoothed by one sample and 1 % of the total per role, capped at 50).
    Equal counts or no counts: no preference."""
    from crowdmocap.labeling.naming import lone_role_log_odds

    np.testing.assert_allclose(
        lone_role_log_odds(np.array([0, 100, 0, 0])), np.log(50) * np.array([1, 0, 1, 1])
    )
    share = np.array([30, 100, 0, 10]) + 1 + 1.4
    np.testing.assert_allclose(
        lone_role_log_odds(np.array([30, 100, 0, 10])),
        np.log(np.minimum(share.max() / share, 50)),
    )
    assert np.all(lone_role_log_odds(np.array([5, 5, 5, 5])) == 0)
    assert np.all(lone_role_log_odds(np.zeros(4, dtype=int)) == 0)


def test_level_between_anchors_interpolates_the_nearest_known_frames():
    """Anchors on frames 10 (two samples, mean 0.1) and 20 (0.3): frame 15 reads 0.2,
    5 frames from either; frame 30 holds 0.3, 10 frames from the last anchor. A sample
    that is no anchor (0.9 on frame 15) counts for nothing."""
    from crowdmocap.labeling.naming import _level_between_anchors

    frame = np.array([10, 10, 15, 20])
    level = np.array([0.05, 0.15, 0.9, 0.3])
    anchor = np.array([True, True, False, True])
    value, distance = _level_between_anchors(frame, level, anchor, np.array([15, 30, 10]), 40)
    np.testing.assert_allclose(value, [0.2, 0.3, 0.1])
    assert distance.tolist() == [5, 10, 0]
    assert _level_between_anchors(frame, level, np.zeros(4, dtype=bool), frame, 40) is None


def _hidden_lone_left_shoulder_scene() -> tuple[Capture, OvalLane, int]:
    """Three walkers on an oval; walker 0 is seen only through L from 6 s to 12 s.

    It drifts 0.3 m towards its left (0.24 m by 8 s), is hidden entirely from 8 s to
    9 s, and is seen through L alone again from 9 s to 12 s, then hidden for 0.5 s
    before all its markers come back. Judged against the body centre of the frames
    around, the second lone stretch (no continuation on either side) sits where N
    would be.
    """
    pos, t, lane = _three_walkers_on_an_oval(
        [0, 6.5, 8, 9, 11, 11.5, 16], [0, 0, 0.24, 0.3, 0.3, 0, 0]
    )
    for role in (0, 2, 3):  # only L (index 1) is seen
        pos[(t >= 6.0) & (t < 12.0), 0, role] = np.nan
    lost = round(6.0 * RATE) - 5
    pos[lost : lost + 5, 0, 1] = np.nan  # L lost for 5 frames as the others vanish
    pos[(t >= 8) & (t < 9), 0, 1] = np.nan
    pos[(t >= 12) & (t < 12.5), 0] = np.nan
    return _capture(pos.reshape(t.size, 12, 3)), lane, round(9 * RATE)


@pytest.mark.parametrize(
    "options",
    [
        pytest.param({}, id="defaults"),
        pytest.param({"name_lone_level_sd_m": 0.0}, id="no-prior"),
        pytest.param({"name_reappear_gap_s": 0.3}, id="no-reappearance"),
        pytest.param({"name_lone_level_sd_m": 0.0, "name_reappear_gap_s": 0.3}, id="neither"),
    ],
)
def test_lone_left_shoulder_after_hiding_is_named_l(options: dict[str, float]):
    """The second lone stretch is L, by any of three readings.

    The walker reappears through the marker it was last seen by, 3 cm across (the two
    fragments are named together); lone markers whose name is known are all L (the
    prior); and read against the level of the nearest frames where the body is known
    (the first lone stretch, named L with the markers seen before it), it sits where
    L does. Against the body centre of the frames around (the level interpolated from
    6 s to 12.5 s) it sat where N would: with that reading and neither of the other
    two it was named N.
    """
    cap, lane, first = _hidden_lone_left_shoulder_scene()
    assert _marker_of_fragment(cap, lane, 1, first, LabelingOptions(**options)) == 1  # L


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"name_reappear_gap_s": 0.0}, "name_reappear_gap_s > 0"),
        ({"name_reappear_lateral_m": -0.1}, "name_reappear_lateral_m > 0"),
        ({"name_lone_level_sd_m": -0.01}, "name_lone_level_sd_m >= 0"),
        ({"name_chain_misfit_factor": 0.0}, "name_chain_misfit_factor > 0"),
        ({"name_max_misfit_m": float("nan")}, "name_max_misfit_m > 0"),
    ],
)
def test_continuity_options_are_validated(changes: dict[str, float], match: str) -> None:
    """A bad value is refused, naming the option."""
    from crowdmocap.errors import ConfigError

    with pytest.raises(ConfigError, match=match):
        LabelingOptions(**changes)


def test_reappearance_never_overrules_markers_seen_together():
    """Walker 0 reappears after 0.5 s hidden as L and N together (0.15 s), then N alone
    (0.65 s); hidden 0.5 s while it drifts 0.25 m to its right, it reappears through L
    alone 4 cm from where N was last seen, then shows all its markers again.

    Place and height say the marker reappearing is the one last seen (N), but the 0.15 s
    where L and N are seen side by side say which is which: both keep their names (the
    place alone had named N's fragment L and the L beside it H).
    """
    pos, t, lane = _three_walkers_on_an_oval([0, 6.6, 7.3, 16], [0, 0, 0.25, 0.25])
    walker = pos[:, 0]
    unseen = {  # roles hidden (H, L, R, N = 0..3) from each time to the next
        5.5: (0, 1, 2, 3),
        6.0: (0, 2),
        6.15: (0, 1, 2),
        6.8: (0, 1, 2, 3),
        7.3: (0, 2, 3),
        8.0: (),
    }
    times = list(unseen)
    for a, b in itertools.pairwise(times):
        walker[np.ix_((t >= a) & (t < b), unseen[a])] = np.nan
    result = label_capture(_capture(pos.reshape(t.size, 12, 3)), lane, n_participants=3)
    c = result.capture
    for point, first, role in ((3, 6.0, 3), (1, 6.0, 1), (1, 7.3, 1)):  # N, L, L
        f = np.flatnonzero((c.fragment_point == point) & (c.fragment_start == round(first * RATE)))
        assert f.size == 1
        assert result.status[f[0]] == STATUS_LABELED
        assert result.marker[f[0]] == role


def test_reappearances_join_closest_first_and_never_two_known_chains():
    """Chains 0 and 3 are known (seen with other markers), 1 and 2 alone in between:
    1 reappears from 0 at 0.9 of the limit, 2 from 1 at 0.2, 3 from 2 at 0.1. Joined
    closest first, 1-2-3 make one chain; 0-1 would join two known chains: refused."""
    from crowdmocap.labeling.naming import _join_reappearances

    chain = np.arange(4)
    taken_over = np.array([-1, 0, 1, 2])
    distance = np.array([np.inf, 0.9, 0.2, 0.1])
    known = np.array([True, False, False, True])
    joined = _join_reappearances(chain, taken_over, distance, known)
    assert joined[1] == joined[2] == joined[3] != joined[0]
    # With nothing known, everything joins.
    joined = _join_reappearances(chain, taken_over, distance, np.zeros(4, bool))
    assert np.all(joined == joined[0])
