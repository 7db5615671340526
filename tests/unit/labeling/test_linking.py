"""Linking groups across gaps: extrapolation, global assignment, order, the count."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from crowdmocap.errors import ConfigError
from crowdmocap.geometry.lane import CircleLane
from crowdmocap.labeling import LabelingOptions, label_capture
from crowdmocap.labeling.linking import _match, estimate_participant_count
from crowdmocap.labeling.tracks import FlowField, GroupTracks

from ._metrics import score_scene
from ._scenes import make_scene, single_file

LANE = CircleLane(2.0)


def test_count_of_distinct_tracks():
    """Three walkers seen throughout; a fourth split in two unlinked pieces with a gap,
    and a fifth whose two overlapping pieces ride together: the count is 5."""
    n = 1000
    t = np.arange(n) / 120
    pos = np.full((n, 7), np.nan)
    for k in range(3):
        pos[:, k] = 2.0 * k + t
    pos[:400, 3] = 7.0 + t[:400]
    pos[500:, 4] = 7.0 + t[500:]
    pos[:, 5] = 9.0 + t
    pos[200:600, 6] = 9.05 + t[200:600]
    count, info = estimate_participant_count(pos, LANE.length)
    assert count == 5
    assert "distinct" in str(info["method"])


def test_global_assignment_prefers_the_cheaper_pairing():
    """Two ends, two starts: the matching takes the pairing of least total cost."""
    before = np.array([0, 0, 1, 1])
    after = np.array([2, 3, 2, 3])
    cost = np.array([0.1, 0.2, 0.15, 0.5])
    chosen = _match(4, before, after, cost, 0.35)
    assert chosen.tolist() == [False, True, True, False]


def test_tracks_riding_on_others_cost_less_to_leave_unlinked():
    """Walker track 0 continues as track 1 (0.02 m); two short pieces riding on
    walkers, 2 ending and 3 starting, fit 0 and 1 at 0.5 m. At 0.7 m for every unlinked
    end and start, the matching bends the walker's link to link the pieces (1.0 m
    against 1.42 m); at 0.21 m for the pieces it keeps 0 -> 1."""
    before = np.array([0, 2, 0])
    after = np.array([1, 1, 3])
    cost = np.array([0.02, 0.5, 0.5])
    assert _match(4, before, after, cost, 0.7).tolist() == [False, True, True]
    alone = np.array([0.7, 0.7, 0.21, 0.21])
    assert _match(4, before, after, cost, alone).tolist() == [True, False, False]


def test_a_track_on_top_of_another_is_riding():
    """Track 1 is seen 5 cm from walker track 0 for all its life (a ghost riding on the
    walker, or a piece grouped apart): riding. Track 2, a body (0.6 m) ahead, and track
    3, abreast 0.5 m across the lane, are not; nor is track 0, which is alone most of
    its life."""
    from crowdmocap.labeling.linking import riding_tracks
    from crowdmocap.labeling.tracks import alive_table

    tracks = _one_walker(
        [0, 100, 100, 100], [400, 160, 160, 160], [0, 0.05, 0.6, 0], [0, 0, 0, 0.5]
    )
    keep = np.arange(4)
    alive = alive_table(tracks, keep, 400)
    assert riding_tracks(tracks, alive, keep).tolist() == [False, True, False, False]


def test_no_link_when_every_candidate_is_too_costly():
    """A candidate costing more than two unlinked ends is refused."""
    chosen = _match(2, np.array([0]), np.array([1]), np.array([0.9]), 0.35)
    assert chosen.tolist() == [False]


def test_paper_linear_extrapolation(rng):
    """The paper's linear extrapolation links walkers across short whole-body gaps."""
    s, d = single_file(10, 12.0, rng=rng)
    hidden = np.zeros(s.shape, dtype=bool)
    hidden[300:480, 2] = True  # 1.5 s
    scene = make_scene(s, d, rng=rng, loss=0.15, hidden=hidden)
    options = LabelingOptions(link_predictor="linear")
    result = label_capture(scene.capture, LANE, n_participants=10, options=options)
    assert score_scene(scene, result).right_participant >= 0.999


