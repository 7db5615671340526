"""Adversarial scenes for the whole labeling pipeline (``label_capture``)."""

from __future__ import annotations

import numpy as np
import pytest

from crowdmocap.data import STATUS_GHOST, STATUS_LABELED, Capture
from crowdmocap.errors import ConfigError
from crowdmocap.geometry.lane import CircleLane, Lane
from crowdmocap.labeling import LabelingOptions, label_capture

from ._metrics import score_scene
from ._scenes import SKELETON, Scene, ghost_fragments, make_scene, single_file


def _oval_lane() -> Lane | None:
    try:
        from crowdmocap.geometry import OvalLane  # type: ignore[attr-defined]
    except ImportError:
        return None
    for kwargs in (
        {"straight_length": 2.3, "radius": 1.65},
        {"straight_length_m": 2.3, "end_radius_m": 1.65},
    ):
        try:
            return OvalLane(**kwargs)
        except TypeError:
            continue
    return None


@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_single_file_both_directions(rng, direction):
    """Walking counter-clockwise and clockwise: L must stay on the walker's left.

    12 walkers, 20 % loss in short fragments, 30 short ghosts. Names are checked
    strictly (no N/R swap forgiven).
    """
    lane = CircleLane(2.0)
    s, d = single_file(12, 12.0, rng=rng, direction=direction)
    ghosts, starts = ghost_fragments(30, s.shape[0], lane, rng)
    scene = make_scene(
        s, d, rng=rng, direction=direction, loss=0.2, ghosts=ghosts, ghost_starts=starts
    )
    result = label_capture(scene.capture, lane, n_participants=12)
    scores = score_scene(scene, result)
    assert scores.right_participant >= 0.999
    assert scores.right_name_strict >= 0.99
    assert scores.ghosts_taken <= 0.05
    assert result.info["direction"] == [direction] * 12


def test_count_estimated_exactly(rng):
    """Without the participant count, it is estimated from the linked tracks."""
    lane = CircleLane(2.0)
    s, d = single_file(14, 15.0, rng=rng)
    scene = make_scene(s, d, rng=rng, loss=0.25)
    result = label_capture(scene.capture, lane)
    assert len(result.participants) == 14
    info = result.info["participants"]
    assert info["estimated"] is True
    assert info["n_participants"] == 14
    assert score_scene(scene, result).right_participant >= 0.99


def test_participant_gone_for_five_seconds(rng):
    """A walker vanishes completely for 5 s (and another for 2.5 s) in a dense crowd.

    Both must be linked across their gap: the crowd's flow carries the prediction.
    """
    lane = CircleLane(2.0)
    s, d = single_file(20, 20.0, rng=rng)
    hidden = np.zeros(s.shape, dtype=bool)
    hidden[600:1200, 4] = True  # 5 s
    hidden[900:1200, 11] = True  # 2.5 s
    scene = make_scene(s, d, rng=rng, loss=0.2, hidden=hidden)
    for count in (20, None):
        result = label_capture(scene.capture, lane, n_participants=count)
        assert len(result.participants) == 20
        assert score_scene(scene, result).right_participant >= 0.999


def test_overtaking_in_a_wide_lane(rng):
    """Two walkers pass each other side by side (a wide lane lets one overtake).

    While they pass, their markers share the same position along the lane; only the
    lateral offset and the rigid co-motion of each body tell them apart.
    """
    lane = CircleLane(2.0)
    n_frames = 120 * 10
    t = np.arange(n_frames) / 120
    s = np.column_stack((0.3 + 1.2 * t, 2.0 + 0.9 * t, 6.0 + 1.0 * t))
    d = np.column_stack((np.full(n_frames, -0.3), np.full(n_frames, 0.3), np.zeros(n_frames)))
    scene = make_scene(s, d, rng=rng, loss=0.25, tau_s=0.2)
    result = label_capture(scene.capture, lane, n_participants=3)
    scores = score_scene(scene, result)
    assert scores.right_participant >= 0.995
    assert scores.right_name >= 0.99


