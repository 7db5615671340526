"""Real oval walking: why fragments were lost at the ends of the oval (raw20-oval-real).

Two causes, each with a scene that reproduces it:

- at a turn the distance along the lane between two markers of one walker grows past
  the paper's 0.13 m mean, so the complete-linkage check refused to merge two groups of
  one walker seen together; the walker's second group became a separate chain,
  overlapping the first, that no link or absorption could join;
- at the ends of the oval the inner shoulder marker is often the only one the cameras
  see, for seconds, while the walker drifts across the lane: its offset from a body
  centre estimated from other times looked like a misfit, and it was called a ghost.
"""

from __future__ import annotations

import numpy as np

from crowdmocap.data import STATUS_LABELED, Capture
from crowdmocap.geometry.lane import CircleLane, OvalLane
from crowdmocap.labeling import label_capture
from crowdmocap.labeling._tables import SampleTable
from crowdmocap.labeling.grouping import group_fragments
from crowdmocap.labeling.options import LabelingOptions

from ._scenes import bodies

LANE = CircleLane(2.0)


def test_groups_of_one_walker_merge_when_a_secondary_pair_is_far_along_the_lane():
    """Four rigid markers of one walker, two seen on frames 0-600, two on 300-900.

    P (s0) and Q (s0 + 0.06 m) form one group, S (s0 + 0.09 m) and R (s0 + 0.2 m) the
    other; Q-S is close (0.03 m) but P-R and Q-R are 0.2 m and 0.14 m apart along the
    lane, over the 0.13 m mean of a triggering pair, yet rigid and always within
    0.33 m: the four are one walker and make one group.
    """
    n_frames = 900
    s = 1.0 + 1.0 * np.arange(n_frames) / 120
    dense = np.full((n_frames, 4, 3), np.nan)
    spans = [(0, 600), (0, 600), (300, 900), (300, 900)]
    for k, (offset, (a, b)) in enumerate(zip((0.0, 0.06, 0.2, 0.09), spans, strict=True)):
        xy = LANE.from_lane(s[a:b] + offset, np.zeros(b - a))
        dense[a:b, k, :2] = xy
        dense[a:b, k, 2] = 1.4 + 0.01 * k  # one level (no body has markers 5-12 cm apart)
    cap = Capture.from_dense(dense, [f"*{k}" for k in range(4)], 120.0, units="m")
    table = SampleTable.build(cap, LANE)
    grouping = group_fragments(cap, table, eligible=np.ones(4, bool), options=LabelingOptions())
    assert grouping.n_groups == 1
    assert np.all(grouping.group == 0)


def test_lone_inner_shoulder_at_an_oval_end_is_kept_and_named():
    """Three walkers on an oval; walker 0 is seen only by its L marker for 4 s.

    Meanwhile it drifts across the lane from 0.2 m inside to 0.2 m outside. The lone
    marker must stay walker 0's L (it was called a ghost: its offset from a body centre
    estimated from the frames around the stretch exceeded the misfit limit).
    """
    rng = np.random.default_rng(3)
    lane = OvalLane(straight_length=1.65, radius=1.69)
    rate = 120.0
    n_frames = round(16 * rate)
    t = np.arange(n_frames) / rate
    n_people = 3
    s = 0.8 * t[:, None] + lane.length * np.arange(n_people)[None, :] / n_people
    d = np.zeros((n_frames, n_people))
    solo = (t >= 6.0) & (t < 10.0)
    d[:, 0] = np.interp(t, [0, 6, 10, 16], [-0.3, -0.3, 0.3, 0.3])
    pos = bodies(s, d, lane, 1.0, np.array([1.35, 1.42, 1.48]))
    pos += rng.normal(0, 0.002, pos.shape)
    for role in (0, 2, 3):  # only L (index 1) is seen
        pos[solo, 0, role] = np.nan
    pos[[719, 1200], 0, 1] = np.nan  # the lone stretch is one fragment of its own
    dense = pos.reshape(n_frames, n_people * 4, 3)
    cap = Capture.from_dense(dense, [f"*{k}" for k in range(dense.shape[1])], rate, units="m")
    result = label_capture(cap, lane, n_participants=n_people)
    c = result.capture
    lone = np.flatnonzero(
        (c.fragment_point == 1)
        & (c.fragment_start <= round(7 * rate))
        & (c.fragment_stop >= round(9 * rate))
    )
    assert lone.size == 1
    f = int(lone[0])
    assert result.status[f] == STATUS_LABELED
    assert result.marker[f] == 1  # L
    walker0 = result.participant[c.fragment_point == 0]  # its H marker
    assert result.participant[f] == np.bincount(walker0[walker0 >= 0]).argmax()


