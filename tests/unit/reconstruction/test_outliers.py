"""Wrongly labeled markers: swapped names, samples of a neighbour (:mod:`.outliers`).

Every scene is a labeled ring trial without loss where a stretch of one
participant's markers is hidden and the remaining ones are given wrong labels, the
way an automatic labeling errs; the truth is the mean of the four true markers.
"""

import numpy as np
import pytest

from crowdmocap.data import MarkerSet
from crowdmocap.reconstruction import (
    EstimationOptions,
    estimate_trajectories,
    estimate_trajectories_with_report,
)
from crowdmocap.reconstruction.orientation import rotate_z
from crowdmocap.reconstruction.outliers import check_runs, check_track

from ._scenes import horizontal_error, make_ring_trial

H, L, R, N = range(4)
OFF = EstimationOptions(outlier_tolerance=0.0)


@pytest.fixture(scope="module")
def ring():
    return make_ring_trial(np.random.default_rng(3), n_people=6, seconds=12)


def _with(ring, positions):
    ms = ring.full
    return MarkerSet(ms.frame_rate, ms.participants, ms.markers, positions)


def _errors(ring, positions, frames, options=None):
    traj = estimate_trajectories(_with(ring, positions), ring.lane, options=options)
    error = horizontal_error(ring.truth, traj.positions)
    return error[frames].max(), error.max()


def test_right_shoulder_named_left_is_reread(ring):
    """Only H and a marker named L that is the right shoulder, for 1.2 s."""
    pos = ring.full.positions.copy()
    frames = slice(300, 420)
    pos[frames, 0, L] = pos[frames, 0, R]
    pos[frames, 0, R] = np.nan
    pos[frames, 0, N] = np.nan
    inside, worst = _errors(ring, pos, frames)
    assert inside < 0.02
    assert worst < 0.02
    assert _errors(ring, pos, frames, OFF)[0] > 0.2  # the scene is a real trap
    _, report = estimate_trajectories_with_report(_with(ring, pos), ring.lane)
    assert report.marker_check is not None
    assert report.marker_check["relabeled_samples"] == 120
    assert report.marker_check["dropped_samples"] == 0


def test_n_and_r_swapped_is_reread(ring):
    """H seen with a marker named R that is N (and N hidden), for 1.5 s."""
    pos = ring.full.positions.copy()
    frames = slice(500, 650)
    pos[frames, 2, R] = pos[frames, 2, N]
    pos[frames, 2, N] = np.nan
    pos[frames, 2, L] = np.nan
    inside, _ = _errors(ring, pos, frames)
    assert inside < 0.02
    assert _errors(ring, pos, frames, OFF)[0] > 0.025


def test_lone_samples_of_the_neighbour_are_dropped(ring):
    """For 8 frames the only marker of participant 0 is the neighbour's L."""
    pos = ring.full.positions.copy()
    frames = slice(700, 708)
    pos[frames, 0] = np.nan
    pos[frames, 0, L] = ring.full.positions[frames, 1, L]
    inside, worst = _errors(ring, pos, frames)
    assert inside < 0.02
    assert worst < 0.02
    assert _errors(ring, pos, frames, OFF)[0] > 0.5


def test_neighbour_seen_with_own_markers_is_dropped(ring):
    """A neighbour's head named H for 0.5 s while L, R and N are seen."""
    pos = ring.full.positions.copy()
    frames = slice(900, 950)
    pos[frames, 3, H] = ring.full.positions[frames, 4, H]
    inside, _ = _errors(ring, pos, frames)
    assert inside < 0.01
    assert _errors(ring, pos, frames, OFF)[0] > 0.2


def test_clean_trial_is_left_alone():
    """Right labels (80 % Markov loss, gait): nothing is re-read or dropped."""
    trial = make_ring_trial(np.random.default_rng(11), n_people=4, seconds=30, a=0.8, tau=2.0)
    with_check, report = estimate_trajectories_with_report(trial.markers, trial.lane)
    without, report_off = estimate_trajectories_with_report(trial.markers, trial.lane, options=OFF)
    np.testing.assert_array_equal(with_check.positions, without.positions)
    np.testing.assert_array_equal(with_check.source, without.source)
    assert report.marker_check == {
        "relabeled_samples": 0,
        "dropped_samples": 0,
        "far_from_track_samples": 0,
        "lone_relabeled_samples": 0,
        "lone_jump_samples": 0,
        "lone_island_frames": 0,
    }
    assert report_off.marker_check is None
    assert report.to_dict()["marker_check"] == report.marker_check


