"""Lone markers named wrongly, and the orientation off a badly fitted oval.

Both scenes are labeled oval trials (:func:`._scenes.make_ring_trial` on an
``OvalLane``) without loss, degraded by hand the way the real-data oval trial
(``raw20-oval-real``) is: long stretches where one participant is seen through a
single marker only, and an oval found with the wrong straights.
"""

import numpy as np
import pytest

from crowdmocap.data import MarkerSet
from crowdmocap.geometry.lane import OvalLane
from crowdmocap.reconstruction import EstimationOptions, estimate_trajectories_with_report
from crowdmocap.reconstruction.orientation import estimate_orientation, shoulder_corrected

from ._scenes import horizontal_error, make_ring_trial

H, L, R, N = range(4)
OVAL = OvalLane(2.3, 1.65)


@pytest.fixture(scope="module")
def oval():
    return make_ring_trial(np.random.default_rng(5), n_people=8, seconds=14, lane=OVAL)


def _with(trial, positions):
    ms = trial.full
    return MarkerSet(ms.frame_rate, ms.participants, ms.markers, positions)


def test_lone_left_shoulder_named_n_is_reread(oval):
    """For 1.5 s only a marker named N is seen that is the left shoulder."""
    pos = oval.full.positions.copy()
    frames = slice(500, 650)
    pos[frames, 0, N] = pos[frames, 0, L]
    pos[frames, 0, [H, L, R]] = np.nan
    off = EstimationOptions(outlier_tolerance=0.0)
    before, _ = estimate_trajectories_with_report(_with(oval, pos), OVAL, options=off)
    assert horizontal_error(oval.truth, before.positions)[frames, 0].mean() > 0.25  # a trap
    traj, report = estimate_trajectories_with_report(_with(oval, pos), OVAL)
    error = horizontal_error(oval.truth, traj.positions)
    assert error[frames, 0].max() < 0.03
    assert report.marker_check is not None
    # The first and last frames are dropped by the track check (a gap, bridged);
    # the rest are re-read.
    assert 100 <= report.marker_check["lone_relabeled_samples"] <= 150


def test_right_lone_markers_are_left_alone(oval):
    """Lone runs of every marker, rightly named: nothing is re-read."""
    pos = oval.full.positions.copy()
    for p, m in enumerate((H, L, R, N)):
        frames = slice(300 + 100 * p, 420 + 100 * p)
        keep = pos[frames, p, m].copy()
        pos[frames, p] = np.nan
        pos[frames, p, m] = keep
    traj, report = estimate_trajectories_with_report(_with(oval, pos), OVAL)
    assert report.marker_check is not None
    assert report.marker_check["lone_relabeled_samples"] == 0
    assert horizontal_error(oval.truth, traj.positions).max() < 0.04


def test_a_lone_run_at_the_trials_end_is_left_alone(oval):
    """In its last 2 s a walker steps 0.8 m across the lane, seen through its left
    shoulder alone (rightly named) for the last 200 frames. The level held from before
    the run says the marker is the right shoulder; with no trusted frame after the run
    (the trial ends) nothing is re-read (before: all 200 frames, 0.31 m off)."""
    pos = oval.full.positions.copy()
    truth = oval.truth.copy()
    n = pos.shape[0]
    step = np.zeros(n)
    step[n - 240 :] = np.linspace(0.0, 0.8, 240)

    def stepped(xyz):
        s, d = OVAL.to_lane(xyz[..., :2])
        out = xyz.copy()
        out[..., :2] = OVAL.from_lane(s, d + step)
        return out

    for m in range(4):
        pos[:, 0, m] = stepped(pos[:, 0, m])
    truth[:, 0] = stepped(truth[:, 0])
    pos[n - 200 :, 0, [H, R, N]] = np.nan
    traj, report = estimate_trajectories_with_report(_with(oval, pos), OVAL)
    assert report.marker_check is not None
    assert report.marker_check["lone_relabeled_samples"] == 0
    assert horizontal_error(truth, traj.positions)[n - 200 :, 0].max() < 0.05


