"""A shoulder's side read against the head seen with it (:mod:`crowdmocap.labeling.head_side`)."""

from __future__ import annotations

import numpy as np

from crowdmocap.labeling.head_side import side_by_the_head

#: Offsets across the lane, height and along it of H, L, R, N (as naming learns them).
TEMPLATE = np.array([[0.0, 0.3, 0.0], [0.19, 0.0, 0.0], [-0.2, 0.0, 0.0], [-0.1, 0.01, 0.0]])
KW = {"min_overlap": 12, "match_m": 0.08, "mismatch_m": 0.15}


def _scene(shoulder_from_head: float, role: int, blocker: int = 0):
    """Fragment 0: a shoulder named ``role`` on frames 0-99; fragment 1: a head refused
    as a misfit on frames 40-69, ``shoulder_from_head`` m across the lane from it
    (measured from a centre 0.15 m off, as a wrong name makes it); fragment 2 (with
    ``blocker`` frames from frame 45): another fragment named L meanwhile."""
    lengths = np.array([100, 30] + ([blocker] if blocker else []))
    starts = np.array([0, 40] + ([45] if blocker else []))
    stops = starts + lengths
    lat = np.concatenate(
        [np.full(100, 0.05), np.full(30, 0.05 - shoulder_from_head)]
        + ([np.full(blocker, 0.3)] if blocker else [])
    )
    marker = np.array([role, -1] + ([1] if blocker else []))
    misfit = np.array([False, True] + ([False] if blocker else []))
    head_like = np.array([False, True] + ([False] if blocker else []))
    chain = np.arange(lengths.size)
    return (marker, misfit, head_like, lat, chain, TEMPLATE, starts, stops)


def test_a_left_shoulder_named_n_is_renamed_by_the_head_seen_with_it():
    """0.19 m left of the head: L, not N (0.29 m off); the head is then named."""
    marker, misfit = side_by_the_head(*_scene(0.19, 3), **KW)
    assert marker.tolist() == [1, 0]
    assert misfit.tolist() == [False, False]


def test_a_right_shoulder_keeps_its_name_and_r_n_are_never_exchanged():
    """0.1 m right of the head: N stays N; R there also stays R (R and N lie 0.1 m apart,
    within what the rule can tell); the head is named when its shoulder fits."""
    for shoulder_from_head, role in ((-0.1, 3), (-0.13, 2)):
        marker, misfit = side_by_the_head(*_scene(shoulder_from_head, role), **KW)
        assert marker.tolist() == [role, 0]
        assert misfit.tolist() == [False, False]


def test_a_head_too_far_from_any_shoulder_role_stays_a_misfit():
    """0.45 m from the shoulder: no role fits, nothing changes."""
    marker, misfit = side_by_the_head(*_scene(0.45, 3), **KW)
    assert marker.tolist() == [3, -1]
    assert misfit.tolist() == [False, True]


def test_a_short_fragment_holding_the_role_gives_it_up_a_long_one_does_not():
    """A 7-frame fragment named L meanwhile (a ghost) gives L up; a 60-frame one keeps
    it, and the shoulder keeps its name (the head stays a misfit)."""
    marker, misfit = side_by_the_head(*_scene(0.19, 3, blocker=7), **KW)
    assert marker.tolist() == [1, 0, -1]
    assert misfit.tolist() == [False, False, True]
    marker, misfit = side_by_the_head(*_scene(0.19, 3, blocker=60), **KW)
    assert marker.tolist() == [3, -1, 1]
    assert misfit.tolist() == [False, True, False]


def test_a_shoulder_continuing_a_chain_named_beside_other_markers_keeps_its_name():
    """A 20_2 replay (from 50 s, seed 12): a left shoulder named L for seconds beside the
    walker's other markers, lost for a few frames, then seen alone (fragment 0, frames
    0-99, the same chain as fragment 2 on 100-399); a misfit at head height (a ghost,
    fragment 1) beside it for 30 frames reads it as N; N is held on 150-299 by fragment 3,
    so the whole chain cannot move. Without the chain's support the shoulder alone is
    renamed; with it (the rest of the chain seen with other markers) it keeps its name
    and the misfit stays a misfit."""
    lengths = np.array([100, 30, 300, 150])
    starts = np.array([0, 40, 100, 150])
    stops = starts + lengths
    lat = np.concatenate(
        [np.full(100, 0.05), np.full(30, 0.05 + 0.1), np.full(300, 0.05), np.full(150, 0.3)]
    )
    marker = np.array([1, -1, 1, 3])
    misfit = np.array([False, True, False, False])
    head_like = np.array([False, True, False, False])
    chain = np.array([0, 1, 0, 3])
    scene = (marker, misfit, head_like, lat, chain, TEMPLATE, starts, stops)
    out, _ = side_by_the_head(*scene, **KW)
    assert out.tolist() == [3, 0, 1, 3]
    support = np.array([0.0, 0.0, 300.0, 150.0])
    out, out_misfit = side_by_the_head(*scene, **KW, support=support, min_chain_support=12)
    assert out.tolist() == [1, -1, 1, 3]
    assert out_misfit.tolist() == [False, True, False, False]
    # The same fragment in a chain seen alone (no support apart from it) is renamed.
    out, _ = side_by_the_head(*scene, **KW, support=np.zeros(4), min_chain_support=12)
    assert out.tolist() == [3, 0, 1, 3]


def test_a_misfit_beside_a_named_head_says_nothing_of_the_shoulders():
    """A 20_2 replay (from 55 s, seed 14): at the trial's start a walker shows its head
    (named H) and its left shoulder (named L, fitting); a ghost at head height, seen with
    both for 16 frames, read the shoulder as N and renamed it, so the centre lay 0.3 m
    to one side. A body has one head: beside the named one, the misfit is no witness and
    nothing changes. With the named head seen before the misfit only, or without it,
    the misfit still renames the shoulder (and is named H)."""
    marker, misfit, head_like, lat, chain, template, starts, stops = _scene(-0.1, 1)
    for head_stop, expected in ((78, [1, -1, 0]), (40, [3, 0, 0])):
        # Fragment 2: a head named H on frames 0 to head_stop (the misfit: 40-69).
        scene = (
            np.append(marker, 0), np.append(misfit, False), np.append(head_like, True),
            np.concatenate((lat, np.full(head_stop, 0.05))), np.append(chain, 2), template,
            np.append(starts, 0), np.append(stops, head_stop),
        )  # fmt: skip
        out, out_misfit = side_by_the_head(*scene, **KW)
        assert out.tolist() == expected, head_stop
        assert out_misfit.tolist() == [False, expected[1] < 0, False], head_stop
    out, _ = side_by_the_head(*_scene(-0.1, 1), **KW)
    assert out.tolist() == [3, 0]