def test_a_band_wide_enough_to_overtake_turns_the_single_file_order_off(rng):
    """Walkers spread 0.9 m across a wide lane, the fast ones passing the slow: the
    order along the lane says nothing there, so neither its link penalties nor its
    claims are used (``single_file`` False); a single file keeps them."""
    lane = CircleLane(2.0)
    n_frames = 120 * 10
    t = np.arange(n_frames) / 120
    s = np.column_stack((0.3 + 1.2 * t, 1.0 + 0.8 * t, 4.0 + 1.1 * t, 6.0 + 0.8 * t))
    d = np.tile([-0.45, 0.45, 0.0, -0.45], (n_frames, 1))
    scene = make_scene(s, d, rng=rng, loss=0.2, tau_s=0.2)
    result = label_capture(scene.capture, lane, n_participants=4)
    assert result.info["walked_band_m"] > 0.85  # centres 0.9 m apart, bodies wider
    assert result.info["single_file"] is False
    assert score_scene(scene, result).right_participant >= 0.995
    s, d = single_file(12, 8.0, rng=rng)
    narrow = label_capture(make_scene(s, d, rng=rng).capture, lane, n_participants=12)
    assert narrow.info["walked_band_m"] < 0.5
    assert narrow.info["single_file"] is True
    with pytest.raises(ConfigError, match="single_file_max_band_m"):
        LabelingOptions(single_file_max_band_m=0.0)


def test_an_inner_shoulder_marker_above_the_others_is_grouped_with_its_body(rng):
    """A marker set whose N sits 6 cm above L and R (a marker nearer the neck), the
    head 16 cm above N: 12 walkers, 20 % loss. The fixed gap (no two markers of one
    body 5-12 cm apart in height) keeps N from its own shoulders and mixes walkers up;
    the gap measured on the trial's bodies (from 7.5 cm) labels every sample right."""
    lane = CircleLane(2.0)
    s, d = single_file(12, 12.0, rng=rng)
    skeleton = SKELETON.copy()
    skeleton[3, 2] = 0.06
    scene = make_scene(s, d, rng=rng, loss=0.2, skeleton=skeleton)
    result = label_capture(scene.capture, lane, n_participants=12)
    low, high = result.info["height_gap_m"]
    assert 0.07 < low < 0.085
    assert high == 0.12
    scores = score_scene(scene, result)
    assert scores.right_participant >= 0.999
    assert scores.right_name >= 0.99
    fixed = LabelingOptions(group_height_gap_from_trial=False)
    before = label_capture(scene.capture, lane, n_participants=12, options=fixed)
    assert before.info["height_gap_m"] == [0.05, 0.12]
    assert score_scene(scene, before).right_participant < 0.95


def _with_second_points(scene: Scene, n: int, rng, offsets: tuple[float, float]) -> Scene:
    """``n`` ghosts that move with a random marker, ``offsets`` metres from it (a
    second point the cameras make of one marker), for 0.05-0.4 s of its fragment."""
    cap = scene.capture
    dense = cap.dense()
    real = np.flatnonzero((scene.point_participant[cap.fragment_point] >= 0)
                          & (cap.fragment_length >= 30))  # fmt: skip
    extra = np.full((cap.n_frames, n, 3), np.nan)
    for k, f in enumerate(rng.choice(real, n)):
        a = int(cap.fragment_start[f]) + int(rng.integers(0, cap.fragment_length[f] - 6))
        b = min(a + int(rng.integers(6, 48)), int(cap.fragment_stop[f]))
        step = rng.normal(size=3)
        step *= rng.uniform(*offsets) / np.linalg.norm(step)
        extra[a:b, k] = dense[a:b, cap.fragment_point[f]] + step
    both = np.concatenate((dense, extra), axis=1)
    labels = [f"*{k}" for k in range(both.shape[1])]
    ghost = -np.ones(n, np.int64)
    return Scene(
        Capture.from_dense(both, labels, cap.frame_rate, units="m"),
        scene.lane,
        np.concatenate((scene.point_participant, ghost)),
        np.concatenate((scene.point_marker, ghost)),
        scene.centres,
    )


