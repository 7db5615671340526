"""Assignment of fragments to participant tracks; the package's cheap import."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from crowdmocap.data import Capture
from crowdmocap.errors import ConfigError
from crowdmocap.geometry.lane import CircleLane
from crowdmocap.labeling._tables import SampleTable
from crowdmocap.labeling.assignment import (
    ParticipantTracks,
    absorb_leftovers,
    assign_fragments,
    build_participant_tracks,
)
from crowdmocap.labeling.options import LabelingOptions
from crowdmocap.labeling.tracks import build_flow_field, build_group_tracks

LANE = CircleLane(2.0)


def _one_walker(speed: float, n_frames: int = 48) -> tuple[Capture, ParticipantTracks]:
    """A walker's centre at ``speed`` m/s; fragment 0 its marker, fragment 1 a static ghost."""
    s = 1.0 + speed * np.arange(n_frames) / 120
    dense = np.full((n_frames, 2, 3), np.nan)
    dense[:, 0, :2] = LANE.from_lane(s + 0.02, np.zeros(n_frames))
    dense[:, 1, :2] = LANE.from_lane(np.full(n_frames, s[n_frames // 2]), np.zeros(n_frames))
    dense[:, :, 2] = 1.4
    cap = Capture.from_dense(dense, ["*0", "*1"], 120.0, units="m")
    ptracks = ParticipantTracks(
        s[:, None], np.zeros((n_frames, 1)), np.ones((n_frames, 1), bool), LANE.length
    )
    return cap, ptracks


def test_static_ghost_beside_a_slow_walker_is_nobody():
    """A walker at 0.25 m/s passes a static ghost for 0.4 s (48 frames).

    The ghost's offset from the walker's centre changes by 0.1 m, under the absolute
    drift limit (0.12 m), but as much as the walker moves: it stays put, so it is no
    marker of the walker. The walker's own marker is kept.
    """
    cap, ptracks = _one_walker(0.25)
    table = SampleTable.build(cap, LANE)
    result = assign_fragments(cap, table, ptracks, LabelingOptions())
    assert result.participant.tolist() == [0, -1]


def test_standing_walker_keeps_its_still_marker():
    """A walker standing still: its (still) marker drifts by nothing relative to it."""
    cap, ptracks = _one_walker(0.0)
    table = SampleTable.build(cap, LANE)
    result = assign_fragments(cap, table, ptracks, LabelingOptions())
    assert result.participant[0] == 0


def test_a_shoulder_swinging_along_the_lane_of_a_creeping_walker_is_its_own():
    """A walker creeps at 5 cm/s in a jam while its torso turns 30 degrees in 0.4 s:
    its left shoulder, seen alone, swings 0.1 m along the lane against a centre that
    moves 2 cm, as a point the walker passes would. But the shoulder itself moves 0.12 m
    (a point left behind stays put): the walker keeps it. (A static ghost beside a
    walker that moves on is still nobody's: the test above.)"""
    n = 48
    t = np.arange(n) / 120
    centre = 1.0 + 0.05 * t
    phi = np.radians(np.linspace(0.0, 30.0, n))
    dense = np.full((n, 1, 3), np.nan)
    dense[:, 0, :2] = LANE.from_lane(centre + 0.2 * np.sin(phi), 0.2 * np.cos(phi))
    dense[..., 2] = 1.4
    cap = Capture.from_dense(dense, ["*0"], 120.0, units="m")
    ptracks = ParticipantTracks(
        centre[:, None], np.zeros((n, 1)), np.ones((n, 1), bool), LANE.length
    )
    table = SampleTable.build(cap, LANE)
    result = assign_fragments(cap, table, ptracks, LabelingOptions())
    assert result.participant.tolist() == [0]


def test_assignment_does_not_depend_on_the_chunk_size(rng):
    """Fragments processed in chunks of any size give the same costs (exact)."""
    n_frames, n_people = 600, 5
    s = np.arange(n_people)[None, :] * 2.4 + 0.9 * np.arange(n_frames)[:, None] / 120
    dense = np.full((n_frames, n_people, 3), np.nan)
    dense[..., :2] = LANE.from_lane(s + rng.normal(0, 0.003, s.shape), np.zeros_like(s))
    dense[..., 2] = 1.4
    dense[rng.random((n_frames, n_people)) < 0.05] = np.nan
    cap = Capture.from_dense(dense, [f"*{k}" for k in range(n_people)], 120.0, units="m")
    ptracks = ParticipantTracks(s, np.zeros_like(s), np.ones(s.shape, bool), LANE.length)
    table = SampleTable.build(cap, LANE)
    whole = assign_fragments(cap, table, ptracks, LabelingOptions())
    small = assign_fragments(cap, table, ptracks, LabelingOptions(), chunk_samples=37)
    assert np.array_equal(whole.participant, small.participant)
    assert np.array_equal(whole.mean_cost, small.mean_cost)
    assert np.array_equal(whole.max_cost, small.max_cost)
    truth = cap.fragment_point  # point k is walker k
    assert np.array_equal(whole.participant, truth)


def test_options_import_is_cheap_and_public_names_resolve():
    """Importing the options does not import scipy nor the pipeline (PEP 562 names)."""
    code = (
        "import sys; import crowdmocap.labeling.options; "
        "print('scipy' in sys.modules, 'crowdmocap.labeling.pipeline' in sys.modules); "
        "from crowdmocap.labeling import label_capture, load_overrides; "
        "print(callable(label_capture), callable(load_overrides))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout.split()
    assert out == ["False", "False", "True", "True"]


def _drifting_marker(
    seconds: float, drift_m: float, speed: float
) -> tuple[Capture, ParticipantTracks]:
    """A walker at ``speed`` m/s and one marker whose offset from its centre goes from
    +``drift_m / 2`` to ``-drift_m / 2`` over ``seconds`` (the centre, the mean of the
    markers seen, moves against it as the others come and go)."""
    n_frames = round(seconds * 120)
    s = 1.0 + speed * np.arange(n_frames) / 120
    offset = np.linspace(drift_m / 2, -drift_m / 2, n_frames)
    dense = np.full((n_frames, 1, 3), np.nan)
    dense[:, 0, :2] = LANE.from_lane(s + offset, np.zeros(n_frames))
    dense[:, :, 2] = 1.4
    cap = Capture.from_dense(dense, ["*0"], 120.0, units="m")
    ptracks = ParticipantTracks(
        s[:, None], np.zeros((n_frames, 1)), np.ones((n_frames, 1), bool), LANE.length
    )
    return cap, ptracks


def test_drift_allowed_grows_with_the_fragment_duration():
    """A 6 s marker drifting 0.15 m against its walker's centre is the walker's
    (0.12 m + 0.02 m/s x 6 s = 0.24 m allowed); over 0.5 s the same drift is not
    (0.13 m allowed; the walker at 1 m/s moves far more, so the marker does not stay
    put), nor over 6 s without the growth."""
    for seconds, speed, options, expected in (
        (6.0, 0.3, LabelingOptions(), 0),
        (0.5, 1.0, LabelingOptions(), -1),
        (0.5, 1.0, LabelingOptions(assign_max_drift_m=0.2), 0),
        (6.0, 0.3, LabelingOptions(assign_drift_growth_m_per_s=0.0), -1),
    ):
        cap, ptracks = _drifting_marker(seconds, 0.15, speed)
        result = assign_fragments(cap, SampleTable.build(cap, LANE), ptracks, options)
        assert result.participant.tolist() == [expected], (seconds, options)


def test_drift_against_a_centre_nobody_sees_is_no_evidence():
    """A 0.4 s marker drifting 0.15 m against a walker's centre that moves at 0.7 m/s
    (a real-oval replay: a left shoulder seen before its walker's first track, while
    its centre was extrapolated along the crowd's flow). Against a measured centre it
    is refused (0.13 m allowed); against a centre measured on none of its frames the
    drift says nothing and it is the walker's. A static ghost beside that unseen walker
    still stays put while the centre moves on: nobody's."""
    cap, seen = _drifting_marker(0.4, 0.15, 0.7)
    table = SampleTable.build(cap, LANE)
    assert assign_fragments(cap, table, seen, LabelingOptions()).participant.tolist() == [-1]
    unseen = ParticipantTracks(seen.s, seen.d, np.zeros_like(seen.measured), seen.period)
    assert assign_fragments(cap, table, unseen, LabelingOptions()).participant.tolist() == [0]
    cap, walker = _one_walker(0.25)
    hidden = ParticipantTracks(walker.s, walker.d, np.zeros_like(walker.measured), walker.period)
    result = assign_fragments(cap, SampleTable.build(cap, LANE), hidden, LabelingOptions())
    assert result.participant.tolist() == [0, -1]


def test_a_marker_getting_ahead_of_an_unseen_centre_is_no_point_left_behind():
    """A walker hidden but for one shoulder goes faster than the centre guessed along
    the flow: over 0.7 s the guess moves 0.09 m, the shoulder 0.16 m (a real-oval
    replay: the walker's left shoulder, 82 frames in the middle of a 3 s hide, was
    left to nobody). Its offset changes by 0.07 m, more than 0.7 times the guess's
    travel, as a point left behind would, but it gets ahead: it is the walker's. The
    same marker falling as far behind the guess stays nobody's."""
    n = 84
    t = np.arange(n) / 120
    centre = 1.0 + 0.13 * t  # the guess: 0.09 m in 0.7 s
    for sign, expected in ((1.0, 0), (-1.0, -1)):
        marker = centre - 0.03 * sign + sign * 0.1 * t  # offset -0.03 -> +0.04 (or back)
        dense = np.full((n, 1, 3), np.nan)
        dense[:, 0, :2] = LANE.from_lane(marker, np.zeros(n))
        dense[:, 0, 2] = 1.4
        cap = Capture.from_dense(dense, ["*0"], 120.0, units="m")
        table = SampleTable.build(cap, LANE)
        unseen = ParticipantTracks(
            centre[:, None], np.zeros((n, 1)), np.zeros((n, 1), bool), LANE.length
        )
        result = assign_fragments(cap, table, unseen, LabelingOptions())
        assert result.participant.tolist() == [expected]


def test_owner_keeps_a_turning_shoulder_but_not_a_ghost_it_passes():
    """A walker creeping at 0.1 m/s turns: over 0.5 s one of its shoulder markers goes
    from 0.05 m ahead of the centre to 0.05 m behind it (0.1 m of drift, twice what the
    centre covers: it looks like a marker staying put). The grouping joined it with the
    walker's other markers (``owner``), and it moves itself (0.05 m the other way), so
    the walker keeps it. A static ghost the same walker passes, grouped with it too,
    moves by nothing: it stays nobody's. Without an owner both are nobody's.
    """
    cap, ptracks = _drifting_marker(0.5, 0.1, 0.1)
    table = SampleTable.build(cap, LANE)
    options = LabelingOptions()
    assert assign_fragments(cap, table, ptracks, options).participant.tolist() == [-1]
    owned = assign_fragments(cap, table, ptracks, options, owner=np.array([0]))
    assert owned.participant.tolist() == [0]
    assert owned.mean_cost[0] < options.assign_mean_distance_m

    cap, ptracks = _one_walker(0.25)
    table = SampleTable.build(cap, LANE)
    owned = assign_fragments(cap, table, ptracks, options, owner=np.array([0, 0]))
    assert owned.participant.tolist() == [0, -1]
    # Not owned: the general rules decide (the ghost is still refused).
    free = assign_fragments(cap, table, ptracks, options, owner=np.array([-1, -1]))
    assert free.participant.tolist() == [0, -1]


def test_owner_keeps_a_creeping_bodys_marker_but_not_a_still_point():
    """A walker creeps at 0.1 m/s in a jam: over 0.5 s its measured centre moves
    0.05 m while one of its markers moves 0.02 m (its offset changes by 0.07 m, as the
    markers seen come and go). Under 0.1 m of the centre's travel, only a point that
    moves less than 1.5 cm is still: the walker keeps its marker (the former limit,
    3 cm, took it for a point standing still). A static ghost the walker passes,
    grouped with it, is still refused."""
    cap, ptracks = _drifting_marker(0.5, 0.07, 0.1)
    table = SampleTable.build(cap, LANE)
    owner = np.array([0])
    assert assign_fragments(cap, table, ptracks, LabelingOptions()).participant[0] == -1
    assert (
        assign_fragments(cap, table, ptracks, LabelingOptions(), owner=owner).participant[0] == 0
    )
    former = LabelingOptions(assign_still_min_travel_m=1e-6)
    assert assign_fragments(cap, table, ptracks, former, owner=owner).participant[0] == -1

    cap, ptracks = _one_walker(0.1, n_frames=60)
    table = SampleTable.build(cap, LANE)
    owned = assign_fragments(cap, table, ptracks, LabelingOptions(), owner=np.array([0, 0]))
    assert owned.participant.tolist() == [0, -1]


def test_owner_keeps_a_shoulder_a_body_turned_on_the_spot_holds_along_the_lane():
    """A walker creeping at 0.1 m/s in a jam stands turned across the lane: one shoulder
    is 0.19 m ahead of the centre along the lane for 0.5 s, moving with the body. Alone it
    is too far for anyone (0.15 m); grouped with the walker's markers it stays the
    walker's (0.22 m for an owner). A point 0.3 m ahead is nobody's even so."""
    n_frames = 60
    s = 1.0 + 0.1 * np.arange(n_frames) / 120
    ptracks = ParticipantTracks(
        s[:, None], np.zeros((n_frames, 1)), np.ones((n_frames, 1), bool), LANE.length
    )
    for ahead, free, owned in ((0.19, -1, 0), (0.3, -1, -1)):
        dense = np.full((n_frames, 1, 3), np.nan)
        dense[:, 0, :2] = LANE.from_lane(s + ahead, np.zeros(n_frames))
        dense[:, :, 2] = 1.4
        cap = Capture.from_dense(dense, ["*0"], 120.0, units="m")
        table = SampleTable.build(cap, LANE)
        options = LabelingOptions()
        assert assign_fragments(cap, table, ptracks, options).participant[0] == free
        result = assign_fragments(cap, table, ptracks, options, owner=np.array([0]))
        assert result.participant[0] == owned, ahead
    former = LabelingOptions(assign_owner_mean_distance_m=0.15, assign_owner_max_distance_m=0.35)
    dense[:, 0, :2] = LANE.from_lane(s + 0.19, np.zeros(n_frames))
    cap = Capture.from_dense(dense, ["*0"], 120.0, units="m")
    table = SampleTable.build(cap, LANE)
    assert assign_fragments(cap, table, ptracks, former, owner=np.array([0])).participant[0] == -1


def test_a_shoulder_the_body_turns_about_stays_its_participants():
    """A walker turns 60 degrees in 0.5 s about its left shoulder: the shoulder stands
    still while the centre (between the shoulders) moves 0.17 m along the lane, as a
    ghost the walker passes would. But it keeps its distances to the right shoulder and
    the head seen with it (a rigid body): with its group known, the walker keeps it.
    With the right shoulder alone the rule cannot tell (a walker passing a still point
    beside it keeps its distance for a while); a ghost the walker passes, grouped with
    the walker's marker, does not keep its distance either."""
    n = 60
    phi = np.radians(np.linspace(0.0, 60.0, n))
    s_left, d_left = np.full(n, 1.0), np.full(n, 0.2)
    s_right, d_right = 1.0 + 0.4 * np.sin(phi), 0.2 - 0.4 * np.cos(phi)
    centre_s, centre_d = (s_left + s_right) / 2, (d_left + d_right) / 2
    dense = np.full((n, 3, 3), np.nan)
    dense[:, 0, :2] = LANE.from_lane(s_left, d_left)
    dense[:, 1, :2] = LANE.from_lane(s_right, d_right)
    dense[:, 2, :2] = LANE.from_lane(centre_s, centre_d)
    dense[:, :2, 2] = 1.4
    dense[:, 2, 2] = 1.65
    ptracks = ParticipantTracks(
        centre_s[:, None], centre_d[:, None], np.ones((n, 1), bool), LANE.length
    )
    options = LabelingOptions()
    for markers, expected in (([0, 1, 2], [0, 0, 0]), ([0, 1], [-1, 0])):
        cap = Capture.from_dense(dense[:, markers], [f"*{k}" for k in markers], 120.0, units="m")
        table = SampleTable.build(cap, LANE)
        owner = group = np.zeros(len(markers), dtype=np.int64)
        alone = assign_fragments(cap, table, ptracks, options, owner=owner)
        assert alone.participant[0] == -1  # it stays put while the centre moves on
        with_group = assign_fragments(cap, table, ptracks, options, owner=owner, group=group)
        assert with_group.participant.tolist() == expected

    cap, ptracks = _one_walker(0.25)
    table = SampleTable.build(cap, LANE)
    owner = group = np.array([0, 0])
    passed = assign_fragments(cap, table, ptracks, options, owner=owner, group=group)
    assert passed.participant.tolist() == [0, -1]


def test_a_leftover_chain_no_one_takes_whole_is_given_group_by_group():
    """A walker's chain starts at frame 300 (group 0). Its first 2 s (group 1) were
    linked to a ghost that stays put at another place while the walker's chain is seen
    (group 2): whole, the leftover chain overlaps the walker for half its frames and no
    participant may take it. Group by group, the walker takes its first 2 s and the
    ghost stays nobody's."""
    n = 600
    s = 1.0 + 0.5 * np.arange(n) / 120
    dense = np.full((n, 3, 3), np.nan)
    dense[300:, 0, :2] = LANE.from_lane(s[300:], np.zeros(300))
    dense[:250, 1, :2] = LANE.from_lane(s[:250], np.zeros(250))
    dense[300:, 2, :2] = LANE.from_lane(np.full(300, 6.0), np.zeros(300))
    dense[..., 2] = 1.4
    cap = Capture.from_dense(dense, ["*0", "*1", "*2"], 120.0, units="m")
    table = SampleTable.build(cap, LANE)
    tracks = build_group_tracks(cap, table, np.arange(3), 3)
    flow = build_flow_field(table, np.arange(table.frame.size), 120.0, n)
    members = [np.array([0])]
    whole, merges = absorb_leftovers(tracks, members, [np.array([1, 2])], flow, 120.0, n)
    assert sorted(whole[0].tolist()) == [0, 1]
    assert [(k, p, g.tolist()) for k, p, _, _, g in merges] == [(0, 0, [1])]


def _hidden_walker_comes_back(beside_a: bool):
    """Walkers A and B walk at 0.5 m/s throughout; C walks with them for 2 s, is hidden
    and stands for 2 s, and walks on seen from 4 to 7 s (group 3): C's centre carried
    along the flow meanwhile is 1 m ahead of it. With ``beside_a``, group 3 is instead
    a second group of A's body, 5 cm from it."""
    n = 840
    t = np.arange(n) / 120
    s_c = 3.0 + 0.5 * np.minimum(t, 2.0) + 0.5 * np.maximum(t - 4.0, 0.0)
    dense = np.full((n, 4, 3), np.nan)
    dense[:, 0, :2] = LANE.from_lane(1.0 + 0.5 * t, np.zeros(n))
    dense[:, 1, :2] = LANE.from_lane(6.0 + 0.5 * t, np.zeros(n))
    dense[:240, 2, :2] = LANE.from_lane(s_c[:240], np.zeros(240))
    late = (1.05 + 0.5 * t[480:]) if beside_a else s_c[480:]
    dense[480:, 3, :2] = LANE.from_lane(late, np.zeros(n - 480))
    dense[..., 2] = 1.4
    cap = Capture.from_dense(dense, [f"*{k}" for k in range(4)], 120.0, units="m")
    table = SampleTable.build(cap, LANE)
    tracks = build_group_tracks(cap, table, np.arange(4), 4)
    flow = build_flow_field(table, np.arange(table.frame.size), 120.0, n)
    members = [np.array([0]), np.array([1]), np.array([2])]
    return tracks, members, flow, n


@pytest.mark.parametrize("beside_a", [False, True])
def test_a_leftover_body_goes_to_the_one_walker_free_to_be_it(beside_a):
    """C's later body, 1 m from where C's centre is guessed, is too far for C to take
    it by distance; but with the participants' number given, every other walker is
    seen while it is, so it can only be C. A second group of A's body, seen beside A,
    is no one else's: it stays left over. Without the groups' bodies (the number of
    participants estimated) nothing changes."""
    tracks, members, flow, n = _hidden_walker_comes_back(beside_a)
    bodies = np.ones(4, dtype=bool)
    _, merged = absorb_leftovers(tracks, members, [np.array([3])], flow, 120.0, n)
    assert merged == []
    out, merged = absorb_leftovers(tracks, members, [np.array([3])], flow, 120.0, n, bodies=bodies)
    if beside_a:
        assert merged == []
    else:
        assert [(k, p) for k, p, _, _, _ in merged] == [(0, 2)]
        assert merged[0][2] > 0.4  # further than a leftover is taken by distance
        assert sorted(out[2].tolist()) == [2, 3]
    lone_marker = np.zeros(4, dtype=bool)  # no body: a ghost may linger so
    _, merged = absorb_leftovers(
        tracks, members, [np.array([3])], flow, 120.0, n, bodies=lone_marker
    )
    assert merged == []


def test_a_stray_group_in_a_chain_does_not_drag_the_centre():
    """A walker's four markers form group 0 over 5 s. Its chain also holds, for 0.7 s,
    a lone marker of the neighbour 0.9 m ahead (group 1, linked into the chain by
    mistake). Averaged with the walker's group, it put the centre 0.45 m ahead and the
    walker's own markers then seemed too far to be its own. The group showing the most
    markers leads: the centre stays on the body. A second group of the same body (its
    head, seen apart from the shoulders, 5 cm away) still counts, by its markers."""
    n = 600
    s = 1.0 + 0.8 * np.arange(n) / 120
    dense = np.full((n, 6, 3), np.nan)
    for k, (ds, dd) in enumerate([(0.0, -0.18), (0.02, 0.16), (-0.02, 0.08), (0.0, 0.0)]):
        dense[:, k, :2] = LANE.from_lane(s + ds, np.full(n, dd))
    dense[:, :4, 2] = 1.4
    dense[200:284, 4, :2] = LANE.from_lane(s[200:284] + 0.9, np.zeros(84))
    dense[200:284, 4, 2] = 1.4
    dense[400:500, 5, :2] = LANE.from_lane(s[400:500] + 0.05, np.zeros(100))
    dense[400:500, 5, 2] = 1.7
    cap = Capture.from_dense(dense, [f"*{k}" for k in range(6)], 120.0, units="m")
    table = SampleTable.build(cap, LANE)
    tracks = build_group_tracks(cap, table, np.array([0, 0, 0, 0, 1, 2]), 3)
    flow = build_flow_field(table, np.arange(table.frame.size), 120.0, n)
    ptracks = build_participant_tracks(tracks, [np.array([0, 1, 2])], flow, 120.0, n)
    body = np.mean([0.0, 0.02, -0.02, 0.0])
    ahead = np.abs(ptracks.s[:, 0] - (s + body))
    assert ahead[200:284].max() < 1e-9
    # The head's group (one marker, 5 cm ahead) counts as one marker of five.
    np.testing.assert_allclose(ptracks.s[400:500, 0], s[400:500] + (4 * body + 0.05) / 5)
    assert ptracks.measured[:, 0].all()


def test_a_slow_turn_about_a_shoulder_in_a_jam_keeps_the_shoulder():
    """In a jam a walker turns 9 degrees in 0.5 s about its left shoulder: the right
    shoulder moves 6 cm, the head 3 cm, the left shoulder not at all, while the measured
    centre (markers seen coming and going) moves 7 cm along the lane. The left shoulder
    looks like a point the walker passes, but it keeps its distances to the two markers
    seen with it while one of them moves 4 cm or more: a rigid body, the walker's (the
    former 8 cm of travel took it for a still point). A static point 0.1 m ahead of a
    walker creeping 6 cm past it, grouped with its markers, changes its distances to
    them: it stays nobody's."""
    n = 60
    phi = np.radians(np.linspace(0.0, 9.0, n))
    s_left, d_left = np.full(n, 1.0), np.full(n, 0.2)
    s_right, d_right = 1.0 + 0.4 * np.sin(phi), 0.2 - 0.4 * np.cos(phi)
    dense = np.full((n, 3, 3), np.nan)
    dense[:, 0, :2] = LANE.from_lane(s_left, d_left)
    dense[:, 1, :2] = LANE.from_lane(s_right, d_right)
    dense[:, 2, :2] = LANE.from_lane((s_left + s_right) / 2, (d_left + d_right) / 2)
    dense[:, :2, 2] = 1.4
    dense[:, 2, 2] = 1.65
    centre_s = 1.0 + np.linspace(0.0, 0.07, n)
    ptracks = ParticipantTracks(
        centre_s[:, None], np.zeros((n, 1)), np.ones((n, 1), bool), LANE.length
    )
    cap = Capture.from_dense(dense, ["*0", "*1", "*2"], 120.0, units="m")
    table = SampleTable.build(cap, LANE)
    owner = group = np.zeros(3, dtype=np.int64)
    for travel, expected in ((0.04, 0), (0.08, -1)):
        options = LabelingOptions(assign_rigid_min_travel_m=travel)
        result = assign_fragments(cap, table, ptracks, options, owner=owner, group=group)
        assert result.participant[0] == expected, travel
    assert LabelingOptions().assign_rigid_min_travel_m == 0.04

    s = 1.0 + 0.12 * np.arange(n) / 120
    dense = np.full((n, 3, 3), np.nan)
    dense[:, 0, :2] = LANE.from_lane(np.full(n, s[n // 2] + 0.1), np.zeros(n))
    dense[:, 1, :2] = LANE.from_lane(s - 0.02, np.full(n, 0.17))
    dense[:, 2, :2] = LANE.from_lane(s, np.zeros(n))
    dense[..., 2] = 1.4
    dense[:, 2, 2] = 1.65
    ptracks = ParticipantTracks(s[:, None], np.zeros((n, 1)), np.ones((n, 1), bool), LANE.length)
    cap = Capture.from_dense(dense, ["*0", "*1", "*2"], 120.0, units="m")
    table = SampleTable.build(cap, LANE)
    passed = assign_fragments(cap, table, ptracks, LabelingOptions(), owner=owner, group=group)
    assert passed.participant.tolist() == [-1, 0, 0]


def test_a_marker_of_a_body_standing_in_a_jam_is_not_still_when_its_centre_jumps():
    """A walker stands in a jam for 0.5 s, its left shoulder, right shoulder and head
    seen still (within a millimetre). Its measured centre jumps 7 cm along the lane
    halfway, as markers seen beside them come and go. Against that centre the left
    shoulder stays put while the centre moves: it looked like a point the walker passes
    (an independent dense oval lost 588 samples of true markers so). Neither of the two
    markers of its group seen with it travels 4 cm: the body stands with it, and it
    stays the walker's. With the rule off (``assign_standing_travel_m=0``) it is
    nobody's, and so it is with one companion only: a ghost 9 cm from a standing
    walker's shoulder looks the same (a CroMa replay took one so, and its position
    error rose 213 -> 351 mm). (A still point a creeping walker passes, its markers
    moving 6 cm meanwhile, is still nobody's: see the test above.)"""
    n = 60
    rng = np.random.default_rng(3)
    dense = np.full((n, 3, 3), np.nan)
    for k, (s0, d0, z) in enumerate([(1.0, 0.2, 1.4), (1.0, -0.2, 1.4), (1.0, 0.0, 1.65)]):
        dense[:, k, :2] = LANE.from_lane(np.full(n, s0), np.full(n, d0))
        dense[:, k, :2] += rng.uniform(-5e-4, 5e-4, (n, 2))
        dense[:, k, 2] = z
    centre_s = np.where(np.arange(n) < n // 2, 1.0, 1.07)
    ptracks = ParticipantTracks(
        centre_s[:, None], np.zeros((n, 1)), np.ones((n, 1), bool), LANE.length
    )
    cap = Capture.from_dense(dense, ["*0", "*1", "*2"], 120.0, units="m")
    table = SampleTable.build(cap, LANE)
    owner = group = np.zeros(3, dtype=np.int64)
    kept = assign_fragments(cap, table, ptracks, LabelingOptions(), owner=owner, group=group)
    assert kept.participant[0] == 0
    off = LabelingOptions(assign_standing_travel_m=0.0)
    refused = assign_fragments(cap, table, ptracks, off, owner=owner, group=group)
    assert refused.participant[0] == -1
    cap = Capture.from_dense(dense[:, :2], ["*0", "*1"], 120.0, units="m")
    table = SampleTable.build(cap, LANE)
    owner = group = np.zeros(2, dtype=np.int64)
    one = assign_fragments(cap, table, ptracks, LabelingOptions(), owner=owner, group=group)
    assert one.participant[0] == -1
    with pytest.raises(ConfigError, match="assign_standing_travel_m >= 0"):
        LabelingOptions(assign_standing_travel_m=-0.01)