def _crowd(d_of: object, n_people: int, lane: OvalLane) -> tuple[Capture, SampleTable]:
    rng = np.random.default_rng(5)
    rate = 120.0
    t = np.arange(round(12 * rate)) / rate
    s = 0.9 * t[:, None] + lane.length * np.arange(n_people)[None, :] / n_people
    d = d_of(s, np.arange(n_people)[None, :])  # type: ignore[operator]
    pos = bodies(s, d, lane, 1.0, np.full(n_people, 1.4))
    pos += rng.normal(0, 0.002, pos.shape)
    dense = pos.reshape(t.size, n_people * 4, 3)
    cap = Capture.from_dense(dense, [f"*{k}" for k in range(dense.shape[1])], rate, units="m")
    return cap, SampleTable.build(cap, lane)


def test_lateral_profile_follows_the_common_path():
    """Eight walkers on one path that bulges 0.15 m outwards at one end of the oval.

    The profile (mean body centre across the lane by place) recovers the bulge; with
    walkers spread 0.3 m to either side of the centre line (a wide lane, no common
    path) it stays 0.
    """
    from crowdmocap.labeling.naming import _lateral_profile, _profile_bin

    lane = OvalLane(straight_length=1.65, radius=1.69)
    end = lane.length / 4

    def bulge(s: np.ndarray, k: np.ndarray) -> np.ndarray:
        return 0.15 * np.exp(-0.5 * (np.mod(s - end + 7, lane.length) - 7) ** 2) + 0 * k

    cap, table = _crowd(bulge, 8, lane)
    who = np.repeat(np.arange(8), 4)[cap.fragment_point]
    frags = [np.flatnonzero(who == p) for p in range(8)]
    profile = _lateral_profile(cap, table, frags, LabelingOptions())
    at = profile[_profile_bin(np.array([end, end + lane.length / 2]), lane.length, profile)]
    assert abs(at[0] - 0.15) < 0.03  # the bulge
    assert abs(at[1]) < 0.03  # the other end
    # Walkers alternately 0.3 m inside and outside: no common path.
    cap, table = _crowd(lambda s, k: 0.3 * (-1.0) ** k + 0 * s, 8, lane)
    profile = _lateral_profile(cap, table, frags, LabelingOptions())
    assert np.abs(profile).max() < 0.02


def test_named_profile_is_measured_where_no_one_shows_four_markers():
    """The bulge of the common path lies where H and R are never seen (an oval end).

    From frames showing all four markers the profile has no data there and is
    interpolated from the straights (no bulge); from the named markers of frames
    showing two or more (each moved by its role's lateral offset) it is measured.
    """
    from crowdmocap.labeling.naming import _lateral_profile, _profile_bin

    from ._scenes import SKELETON

    lane = OvalLane(straight_length=1.65, radius=1.69)
    end = lane.length / 4
    rng = np.random.default_rng(6)
    rate = 120.0
    t = np.arange(round(12 * rate)) / rate
    n_people = 8
    s = 0.9 * t[:, None] + lane.length * np.arange(n_people)[None, :] / n_people
    near = np.abs(np.mod(s - end + 7, lane.length) - 7)
    d = 0.15 * np.exp(-0.5 * near**2 / 0.5**2)
    pos = bodies(s, d, lane, 1.0, np.full(n_people, 1.4))
    pos += rng.normal(0, 0.002, pos.shape)
    hidden = near < 1.0  # H and R unseen within 1 m of the end
    pos[hidden, 0] = np.nan
    pos[hidden, 2] = np.nan
    dense = pos.reshape(t.size, n_people * 4, 3)
    cap = Capture.from_dense(dense, [f"*{k}" for k in range(dense.shape[1])], rate, units="m")
    table = SampleTable.build(cap, lane)
    point = cap.fragment_point
    frags = [np.flatnonzero(point // 4 == p) for p in range(n_people)]
    marker = point % 4
    template = np.zeros((n_people, 4, 3))
    template[:, :, 0] = SKELETON[:, 1]  # lateral offset to the left of the walking direction
    options = LabelingOptions()
    at_end = _profile_bin(np.array([end]), lane.length, np.zeros(int(lane.length // 0.25)))
    full = _lateral_profile(cap, table, frags, options)
    named = _lateral_profile(
        cap, table, frags, options, named=(marker, template, np.ones(n_people))
    )
    assert abs(full[at_end][0]) < 0.06  # interpolated from the straights
    assert abs(named[at_end][0] - 0.15) < 0.03  # measured
