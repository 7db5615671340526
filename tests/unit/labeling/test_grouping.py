"""Grouping fragments by participant: the paper's rules, made safe, indexed by time."""

from __future__ import annotations

import numpy as np

from crowdmocap.data import Capture
from crowdmocap.geometry.lane import CircleLane
from crowdmocap.labeling._tables import SampleTable
from crowdmocap.labeling.grouping import (
    FragmentPairs,
    find_fragment_pairs,
    group_fragments,
    measured_height_gap,
)
from crowdmocap.labeling.options import LabelingOptions

from ._scenes import make_scene, single_file

LANE = CircleLane(2.0)


def _capture(tracks: list[tuple[int, np.ndarray]], n_frames: int) -> Capture:
    """One point per (start, positions) track."""
    dense = np.full((n_frames, len(tracks), 3), np.nan)
    for k, (start, pos) in enumerate(tracks):
        dense[start : start + len(pos), k] = pos
    return Capture.from_dense(dense, [f"*{k}" for k in range(len(tracks))], 120.0, units="m")


def _walker(s0: float, n: int, *, lateral: float = 0.0, z: float = 1.4, speed: float = 1.0):
    s = s0 + speed * np.arange(n) / 120
    xy = LANE.from_lane(s, np.full(n, lateral))
    return np.column_stack((xy, np.full(n, z)))


def _static_marker(s: float, n: int, *, z: float = 1.4) -> np.ndarray:
    xy = LANE.from_lane(np.full(n, s), np.zeros(n))
    return np.column_stack((xy, np.full(n, z)))


def test_pair_statistics_are_exact():
    """Two markers 0.1 m apart along the lane, 0.1 m apart in height, on 240 frames."""
    a = _walker(1.0, 240, z=1.4)
    b = _walker(1.1, 240, z=1.5)
    cap = _capture([(0, a), (0, b)], 240)
    table = SampleTable.build(cap, LANE)
    pairs = find_fragment_pairs(cap, table, eligible=np.ones(2, bool), options=LabelingOptions())
    assert pairs.n_pairs == 1
    assert pairs.n_close[0] == pairs.n_overlap[0] == 80  # every 3rd frame of 240
    assert np.isclose(pairs.mean_ds[0], 0.1, atol=1e-9)
    assert pairs.std_distance[0] < 1e-6


def test_far_fragments_are_never_compared(rng):
    """Fragments never within the window on one frame give no pair (no all-pairs)."""
    s, d = single_file(20, 4.0, rng=rng)
    scene = make_scene(s, d, rng=rng, loss=0.3)
    cap = scene.capture
    table = SampleTable.build(cap, LANE)
    pairs = find_fragment_pairs(
        cap, table, eligible=np.ones(cap.n_fragments, bool), options=LabelingOptions()
    )
    all_pairs = cap.n_fragments * (cap.n_fragments - 1) // 2
    assert pairs.n_pairs < all_pairs / 10
    # Every pair found is close along the lane on at least one frame.
    assert np.all(pairs.n_close >= 1)


def test_group_never_holds_more_than_four_markers():
    """Five markers riding together (at one level): a group holds at most four at once."""
    tracks = [(0, _walker(1.0 + 0.02 * k, 360, z=1.4 + 0.01 * k)) for k in range(5)]
    cap = _capture(tracks, 360)
    table = SampleTable.build(cap, LANE)
    result = group_fragments(cap, table, eligible=np.ones(5, bool), options=LabelingOptions())
    sizes = np.bincount(result.group)
    assert sizes.max() <= 4
    assert sizes.sum() == 5
    assert result.refused.shape[0] >= 1
    assert result.merges.shape[0] == 5 - sizes.size
    assert np.all(result.merges[:, 2] < 0.2)