@pytest.mark.parametrize("offsets", [(0.01, 0.04), (0.04, 0.1)])
def test_ghosts_moving_with_a_marker_are_not_given_a_free_role(rng, offsets, monkeypatch):
    """120 short ghosts each moving with one of 12 walkers' markers, 1-4 cm or
    4-10 cm from it, 25 % loss. Seen with the marker, such a ghost fits the marker's
    role, which is held: the naming's final pass gave it a free role on the body's
    other side (an L 3 cm from R). A point within 3.5 cm of another of the participant's
    is kept out of the naming, one closer to a named marker than half the R-N distance
    is a second point on it, and a weak name whose distance to a well-supported marker
    misfits their roles is a ghost beside it (ghost samples taken when written: 21 %
    without the rules either way, 0 % and 9 % with them)."""
    from crowdmocap.labeling import naming

    lane = CircleLane(2.0)
    s, d = single_file(12, 20.0, rng=rng, speed=0.6)
    scene = _with_second_points(make_scene(s, d, rng=rng, loss=0.25), 120, rng, offsets)
    result = label_capture(scene.capture, lane, n_participants=12)
    scores = score_scene(scene, result)
    assert scores.right_participant >= 0.999
    assert scores.right_name >= 0.99
    none = lambda cap, frags, *args, **kwargs: np.zeros(frags.size, bool)  # noqa: E731
    monkeypatch.setattr(naming, "duplicate_points", none)
    monkeypatch.setattr(naming, "misfits_beside_markers", none)
    monkeypatch.setattr(naming, "SECOND_POINT_M", 0.0)
    before = score_scene(scene, label_capture(scene.capture, lane, n_participants=12))
    assert before.ghosts_taken > 0.1
    assert scores.ghosts_taken < (0.02 if offsets[1] <= 0.04 else 0.5 * before.ghosts_taken)


def test_static_reflection_where_a_participant_stands_in_a_jam(rng):
    """A reflection sits at shoulder height exactly where a walker stands during a jam.

    The crowd stops for 4 s; the reflection appears with the jam and lasts 6 s more.
    It must become a ghost, and the walker standing there must keep its markers.
    """
    lane = CircleLane(2.0)
    n_frames = 120 * 16
    t = np.arange(n_frames) / 120
    n = 10
    # Walk, stop between 4 s and 8 s, walk again.
    speed = np.where((t > 4) & (t < 8), 0.0, 0.8)
    base = np.cumsum(speed) / 120
    s = np.arange(n)[None, :] * lane.length / n + base[:, None]
    d = np.zeros_like(s)
    k = 3
    stand = 120 * 6
    xy = lane.from_lane(np.array([s[stand, k]]), np.array([0.0]))[0]
    length = 120 * 10
    reflection = np.column_stack(
        (np.full(length, xy[0]), np.full(length, xy[1]), np.full(length, 1.42))
    )
    scene = make_scene(
        s, d, rng=rng, loss=0.15, ghosts=[reflection], ghost_starts=[int(4.2 * 120)]
    )
    result = label_capture(scene.capture, lane, n_participants=n)
    scores = score_scene(scene, result)
    ghost_point = scene.capture.n_points - 1
    of_ghost = result.capture.fragment_point == ghost_point
    assert np.all(result.status[of_ghost] != STATUS_LABELED)
    assert scores.right_participant >= 0.999
    assert scores.ghosts_taken == 0.0