def _body(n=1000):
    """A body walking along x at 1 m/s (100 Hz), orientation 0, exact skeleton."""
    offsets = np.array(
        [[0.0, 0.0, 0.2], [0.0, 0.2, -0.05], [0.0, -0.2, -0.05], [0.03, -0.13, -0.1]]
    )
    centre = np.stack((np.arange(n) / 100.0, np.zeros(n), np.full(n, 1.5)), axis=-1)
    alpha = np.zeros(n)
    positions = centre[:, None] + rotate_z(alpha[:, None], offsets[None])
    return centre, alpha, offsets, positions


def _check(positions, alpha, offsets):
    own = positions - rotate_z(alpha[:, None], offsets[None])
    return check_runs(
        positions, own, alpha, offsets, tolerance=0.05, min_overlap=3, jump=0.04, step=0.025
    )


def test_check_runs_rereads_a_swapped_run_exactly():
    centre, alpha, offsets, positions = _body()
    swapped = positions[50:80, [N, R]]
    positions[50:80, [R, N]] = swapped
    check = _check(positions, alpha, offsets)
    assert check.relabeled == 60
    assert check.dropped == 0
    np.testing.assert_allclose(check.centres, np.broadcast_to(centre[:, None], (1000, 4, 3)))


def test_check_runs_drops_a_foreign_run():
    _, alpha, offsets, positions = _body()
    positions[120:140, L] += [0.8, 0.0, 0.0]  # the neighbour's left shoulder
    check = _check(positions, alpha, offsets)
    assert check.dropped == 20
    assert check.relabeled == 0
    assert not check.visible[120:140, L].any()
    assert check.visible.sum() == 4 * 1000 - 20


def test_check_runs_keeps_right_labels():
    _, alpha, offsets, positions = _body()
    positions[30:60, H] = np.nan  # gaps, nothing wrong
    check = _check(positions, alpha, offsets)
    assert (check.relabeled, check.dropped) == (0, 0)


def test_check_track_flags_exactly_the_lone_foreign_samples():
    centre, _, _, _ = _body()
    centres = np.full((1000, 1, 4, 3), np.nan)
    centres[:, 0, H] = centre
    visible = np.zeros((1000, 1, 4), dtype=bool)
    visible[:, 0, H] = True
    centres[100:106, 0, H] += [0.6, 0.0, 0.0]
    far = check_track(centres, visible, centres[:, :, H], half=25, tolerance=0.1)
    assert np.array_equal(np.flatnonzero(far[:, 0, H]), np.arange(100, 106))
    assert far.sum() == 6


@pytest.mark.parametrize(
    "foreign",
    ["across", "neighbour"],
)
def test_lone_island_inside_a_long_gap_is_dropped(ring, foreign):
    """Unseen for 4 s but for 4 frames of a foreign marker (a passer-by 25 cm to the
    side, or the neighbour's head): the bridge across the gap, not the island, holds.
    """
    pos = ring.full.positions.copy()
    gap, island = slice(300, 700), slice(500, 504)
    pos[gap, 0] = np.nan
    if foreign == "across":
        t = ring.lane.tangent(ring.lane.to_lane(ring.truth[island, 0, :2])[0])
        normal = np.stack((-t[:, 1], t[:, 0]), axis=-1)
        pos[island, 0, H] = ring.full.positions[island, 0, H]
        pos[island, 0, H, :2] += 0.25 * normal
    else:
        pos[island, 0, H] = ring.full.positions[island, 1, H]
    traj = estimate_trajectories(_with(ring, pos), ring.lane)
    error = horizontal_error(ring.truth, traj.positions)
    assert error[island, 0].max() < 0.1
    assert error[gap, 0].max() < 0.1
    assert (traj.source[island, 0] != 0).all()  # bridged, not "markers"
    assert (
        horizontal_error(
            ring.truth, estimate_trajectories(_with(ring, pos), ring.lane, options=OFF).positions
        )[island, 0].min()
        > 0.2
    )