def test_reflection_beside_a_standing_walker_does_not_chain_its_markers():
    """A reflection sits beside a walker standing still; then the walker leaves.

    The reflection passes the pair rule with the marker seen only while standing, and
    that marker with the walker's other marker; a group needs every pair of members
    seen together to pass (complete linkage), so the reflection and the marker that
    walks away are never grouped.
    """
    n = 600
    reflection = _static_marker(3.0, n)
    standing = _static_marker(3.05, 200, z=1.42)
    leaving = np.concatenate((_static_marker(3.08, 200, z=1.38), _walker(3.08, 400, z=1.38)))
    cap = _capture([(0, reflection), (0, standing), (0, leaving)], n)
    table = SampleTable.build(cap, LANE)
    result = group_fragments(cap, table, eligible=np.ones(3, bool), options=LabelingOptions())
    assert result.group[0] != result.group[2]
    assert result.refused.shape[0] >= 1


def test_forbidden_pair_is_kept_apart():
    """A forbidden pair (user override) never shares a group."""
    a = _walker(1.0, 240)
    b = _walker(1.05, 240, z=1.6)
    cap = _capture([(0, a), (0, b)], 240)
    table = SampleTable.build(cap, LANE)
    free = group_fragments(cap, table, eligible=np.ones(2, bool), options=LabelingOptions())
    assert free.group[0] == free.group[1]
    kept = group_fragments(
        cap,
        table,
        eligible=np.ones(2, bool),
        options=LabelingOptions(),
        forbidden=frozenset({(0, 1)}),
    )
    assert kept.group[0] != kept.group[1]


def test_two_walkers_side_by_side_are_told_apart_by_their_heights():
    """Two walkers abreast, 0.33 m apart across the lane (as on an independent real
    oval where one passed the other), their shoulders 6 cm apart in height, seen as
    pieces of 0.4-0.5 s. The right shoulder of one and the left of the other are
    0.14 m apart at one place along the lane: they pass the paper's rule and the
    rigid check, and pieces of the two never show more than four markers at once.
    Markers of one body are at one level or a head's height apart, 6 cm is neither:
    with the height rule no group holds both walkers; without it, one does."""
    n = 360
    pieces = [(0, 60), (90, 150), (170, 240), (260, 320)]
    tracks, walker = [], []
    for w, (lateral, level) in enumerate(((0.17, 1.48), (-0.16, 1.54))):
        for k, dl in enumerate((0.095, -0.1)):
            pos = _walker(1.0, n, lateral=lateral + dl, z=level, speed=0.5)
            for a, b in pieces[k::2] if w == 0 else pieces[1 - k :: 2]:
                tracks.append((a, pos[a:b]))
                walker.append(w)
    cap = _capture(tracks, n)
    walker_of = np.array(walker)
    table = SampleTable.build(cap, LANE)
    eligible = np.ones(cap.n_fragments, bool)

    def mixed(options: LabelingOptions) -> int:
        group = group_fragments(cap, table, eligible=eligible, options=options).group
        return sum(np.unique(walker_of[group == g]).size > 1 for g in np.unique(group))

    assert mixed(LabelingOptions()) == 0
    assert mixed(LabelingOptions(group_height_gap_m=(0.0, 0.0))) >= 1


def test_walkers_abreast_in_a_jam_are_not_grouped_through_a_head():
    """Two walkers creep abreast in a jam (0.1 m/s), their heads 0.3 m apart across
    the lane and 0.05 m along it, as in real oval walking. The head of one and the
    left shoulder of the other pass the paper's rule (0.05 m along the lane), are
    rigid and a head's height apart, but are 0.55 m apart in 3-D: a head is never that
    far from a shoulder of its own body (at most about 0.43 m on three generators'
    trials). Each walker's head and shoulder are grouped; the two walkers are not,
    while with the head span free all four fragments make one group."""
    n = 360
    slow = {"speed": 0.1}
    head_a = _walker(1.0, n, lateral=0.0, z=1.65, **slow)
    shoulder_a = _walker(1.0, n, lateral=0.2, z=1.42, **slow)
    head_b = _walker(1.05, 200, lateral=-0.3, z=1.64, **slow)
    shoulder_b = _walker(1.05, 200, lateral=-0.13, z=1.41, **slow)
    cap = _capture([(0, head_a), (0, shoulder_a), (120, head_b), (120, shoulder_b)], n)
    assert 0.54 < np.linalg.norm(head_b[0] - shoulder_a[120]) < 0.56
    table = SampleTable.build(cap, LANE)
    eligible = np.ones(4, bool)
    group = group_fragments(cap, table, eligible=eligible, options=LabelingOptions()).group
    assert group[0] == group[1]
    assert group[2] == group[3]
    assert group[0] != group[2]
    free = LabelingOptions(group_head_span_m=10.0)
    assert np.unique(group_fragments(cap, table, eligible=eligible, options=free).group).size == 1