def test_long_reflection_in_a_moving_crowd_is_a_ghost(rng):
    """A static marker at shoulder height inside the lane lasts the whole trial.

    Every walker passes through it; it moves with no one, so it is a ghost (and is
    reported as a reflection), and it must not break anyone's track.
    """
    lane = CircleLane(2.0)
    s, d = single_file(8, 12.0, rng=rng)
    xy = lane.from_lane(np.array([1.0]), np.array([0.05]))[0]
    n_frames = s.shape[0]
    reflection = np.column_stack(
        (np.full(n_frames, xy[0]), np.full(n_frames, xy[1]), np.full(n_frames, 1.45))
    )
    scene = make_scene(s, d, rng=rng, loss=0.1, ghosts=[reflection], ghost_starts=[0])
    result = label_capture(scene.capture, lane, n_participants=8)
    scores = score_scene(scene, result)
    assert scores.ghosts_taken == 0.0
    assert scores.right_participant >= 0.999
    assert any(dec.kind == "ghost" for dec in result.decisions)


def test_ghost_crossing_a_participant(rng):
    """A ghost crosses the lane at shoulder height right through a walker.

    For a few frames it is where the walker's markers are; it does not move with them.
    """
    lane = CircleLane(2.0)
    s, d = single_file(6, 8.0, rng=rng, speed=0.8)
    t0, length = 360, 90
    k = 2
    s_cross = np.full(length, s[t0 + length // 2, k])
    d_cross = np.linspace(-0.6, 0.6, length)
    xy = lane.from_lane(s_cross, d_cross)
    ghost = np.column_stack((xy, np.full(length, 1.45)))
    scene = make_scene(s, d, rng=rng, loss=0.1, ghosts=[ghost], ghost_starts=[t0])
    result = label_capture(scene.capture, lane, n_participants=6)
    scores = score_scene(scene, result)
    assert scores.ghosts_taken == 0.0
    assert scores.right_participant >= 0.999


def test_duration_rule_drops_every_short_fragment(rng):
    """The paper's ghost rule: every fragment under 1 s is a ghost, the rest labeled."""
    lane = CircleLane(2.0)
    s, d = single_file(6, 10.0, rng=rng)
    scene = make_scene(s, d, rng=rng, loss=0.1, tau_s=0.5)
    options = LabelingOptions(ghost_rule="duration")
    result = label_capture(scene.capture, lane, n_participants=6, options=options)
    short = result.capture.fragment_length < 120
    assert np.all(result.status[short] == STATUS_GHOST)
    assert np.all(result.status[~short] == STATUS_LABELED)


def test_oval_lane(rng):
    """Walkers on an oval lane: straights and ends, names relative to the lane's normal."""
    lane = _oval_lane()
    if lane is None:
        pytest.skip("crowdmocap.geometry.OvalLane is not available yet")
    s, d = single_file(14, 12.0, rng=rng, lane=lane, direction=-1.0)
    scene = make_scene(s, d, rng=rng, lane=lane, direction=-1.0, loss=0.2)
    result = label_capture(scene.capture, lane, n_participants=14)
    scores = score_scene(scene, result)
    assert scores.right_participant >= 0.999
    assert scores.right_name_strict >= 0.99


def test_fragment_jumping_between_markers_is_split(rng):
    """A point continues on another marker without a gap: it is split where it jumps."""
    lane = CircleLane(2.0)
    s, d = single_file(4, 6.0, rng=rng)
    scene = make_scene(s, d, rng=rng, loss=0.0)
    dense = scene.capture.dense()
    # Point 0 (participant 0, H) continues on participant 0's L from frame 300 on.
    dense[300:, 0] = dense[300:, 1]
    dense[300:, 1] = np.nan
    capture = type(scene.capture).from_dense(dense, scene.capture.labels, 120.0, units="m")
    result = label_capture(capture, lane, n_participants=4)
    assert result.capture.n_fragments == capture.n_fragments + 1
    assert result.info["n_split"] == 1
    pieces = np.flatnonzero(result.capture.fragment_point == 0)
    assert pieces.size == 2
    assert np.all(result.status[pieces] == STATUS_LABELED)
    assert result.participant[pieces[0]] == result.participant[pieces[1]]
    assert [result.markers[m] for m in result.marker[pieces]] == ["H", "L"]
    result.marker_set()  # no two fragments hold one marker at one frame


def test_no_marker_held_twice(rng):
    """Exact invariant: no participant marker is held by two fragments on one frame."""
    lane = CircleLane(2.0)
    s, d = single_file(16, 8.0, rng=rng)
    ghosts, starts = ghost_fragments(60, s.shape[0], lane, rng)
    scene = make_scene(s, d, rng=rng, loss=0.3, ghosts=ghosts, ghost_starts=starts)
    result = label_capture(scene.capture, lane)
    markers = result.marker_set()
    assert markers.n_participants == len(result.participants)


@pytest.mark.slow
def test_dense_trial(rng):
    """28 walkers, 60 s at 120 Hz, 32 % loss (~550k samples, ~7k fragments).

    Checks accuracy at full scale (speed is measured by ``make bench``).
    """
    lane = CircleLane(2.0)
    s, d = single_file(28, 60.0, rng=rng)
    ghosts, starts = ghost_fragments(50, s.shape[0], lane, rng)
    scene = make_scene(s, d, rng=rng, loss=0.32, ghosts=ghosts, ghost_starts=starts)
    result = label_capture(scene.capture, lane, n_participants=28)
    scores = score_scene(scene, result)
    assert scores.right_participant >= 0.995
    assert scores.right_name >= 0.99


def test_empty_and_ghost_only_captures():
    """No fragment, or a single short ghost: no participant found, nothing labeled."""
    from crowdmocap.data import Capture

    lane = CircleLane(2.0)
    empty = Capture(
        120.0,
        100,
        ("*0",),
        np.zeros(0, np.int64),
        np.zeros(0, np.int64),
        np.zeros(1, np.int64),
        np.zeros((0, 3)),
    )
    assert label_capture(empty, lane).participants == ()
    dense = np.full((100, 1, 3), np.nan)
    dense[10:20, 0] = [2.0, 0.0, 1.4]
    lone = Capture.from_dense(dense, ["*0"], 120.0, units="m")
    result = label_capture(lone, lane, n_participants=2)
    assert result.participants == ("P01", "P02")
    assert result.status.tolist() == [STATUS_GHOST]
    assert any(d.kind == "count" for d in result.decisions)


def test_a_hidden_walkers_marker_is_placed_by_the_order_along_the_lane(rng):
    """A walker hidden for the trial's first 1.5 s is seen once, 0.3-0.45 s in, by a shoulder.

    Eight walkers, no other loss. The hidden one starts 0.45 m further back and
    catches up by the time it shows, so its centre guessed back along the crowd's flow
    lies some 0.35 m ahead of that shoulder: the assignment leaves it to nobody. It
    lies between the two walkers around the hidden one, clear of both, and travels
    with them: the order along the lane gives it to the hidden walker (and with the
    rule off it is a ghost).
    """
    lane = CircleLane(2.0)
    s, d = single_file(8, 10.0, rng=rng)
    t = np.arange(s.shape[0]) / 120.0
    s[:, 3] -= 0.45 * np.clip(1 - t / 1.5, 0, None)
    hidden = np.zeros(s.shape, dtype=bool)
    hidden[t < 1.5, 3] = True
    shown = np.flatnonzero((t >= 0.3) & (t < 0.45))
    tangent = lane.tangent(s[shown, 3])
    left = np.stack((-tangent[:, 1], tangent[:, 0]), axis=1)
    piece = np.column_stack(
        (lane.from_lane(s[shown, 3], d[shown, 3]) + 0.19 * left, np.full(shown.size, 1.42))
    )
    scene = make_scene(s, d, rng=rng, loss=0.0, hidden=hidden, ghosts=[piece],
                       ghost_starts=[int(shown[0])])  # fmt: skip
    # Listed for review, with how far the guessed centre was (some 0.35 m).
    _assert_last_point_is_walkers_l(
        scene.capture, scene.point_participant, lane, "given by the order", (0.25, 0.45),
        LabelingOptions(order_claims=False),
    )  # fmt: skip


def test_a_stopped_walkers_resuming_shoulder_is_claimed_by_continuity(rng):
    """A walker is hidden for the trial's last 0.95 s but for its left shoulder, which is
    lost 3 frames as the walker slows from 0.9 to 0.1 m/s (the crowd walks on).

    The walker's centre, guessed along the crowd's flow, runs ahead of the resumed
    shoulder, so the assignment leaves it to nobody, and the order along the lane
    does not place a point that stays while its neighbours walk on. It resumes where
    the walker's L was heading, though: it is the walker's L (listed for review),
    and with the rule off a ghost.
    """
    lane = CircleLane(2.0)
    s, d = single_file(8, 10.0, rng=rng)
    t = np.arange(s.shape[0]) / 120.0
    stop = int(np.flatnonzero(t >= 9.05)[0])
    s[stop:, 3] = s[stop - 1, 3] + 0.1 * (t[stop:] - t[stop - 1])
    hidden = np.zeros(s.shape, dtype=bool)
    hidden[stop:, 3] = True
    scene = make_scene(s, d, rng=rng, loss=0.0, hidden=hidden)
    dense = scene.capture.dense()
    own_l = int(np.flatnonzero((scene.point_participant == 3) & (scene.point_marker == 1))[0])
    piece = np.full((s.shape[0], 1, 3), np.nan)

    def frame_at(k: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        tangent = lane.tangent(s[k, 3])
        return (
            lane.from_lane(s[k, 3], d[k, 3]),
            tangent,
            np.stack((-tangent[:, 1], tangent[:, 0]), axis=1),
        )

    centre, tangent, left = frame_at(np.array([stop - 1]))
    offset = dense[stop - 1, own_l, :2] - centre[0]
    forward, lateral = float(offset @ tangent[0]), float(offset @ left[0])
    centre, tangent, left = frame_at(np.arange(stop + 3, s.shape[0]))
    piece[stop + 3 :, 0, :2] = centre + forward * tangent + lateral * left
    piece[stop + 3 :, 0, 2] = dense[stop - 1, own_l, 2]
    dense = np.concatenate((dense, piece), axis=1)
    cap = Capture.from_dense(dense, [f"*{k}" for k in range(dense.shape[1])], 120.0, units="m")
    _assert_last_point_is_walkers_l(
        cap, np.append(scene.point_participant, -1), lane, "resumes a marker", (-1e-9, 0.05),
        LabelingOptions(continuation_claims=False),
    )  # fmt: skip


def _assert_last_point_is_walkers_l(
    cap: Capture,
    point_participant: np.ndarray,
    lane: Lane,
    detail: str,
    cost_range: tuple[float, float],
    rule_off: LabelingOptions,
) -> None:
    """In a scene of eight walkers, the capture's last point (one fragment) is labeled
    walker 3's L, listed for review as an ``assign`` decision whose detail holds
    ``detail`` and whose cost lies in ``cost_range``; with ``rule_off`` it is a ghost.
    ``point_participant`` gives every point's true walker (-1 for the last)."""
    piece_fragment = int(np.flatnonzero(cap.fragment_point == cap.n_points - 1)[0])
    own = np.flatnonzero(point_participant[cap.fragment_point] == 3)
    result = label_capture(cap, lane, n_participants=8)
    walker = result.participant[own]
    assert np.unique(walker).size == 1
    assert result.participant[piece_fragment] == walker[0]
    assert result.status[piece_fragment] == STATUS_LABELED
    assert result.marker[piece_fragment] == 1  # L
    (review,) = [d for d in result.decisions if detail in d.detail]
    assert review.kind == "assign"
    assert review.fragments == (piece_fragment,)
    assert cost_range[0] < review.cost < cost_range[1]
    off = label_capture(cap, lane, n_participants=8, options=rule_off)
    assert off.participant[piece_fragment] == -1
    assert off.status[piece_fragment] == STATUS_GHOST