def test_link_decisions_report_cost_and_runner_up(rng):
    """Every link in ``decisions`` carries its cost and a runner-up cost."""
    s, d = single_file(16, 10.0, rng=rng)
    hidden = np.zeros(s.shape, dtype=bool)
    hidden[300:560, 5] = True
    scene = make_scene(s, d, rng=rng, loss=0.3, hidden=hidden)
    result = label_capture(scene.capture, LANE, n_participants=16)
    for decision in result.decisions:
        if decision.kind == "link":
            assert decision.runner_up is not None
            assert decision.cost <= decision.runner_up + 0.15
    assert result.info["n_links"] >= 1


def _standing_then_hidden(
    hidden_s: float, *, seen_after: int = 200, crowd_speed: float = 0.0
) -> tuple[GroupTracks, FlowField, float]:
    """A walker standing at s = 1 m, seen 200 frames, hidden ``hidden_s``, seen again
    ``seen_after`` frames where it stood; another walker, seen all along (nobody seen at
    all is another case), starts 3 m ahead and walks at ``crowd_speed``, the flow's
    speed everywhere."""
    from crowdmocap.data import Capture
    from crowdmocap.labeling._tables import SampleTable
    from crowdmocap.labeling.tracks import build_group_tracks

    lane = CircleLane(2.0)
    rate = 120.0
    back = 200 + round(hidden_s * rate)
    n = back + seen_after
    dense = np.full((n, 3, 3), np.nan)
    xy = lane.from_lane(np.full(n, 1.0), np.zeros(n))
    dense[:200, 0, :2], dense[:200, 0, 2] = xy[:200], 1.4
    dense[back:, 1, :2], dense[back:, 1, 2] = xy[back:], 1.4
    dense[:, 2, :2] = lane.from_lane(4.0 + crowd_speed * np.arange(n) / rate, np.zeros(n))
    dense[:, 2, 2] = 1.4
    cap = Capture.from_dense(dense, ["*0", "*1", "*2"], rate, units="m")
    table = SampleTable.build(cap, lane)
    tracks = build_group_tracks(cap, table, np.array([0, 1, 2]), 3)
    n_s = int(lane.length // 0.5)
    velocity = np.full((n // 30 + 2, n_s), crowd_speed)
    return tracks, FlowField(velocity, 0.25, lane.length / n_s, lane.length), rate


def test_a_walker_standing_while_the_crowd_flows_is_linked_by_its_own_speed():
    """A walker hidden for 2 s at the front of a jam: it stands (s = 1 m before and
    after) while the crowd's flow around it says 0.5 m/s.

    Following the flow predicts it 1 m ahead, outside the gate: with ``"flow"`` there
    is no link. Its own speed (0) predicts it exactly: ``"either"`` (the default)
    links it at almost no cost.
    """
    from crowdmocap.labeling.linking import score_candidates

    tracks, flow, rate = _standing_then_hidden(2.0, seen_after=160, crowd_speed=0.5)
    keep = np.array([0, 1, 2])
    plain = score_candidates(tracks, keep, flow, rate, LabelingOptions(link_predictor="flow"))
    assert plain.before.size == 0
    either = score_candidates(tracks, keep, flow, rate, LabelingOptions())
    assert either.before.tolist() == [0]
    assert either.after.tolist() == [1]
    assert either.cost[0] < 0.01


def test_a_walker_hidden_twelve_and_a_half_seconds_is_still_a_link_candidate():
    """A walker standing hidden for 12.5 s in a jam (a 24-person real-oval replay hid one
    for 12.5 s, and a neighbour's chain took its next piece; an earlier one hid one for
    10.2 s) is searched by default (``link_search_gap_s`` 16 s); with the former 12 s
    it is no candidate."""
    from crowdmocap.labeling.linking import score_candidates

    tracks, flow, rate = _standing_then_hidden(12.5)
    keep = np.array([0, 1, 2])
    found = score_candidates(tracks, keep, flow, rate, LabelingOptions())
    assert list(zip(found.before.tolist(), found.after.tolist(), strict=True)) == [(0, 1)]
    assert found.cost[0] < 0.01 + 0.02 * np.log(1 + 0.12 * 12.5 / 0.4)  # + the gap's cost
    short = score_candidates(tracks, keep, flow, rate, LabelingOptions(link_search_gap_s=12.0))
    assert short.before.size == 0


def test_a_walker_seen_elsewhere_when_a_track_starts_is_not_that_track():
    """The standing walker of the scenes above, hidden 2 s, its track resuming where it
    stood (frame 440). Short pieces (too short to be tracks) continue its first track
    until frame 500: at a trial's start such pieces showed a walker's shoulder behind
    while the walker ahead appeared 0.5 m farther on, and the two were linked. Where
    the pieces put the walker at the resumed track's place, the link stays a
    candidate; 0.6 m behind it (0.48 m when the track starts, over the 0.33 m
    ``group_max_distance_m``), it is none."""
    from crowdmocap.labeling.extensions import TrackExtensions
    from crowdmocap.labeling.linking import score_candidates

    tracks, flow, rate = _standing_then_hidden(2.0, crowd_speed=0.5)
    keep = np.array([0, 1, 2])
    last = tracks.stop - 1
    for s_last, linked in ((1.0, True), (0.4, False)):
        ext_last, ext_s = last.copy(), tracks.s_at(np.arange(3), last)
        ext_last[0], ext_s[0] = 500, s_last
        found = score_candidates(
            tracks,
            keep,
            flow,
            rate,
            LabelingOptions(),
            extensions=TrackExtensions(ext_last, ext_s),
        )
        pairs = list(zip(found.before.tolist(), found.after.tolist(), strict=True))
        assert ((0, 1) in pairs) is linked, s_last


def _four_tracks() -> GroupTracks:
    """Two walkers 0.5 m apart, seen on frames 0-99 (tracks 0 ahead, 1 behind) and
    again on 200-299 (2 ahead, 3 behind), moving 0.01 m per frame."""
    start = np.array([0, 0, 200, 200])
    stop = start + 100
    s0 = np.array([1.0, 0.5, 3.0, 2.5])
    s = np.concatenate([s0[g] + 0.01 * np.arange(100) for g in range(4)])
    return GroupTracks(
        start=start,
        stop=stop,
        offset=np.arange(5) * 100,
        s=s,
        d=np.zeros(400),
        count=np.full(400, 4),
        n_samples=np.full(4, 400),
        period=LANE.length,
    )


def test_links_swapping_neighbours_are_undone():
    """Scored alone, the links 0 -> 3 and 1 -> 2 are cheapest: the walker ahead would
    come back behind. The crossed pair (0 -> 2, 1 -> 3) costs 0.4 more in all: within
    a penalty of 0.5 it replaces them, not within 0.3, nor when one of the crossed
    links is no candidate, unless the candidates scored with wider gates hold it."""
    from crowdmocap.labeling.linking import LinkCandidates, _keep_single_file_order

    tracks = _four_tracks()
    cand = LinkCandidates(
        before=np.array([0, 1, 0, 1]),
        after=np.array([3, 2, 2, 3]),
        cost=np.array([0.1, 0.1, 0.3, 0.3]),
        gap_s=np.full(4, 100 / 120),
    )
    chosen = np.array([True, True, False, False])
    undone, same = _keep_single_file_order(tracks, cand, chosen, 0.5)
    assert undone.tolist() == [False, False, True, True]
    assert same is cand
    assert _keep_single_file_order(tracks, cand, chosen, 0.3)[0].tolist() == chosen.tolist()
    partial = LinkCandidates(cand.before[:3], cand.after[:3], cand.cost[:3], cand.gap_s[:3])
    assert _keep_single_file_order(tracks, partial, chosen[:3], 0.5)[0].tolist() == [
        True,
        True,
        False,
    ]
    # The missing crossed link scored with wider gates (asked only when needed, for
    # the crossed pair alone): the pair is undone, the link appended to the candidates.
    calls = []

    def wider(before: np.ndarray, after: np.ndarray) -> LinkCandidates:
        calls.append(sorted(zip(before.tolist(), after.tolist(), strict=True)))
        rows = [i for i in range(4) if (cand.before[i], cand.after[i]) in calls[-1]]
        return LinkCandidates(
            cand.before[rows], cand.after[rows], cand.cost[rows], cand.gap_s[rows]
        )

    undone, grown = _keep_single_file_order(tracks, partial, chosen[:3], 0.5, wider=wider)
    assert undone.tolist() == [False, False, True, True]
    assert (grown.before[3], grown.after[3], grown.cost[3]) == (1, 3, 0.3)
    assert calls == [[(0, 2), (1, 3)]]
    _keep_single_file_order(tracks, cand, chosen, 0.5, wider=wider)
    assert len(calls) == 1  # every crossed link a candidate: never asked


def test_swapped_neighbours_never_seen_together_again_are_compared_along_the_flow():
    """Two walkers 0.5 m apart (tracks 0 ahead, 1 behind, frames 0-99) come back one
    after the other: track 3 on frames 200-299 where the one behind walks, track 2
    from frame 330 where the one ahead does (a 24-person real-oval replay: two
    neighbours hidden 4 and 8 s, exchanged for 11 s). The links 0 -> 3 and 1 -> 2
    swap them, but 3 and 2 are never seen together: carried along the crowd's flow
    (1.2 m/s) for the 31 frames between, track 3 lies 0.5 m behind track 2, and the
    crossed pair replaces them. Without the flow they cannot be compared."""
    from crowdmocap.labeling.linking import LinkCandidates, _keep_single_file_order

    start = np.array([0, 0, 330, 200])
    s0 = np.array([1.0, 0.5, 4.3, 2.5])
    tracks = GroupTracks(
        start=start,
        stop=start + 100,
        offset=np.arange(5) * 100,
        s=np.concatenate([s0[g] + 0.01 * np.arange(100) for g in range(4)]),
        d=np.zeros(400),
        count=np.full(400, 4),
        n_samples=np.full(4, 400),
        period=LANE.length,
    )
    n_s = 40
    flow = FlowField(np.full((20, n_s), 1.2), 0.25, LANE.length / n_s, LANE.length)
    cand = LinkCandidates(
        before=np.array([0, 1, 0, 1]),
        after=np.array([3, 2, 2, 3]),
        cost=np.array([0.1, 0.1, 0.3, 0.3]),
        gap_s=np.array([100, 230, 230, 100]) / 120,
    )
    chosen = np.array([True, True, False, False])
    carried, _ = _keep_single_file_order(
        tracks, cand, chosen, 0.5, flow=flow, frame_rate=120.0, carry_s=2.0
    )
    assert carried.tolist() == [False, False, True, True]
    with pytest.raises(ConfigError, match="link_order_carry_s"):
        LabelingOptions(link_order_carry_s=-1.0)
    for kwargs in ({}, {"flow": flow, "carry_s": 0.2}):  # no flow; 24 frames < 31
        assert _keep_single_file_order(tracks, cand, chosen, 0.5, **kwargs)[0].tolist() == [
            True,
            True,
            False,
            False,
        ]


def test_links_keeping_the_order_are_left_alone():
    """The chosen links 0 -> 2 and 1 -> 3 keep the order: nothing changes, even if the
    crossed pair is cheaper (the matching already weighed it)."""
    from crowdmocap.labeling.linking import LinkCandidates, _keep_single_file_order

    cand = LinkCandidates(
        before=np.array([0, 1, 0, 1]),
        after=np.array([2, 3, 3, 2]),
        cost=np.array([0.3, 0.3, 0.1, 0.1]),
        gap_s=np.full(4, 100 / 120),
    )
    chosen = np.array([True, True, False, False])
    kept, _ = _keep_single_file_order(_four_tracks(), cand, chosen, 0.5)
    assert kept.tolist() == chosen.tolist()


def _one_walker(
    start: list[int], stop: list[int], ahead: list[float], across: list[float]
) -> GroupTracks:
    """Tracks of a walker at 0.01 m per frame (s = 1 m on frame 0), each shifted
    ``ahead`` metres along the lane and ``across`` metres across it."""
    begin, end = np.array(start), np.array(stop)
    offset = np.concatenate(([0], np.cumsum(end - begin)))
    s = np.concatenate(
        [1.0 + 0.01 * np.arange(a, b) + k for a, b, k in zip(begin, end, ahead, strict=True)]
    )
    d = np.repeat(np.asarray(across, dtype=np.float64), end - begin)
    return GroupTracks(
        start=begin,
        stop=end,
        offset=offset,
        s=s,
        d=d,
        count=np.ones(s.size, dtype=np.int64),
        n_samples=end - begin,
        period=LANE.length,
    )


def _walker_pieces(lateral_c: float = 0.0, ahead_c: float = 0.0) -> GroupTracks:
    """A walker at 0.01 m per frame seen as track 0 (frames 0-99) and track 2
    (300-399); track 1 (110-289) is seen in between, ``ahead_c`` metres ahead of it
    along the lane and ``lateral_c`` across."""
    return _one_walker([0, 110, 300], [100, 290, 400], [0.0, ahead_c, 0.0], [0.0, lateral_c, 0.0])


def test_a_link_hiding_the_walker_where_another_track_is_seen_is_occupied():
    """Linked across frames 100-299, the walker (bridged along the crowd's flow, 1.2
    m/s) would be hidden where track 1 is seen for 180 frames: the gap is occupied,
    that track is the walker (two chains sharing one body took turns so on an
    independent real oval). Track 1 one body (0.6 m) ahead, or abreast 0.5 m across
    the lane, leaves the gap free; the links through track 1 are never checked (gaps
    under 0.5 s)."""
    from crowdmocap.labeling.linking import occupied_gaps
    from crowdmocap.labeling.tracks import FlowField, alive_table

    n_s = int(LANE.length // 0.5)
    flow = FlowField(np.full((21, n_s), 1.2), 0.25, LANE.length / n_s, LANE.length)
    before, after = np.array([0, 0, 1]), np.array([2, 1, 2])

    def occupied(tracks: GroupTracks) -> list[int]:
        keep = np.arange(3)
        alive = alive_table(tracks, keep, int(tracks.stop.max()))
        end_a, start_b = tracks.stop[before] - 1, tracks.start[after]
        s_end, s_start = tracks.s_at(before, end_a), tracks.s_at(after, start_b)
        found = occupied_gaps(
            tracks, alive, flow, 120.0, before, after, end_a, start_b, s_end, s_start
        )
        return [int(x) for x in found]

    assert occupied(_walker_pieces()) == [1, 0, 0]
    assert occupied(_walker_pieces(ahead_c=0.6)) == [0, 0, 0]
    assert occupied(_walker_pieces(lateral_c=0.5)) == [0, 0, 0]
    # Scored as a candidate, the occupied link pays the single-file penalty.
    from crowdmocap.labeling.linking import score_candidates

    cand = score_candidates(_walker_pieces(), np.arange(3), flow, 120.0, LabelingOptions())
    pairs = zip(cand.before.tolist(), cand.after.tolist(), cand.cost.tolist(), strict=True)
    cost = {(a, b): c for a, b, c in pairs}
    assert cost[(0, 2)] >= 0.5
    assert cost[(0, 1)] < 0.05
    assert cost[(1, 2)] < 0.05


def test_a_mismatch_is_weighed_by_the_gate_of_its_gap():
    """The weight is the zero-gap gate over the gap's gate, 0.4 / (0.4 + 0.12 gap): 1
    over an overlap or no gap, 0.5 over 3.33 s; ``score_candidates`` multiplies each
    gapped link's mismatch by it (here a walker standing hidden 2 s and seen again 5 cm
    ahead of where it stood), and leaves it in metres with ``link_cost_in_gates`` off;
    the gap's cost is added apart."""
    from crowdmocap.labeling.linking import gate_weight, score_candidates

    options = LabelingOptions()
    weight = gate_weight(np.array([-0.5, 0.0, 10.0 / 3.0, 5.0]), options)
    assert weight == pytest.approx([1.0, 1.0, 0.5, 0.4 / 1.0])
    tracks, flow, rate = _standing_then_hidden(2.0)
    s = tracks.s.copy()
    s[tracks.block(1)] += 0.05
    moved = dataclasses.replace(tracks, s=s)
    keep = np.array([0, 1, 2])
    no_gap_cost = LabelingOptions(link_gap_cost_m=0.0)
    on = score_candidates(moved, keep, flow, rate, no_gap_cost)
    off = score_candidates(
        moved, keep, flow, rate, LabelingOptions(link_cost_in_gates=False, link_gap_cost_m=0.0)
    )
    assert on.before.tolist() == off.before.tolist() == [0]
    assert off.cost[0] == pytest.approx(0.05, abs=1e-9)
    w = gate_weight(off.gap_s, options)[0]
    assert on.cost[0] == pytest.approx(0.05 * w, abs=1e-12)
    # The gap's cost (the default) comes on top: 0.02 m times log(1 / weight).
    full = score_candidates(moved, keep, flow, rate, options)
    assert full.cost[0] == pytest.approx(0.05 * w - 0.02 * np.log(w), abs=1e-12)


def test_two_hidden_neighbours_keep_their_short_links_in_gates():
    """The two walkers of a 20-person real-oval replay (20_2 from 0 s, seed 17), hidden
    together for 3-4 s: walker A's track ends (end 0) and resumes 4.10 s later (start 3);
    walker B's piece (end 1) overlaps its next track (start 2) by a frame. Right: 1 -> 2
    (0.010 m) and 0 -> 3 (0.415 m); crossed: 0 -> 2 (0.085 m over 3.21 s) and 1 -> 3
    (0.218 m over 0.88 s). In metres the crossed pair costs less (0.303 against 0.425 m)
    and the two exchanged identities; weighed by their gates the right pair wins."""
    from crowdmocap.labeling.linking import gate_weight

    before = np.array([1, 0, 0, 1])
    after = np.array([2, 3, 2, 3])
    metres = np.array([0.010, 0.415, 0.085, 0.218])
    gap_s = np.array([-0.01, 4.10, 3.21, 0.88])
    right = [True, True, False, False]
    assert _match(4, before, after, metres, 0.7).tolist() != right
    weight = gate_weight(gap_s, LabelingOptions())
    weighed = metres * weight
    assert _match(4, before, after, weighed, 0.7).tolist() == right
    with_gap = weighed - LabelingOptions().link_gap_cost_m * np.log(weight)
    assert _match(4, before, after, with_gap, 0.7).tolist() == right


def test_a_short_link_beats_a_long_one_of_nearly_the_same_weighed_mismatch():
    """A 24-person real-oval replay (24_1 from 40 s, seed 12) near its end: walker A's
    track ends 0.37 s before a track starts (0.023 m off), its neighbour B's 5.46 s
    before (0.050 m off; B stays hidden to the end). Weighed by their gates the long
    link costs 0.019 against 0.021 m and took A's track; the gap's cost,
    ``link_gap_cost_m`` (0.02 m) times log(gate / zero-gap gate), gives it back to A.
    With both links of the scene before (an exchange) the gap's cost changes nothing:
    the two pairings have the same total gap, and the logarithm still favours the
    right one."""
    from crowdmocap.labeling.linking import gate_weight

    options = LabelingOptions()
    assert options.link_gap_cost_m == 0.02
    gap_s = np.array([0.37, 5.46])
    weight = gate_weight(gap_s, options)
    weighed = np.array([0.023, 0.050]) * weight
    assert weighed[1] < weighed[0]
    before, after = np.array([0, 1]), np.array([2, 2])
    assert _match(3, before, after, weighed, 0.7).tolist() == [False, True]
    with_gap = weighed - options.link_gap_cost_m * np.log(weight)
    assert _match(3, before, after, with_gap, 0.7).tolist() == [True, False]
    with pytest.raises(ConfigError, match="link_gap_cost_m"):
        LabelingOptions(link_gap_cost_m=-0.01)