def _pairs_at_heights(dz: list[float], *, std: float = 0.001, overlap: int = 80):
    """Sure pairs of fragments ``2k``, ``2k + 1`` whose mean heights differ by ``dz[k]``."""
    n = len(dz)
    height = np.zeros(2 * n)
    height[1::2] = dz
    ones = np.ones(n, np.int64)
    pairs = FragmentPairs(
        first=np.arange(0, 2 * n, 2),
        second=np.arange(1, 2 * n, 2),
        n_close=overlap * ones,
        n_overlap=overlap * ones,
        mean_ds=np.full(n, 0.05),
        mean_distance=np.full(n, 0.3),
        std_distance=np.full(n, std),
    )
    return pairs, height, np.ones(2 * n, bool)


def test_height_gap_follows_the_trials_shoulder_levels(rng):
    """Pairs sure to be one body at three levels: L-R (0-1 cm apart), N 5-6 cm above
    them, the head 0.2-0.25 m above. The gap starts 1.5 cm above the N level, stays
    the option's where the shoulders are level, ignores a few pairs in between (two
    walkers abreast), pairs that are not rigid, and too few pairs; off, the option's.
    A head level under the option's high edge lowers it to 1.5 cm below that level."""
    shoulders = rng.uniform(0.0, 0.01, 60).tolist()
    n_level = rng.uniform(0.05, 0.06, 60).tolist()
    head = rng.uniform(0.2, 0.25, 60).tolist()
    options = LabelingOptions()
    pairs, height, eligible = _pairs_at_heights(shoulders + n_level + head)
    low, high = measured_height_gap(pairs, height, eligible, options)
    assert np.isclose(low, max(n_level) + 0.015)
    assert high == 0.12
    level = _pairs_at_heights(shoulders + head + [0.09, 0.14])
    assert measured_height_gap(*level, options) == (0.05, 0.12)
    loose = _pairs_at_heights(shoulders + n_level + head, std=0.03)
    assert measured_height_gap(*loose, options) == (0.05, 0.12)
    few = _pairs_at_heights(shoulders[:5] + n_level[:5] + head[:5])
    assert measured_height_gap(*few, options) == (0.05, 0.12)
    off = LabelingOptions(group_height_gap_from_trial=False)
    assert measured_height_gap(pairs, height, eligible, off) == (0.05, 0.12)
    raised = measured_height_gap(*_pairs_at_heights(shoulders + [0.095] * 60 + head), options)
    assert np.allclose(raised, (0.1, 0.12))
    # A head marker low on the head, 9-11 cm above the shoulders: the high edge drops.
    low_head = rng.uniform(0.09, 0.11, 60).tolist()
    dropped = measured_height_gap(*_pairs_at_heights(shoulders + low_head), options)
    assert np.allclose(dropped, (0.05, min(low_head) - 0.015))
    # N 5-6 cm up and the head 14 cm up: both edges move.
    both = measured_height_gap(*_pairs_at_heights(shoulders + n_level + [0.14] * 60), options)
    assert np.allclose(both, (max(n_level) + 0.015, 0.12))
    both = measured_height_gap(*_pairs_at_heights(shoulders + n_level + [0.125] * 60), options)
    assert np.allclose(both, (max(n_level) + 0.015, 0.11))