def test_shoulders_correct_the_orientation_of_a_wrong_oval(oval):
    """An oval with 0.6 m too short straights turns the lane direction by up to
    20 degrees near the ends of the straights; the shoulders bring half of it back
    (the one-second averaging that removes the gait's yaw leaves a part of the turn
    at the ends of the straights)."""
    ms = oval.full
    truth = oval.truth
    wrong = OvalLane(1.7, 1.75)
    true_alpha = estimate_orientation(OVAL, truth)
    lane_alpha = estimate_orientation(wrong, truth)
    fixed = shoulder_corrected(lane_alpha, ms.positions, ms.markers, frame_rate=ms.frame_rate)

    def off(alpha):
        return np.degrees(np.abs(np.angle(np.exp(1j * (alpha - true_alpha)))))

    assert off(lane_alpha).max() > 10.0
    assert off(fixed).max() <= off(lane_alpha).max()
    # 4.6 degrees on average before, 2.1 after (the 1.5 degree deadband stays).
    assert off(fixed).mean() < 0.5 * off(lane_alpha).mean()
    # On the right lane the correction changes the direction by the gait's yaw at most.
    same = shoulder_corrected(true_alpha, ms.positions, ms.markers, frame_rate=ms.frame_rate)
    assert np.degrees(np.abs(same - true_alpha)).max() < 2.0


def test_shoulder_correction_needs_both_shoulders(oval):
    ms = oval.full
    alpha = estimate_orientation(OVAL, oval.truth)
    pos = ms.positions.copy()
    pos[:, :, R] = np.nan
    fixed = shoulder_corrected(alpha, pos, ms.markers, frame_rate=ms.frame_rate)
    np.testing.assert_array_equal(fixed, alpha)
    fixed = shoulder_corrected(alpha, ms.positions, ("H", "A", "B", "N"), frame_rate=100.0)
    np.testing.assert_array_equal(fixed, alpha)


def _two_runs(jump: float, gap: int, lengths: tuple[int, int] = (5, 34)) -> np.ndarray:
    """Implied centres of one walker: a lone L run, ``gap`` empty frames, another lone L
    run ``jump`` m further out across the lane (circle lane, radius 2 m)."""
    from crowdmocap.geometry.lane import CircleLane

    lane = CircleLane(2.0)
    n = 200
    centres = np.full((n, 1, 4, 3), np.nan)
    a0 = 10
    b0 = a0 + lengths[0] + gap
    s = 0.01 * np.arange(n)
    for (f0, length), d in (((a0, lengths[0]), jump), ((b0, lengths[1]), 0.0)):
        frames = np.arange(f0, f0 + length)
        centres[frames, 0, L, :2] = lane.from_lane(s[frames], np.full(length, d))
        centres[frames, 0, L, 2] = 1.0
    return centres


def test_the_shorter_of_two_lone_runs_jumping_across_the_lane_is_dropped():
    """A 5-frame lone run, 12 frames before a 34-frame one whose implied centre lies
    0.3 m across the lane from it: the short one is dropped. Nothing is dropped for a
    0.1 m step (sway), a gap over ``max_gap``, or two runs both over ``max_length``."""
    from crowdmocap.geometry.lane import CircleLane
    from crowdmocap.reconstruction.lone_runs import jumping_lone_runs

    lane = CircleLane(2.0)
    kw = {"max_gap": 30, "max_jump": 0.15, "max_length": 60}
    centres = _two_runs(0.3, 12)
    drop = jumping_lone_runs(centres, np.isfinite(centres[..., 0]), lane, **kw)
    assert np.flatnonzero(drop[:, 0, L]).tolist() == list(range(10, 15))
    assert drop.sum() == 5
    for centres in (_two_runs(0.1, 12), _two_runs(0.3, 31), _two_runs(0.3, 12, (61, 70))):
        visible = np.isfinite(centres[..., 0])
        assert not jumping_lone_runs(centres, visible, lane, **kw).any()
    # A marker seen between the two runs (a third run) breaks the pair up.
    centres = _two_runs(0.3, 12)
    centres[20, 0, H] = centres[27, 0, L] + [0, 0, 0.2]
    visible = np.isfinite(centres[..., 0])
    assert not jumping_lone_runs(centres, visible, lane, **kw)[:, 0, L].any()
