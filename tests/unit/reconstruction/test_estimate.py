import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from crowdmocap.data import SOURCES, MarkerSet
from crowdmocap.errors import ConfigError
from crowdmocap.geometry.lane import CircleLane, OvalLane
from crowdmocap.reconstruction import (
    EstimationOptions,
    estimate_trajectories,
    estimate_trajectories_with_report,
)

from ._scenes import horizontal_error, make_ring_trial
from .test_skeleton import _rigid_trial

METHODS = ("default", "paper")


@pytest.fixture(scope="module")
def lossy_trial():
    return make_ring_trial(np.random.default_rng(7), n_people=6, seconds=20, a=0.8, tau=2.0)


@pytest.mark.parametrize("method", METHODS)
def test_rigid_body_position_recovered_to_noise_level(rng, method):
    _, centre, _, noisy = _rigid_trial(rng)
    # Place the body on a big circle lane so that the lane orientation is defined;
    # use the velocity orientation, which follows the turning body.
    ms = MarkerSet(100.0, ("A",), ("H", "L", "R", "N"), noisy[:, None])
    traj = estimate_trajectories(
        ms, CircleLane(50.0), options=EstimationOptions(orientation="velocity"), method=method
    )
    error = np.linalg.norm(traj.positions[:, 0] - centre, axis=-1)
    assert error.mean() < 1.5e-3
    assert error.max() < 4e-3


@pytest.mark.parametrize("method", METHODS)
def test_every_participant_frame_is_estimated(lossy_trial, method):
    traj = estimate_trajectories(lossy_trial.markers, lossy_trial.lane, method=method)
    assert np.isfinite(traj.positions).all()
    assert traj.source.shape == (lossy_trial.truth.shape[0], 6)
    assert set(np.unique(traj.source)) <= set(range(len(SOURCES) - 1))
    assert np.array_equal(traj.n_markers, lossy_trial.markers.visible.sum(axis=2))
    measured = traj.n_markers > 0
    assert np.all((traj.source == SOURCES.index("markers")) == measured)


def test_default_meets_issue_bar_on_lossy_trial(lossy_trial):
    traj = estimate_trajectories(lossy_trial.markers, lossy_trial.lane)
    error = horizontal_error(lossy_trial.truth, traj.positions)
    assert error.mean() < 0.03
    assert error.max() < 0.3
    error_3d = np.linalg.norm(traj.positions - lossy_trial.truth, axis=-1)
    assert error_3d.mean() < 0.04


def test_no_loss_error_below_one_millimetre(rng):
    trial = make_ring_trial(rng, n_people=4, seconds=10)
    traj = estimate_trajectories(trial.markers, trial.lane)
    error = horizontal_error(trial.truth, traj.positions)
    assert error.mean() < 1.0e-3
    assert error.max() < 5e-3


@pytest.mark.parametrize("method", METHODS)
def test_hidden_participant_between_equal_speed_neighbours_interpolated_exactly(rng, method):
    trial = make_ring_trial(
        rng, n_people=6, seconds=12, speed_wave=0.0, noise=0.0, gait=False, a=0.0
    )
    positions = np.array(trial.markers.positions)
    # Equal speeds: make every participant walk exactly 1 m/s (no per-person factor).
    hidden = slice(400, 700)  # 3 s
    positions[hidden, 2] = np.nan
    ms = trial.markers.with_positions(positions)
    traj = estimate_trajectories(ms, trial.lane, method=method)
    error = np.linalg.norm(traj.positions[hidden, 2] - trial.truth[hidden, 2], axis=-1)
    name = SOURCES[traj.source[550, 2]]
    assert name in ("neighbours", "interpolated")
    tolerance = 1e-3 if method == "default" else 2e-3
    assert error.max() < tolerance


def test_absent_participant_is_nan_and_reported(lossy_trial):
    positions = np.array(lossy_trial.markers.positions)
    positions[:, 3] = np.nan
    ms = lossy_trial.markers.with_positions(positions)
    traj, report = estimate_trajectories_with_report(ms, lossy_trial.lane)
    assert np.isnan(traj.positions[:, 3]).all()
    assert np.all(traj.source[:, 3] == SOURCES.index("absent"))
    assert np.isfinite(np.delete(traj.positions, 3, axis=1)).all()
    row = report.participants[3].to_dict()
    assert row["frames_by_source"]["absent"] == ms.n_frames
    for r in report.participants:
        assert sum(r.frames_by_source.values()) == ms.n_frames
    assert "calibration" in report.to_dict()


def test_trial_ends_stay_on_the_lane(rng):
    trial = make_ring_trial(rng, n_people=12, seconds=20, a=0.0)
    positions = np.array(trial.markers.positions)
    positions[:500, 1] = np.nan  # 5 s before the first sample
    positions[-400:, 4] = np.nan  # 4 s after the last
    ms = trial.markers.with_positions(positions)
    traj = estimate_trajectories(ms, trial.lane)
    radius = np.hypot(traj.positions[..., 0], traj.positions[..., 1])
    assert np.abs(radius - 2.0).max() < 0.1
    assert np.all(traj.source[:500, 1] == SOURCES.index("extrapolated"))
    error = horizontal_error(trial.truth, traj.positions)
    assert error[:500, 1].max() < 0.3
    assert error[-400:, 4].max() < 0.3


def test_clockwise_walkers_and_a_stop(rng):
    trial = make_ring_trial(
        rng, n_people=8, seconds=20, direction=-1.0, a=0.5, tau=1.0, stop=(3, 8.0, 4.0)
    )
    traj = estimate_trajectories(trial.markers, trial.lane)
    error = horizontal_error(trial.truth, traj.positions)
    assert error.mean() < 0.012
    assert error.max() < 0.15


def test_unknown_method_and_bad_options_are_refused(lossy_trial):
    with pytest.raises(ConfigError, match="Expected method"):
        estimate_trajectories(lossy_trial.markers, lossy_trial.lane, method="magic")
    with pytest.raises(ConfigError, match="orientation"):
        EstimationOptions(orientation="compass")
    with pytest.raises(ConfigError, match="n_coefficients"):
        EstimationOptions(n_coefficients=(3, 2, 1))


@settings(
    max_examples=6, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(angle=st.floats(-np.pi, np.pi), dz=st.floats(-0.5, 0.5))
def test_estimate_moves_with_rotation_about_z_and_vertical_translation(lossy_trial, angle, dz):
    ms = lossy_trial.markers
    base = estimate_trajectories(ms, lossy_trial.lane).positions
    c, s = np.cos(angle), np.sin(angle)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    moved = ms.with_positions(ms.positions @ rot.T + np.array([0.0, 0.0, dz]))
    out = estimate_trajectories(moved, lossy_trial.lane).positions
    assert np.allclose(out, base @ rot.T + np.array([0.0, 0.0, dz]), atol=1e-6)


def test_a_crowd_of_28_for_72_s_is_estimated_everywhere(rng):
    """Scale check (speed is measured by ``make bench``, not here)."""
    trial = make_ring_trial(rng, n_people=28, seconds=72, a=0.5, tau=1.0)
    positions = estimate_trajectories(trial.markers, trial.lane).positions
    assert np.isfinite(positions).all()


@pytest.mark.parametrize("orientation", ["lane", "velocity"])
def test_oval_lane(rng, orientation):
    trial = make_ring_trial(rng, n_people=12, seconds=20, a=0.5, tau=1.0, lane=OvalLane(4.0, 2.0))
    options = EstimationOptions(orientation=orientation)
    traj = estimate_trajectories(trial.markers, trial.lane, options=options)
    error = horizontal_error(trial.truth, traj.positions)
    assert error.mean() < 0.01
    assert error.max() < 0.15


@pytest.mark.parametrize(("wave", "expected"), [(0.4, "neighbours"), (0.0, "lane")])
def test_self_calibration_picks_the_better_bridge(rng, wave, expected):
    """Hidden 3-s trial ends: neighbours win in a strong jam wave, the lane at constant speed."""
    trial = make_ring_trial(rng, n_people=12, seconds=30, speed_wave=wave, wave_period_s=8.0)
    positions = np.array(trial.markers.positions)
    positions[:300, ::2] = np.nan
    positions[-300:, 1::2] = np.nan
    ms = trial.markers.with_positions(positions)
    traj, report = estimate_trajectories_with_report(ms, trial.lane)
    assert report.calibration is not None
    assert report.calibration.choose(3.0, end=True) == expected
    error = horizontal_error(trial.truth, traj.positions)
    assert error.max() < 0.3


def _walk_facing_markers():
    """A simulated oval trial whose torsos face where their owners walk (drifting
    across the lane), with the true labels, in the lane frame; and its truth."""
    from dataclasses import replace

    from crowdmocap.simulation import SceneOptions, simulate_trial

    options = SceneOptions(
        lane="oval", n_participants=12, duration_s=20.0, body_heading="walk", labeled=True
    )
    trial = simulate_trial(options, seed=3)
    markers = trial.labeling.marker_set()
    markers = replace(markers, positions=trial.alignment.apply(markers.positions))
    return markers, trial


def test_torsos_turning_with_their_walk_are_followed():
    """Torsos that turn with their drift across the lane: the shoulders show it, and the
    orientation follows the walk, most of all where one marker alone is seen (its offset
    from the centre turns with the torso). The filter of the drifts over several
    windows and lags finds that the simulator's torsos follow all of their walk (its
    direction averaged over 0.5 s), which the one share of one window's drift hides."""
    markers, trial = _walk_facing_markers()
    traj, report = estimate_trajectories_with_report(markers, trial.lane)
    one_share, one_report = estimate_trajectories_with_report(
        markers, trial.lane, options=EstimationOptions(walk_turn_filter=False)
    )
    plain = estimate_trajectories(
        markers, trial.lane, options=EstimationOptions(walk_turn_share=0.0)
    )
    assert report.walk_turn_share > 0.3
    assert report.to_dict()["walk_turn_share"] == report.walk_turn_share
    assert report.walk_turn_gain == pytest.approx(1.0, abs=0.2)  # 1.04 when written
    assert report.to_dict()["walk_turn_gain"] == report.walk_turn_gain
    assert (one_report.walk_turn_share, one_report.walk_turn_gain) == (
        report.walk_turn_share,
        0.0,
    )
    truth = trial.trajectories.positions
    lone = markers.visible.sum(axis=2) == 1
    assert lone.sum() > 1000
    filtered = horizontal_error(truth, traj.positions)[lone].mean()
    followed = horizontal_error(truth, one_share.positions)[lone].mean()
    along_lane = horizontal_error(truth, plain.positions)[lone].mean()
    assert followed < 0.9 * along_lane  # 18.7 against 22.7 mm when written
    assert filtered < 0.85 * followed  # 13.8 mm when written
    everywhere = horizontal_error(truth, traj.positions).mean()
    assert everywhere < horizontal_error(truth, one_share.positions).mean()
    assert horizontal_error(truth, one_share.positions).mean() < (
        horizontal_error(truth, plain.positions).mean()
    )


@pytest.mark.parametrize(
    ("follow", "seen_share", "expected"),
    [(0.0, 1.0, False), (1.0, 1.0, True), (0.0, 0.5, True)],
)
def test_the_cheap_measure_decides_whether_to_follow_the_walk(rng, follow, seen_share, expected):
    """Torsos facing along the lane, seen steadily: the cheap measure says no and the
    skeleton-corrected velocity is not computed; torsos turning with the walk: yes;
    markers flickering (no steady window): the full measure decides."""
    from crowdmocap.reconstruction.estimate import _may_follow_walk
    from crowdmocap.reconstruction.orientation import rough_centre

    from .test_orientation import MARKERS, _drifting

    alpha, _, positions, _ = _drifting(rng, follow=follow, seen_share=seen_share)
    names = tuple(f"P{i + 1:02d}" for i in range(positions.shape[1]))
    marker_set = MarkerSet(100.0, names, MARKERS, positions)
    assert _may_follow_walk(marker_set, rough_centre(positions), alpha) is expected


def test_without_both_shoulders_nothing_measures_the_walk_turn(rng):
    """A marker set without L and R cannot show how the torsos turn: no extra work."""
    from crowdmocap.reconstruction.estimate import _may_follow_walk
    from crowdmocap.reconstruction.orientation import rough_centre

    from .test_orientation import _drifting

    alpha, _, positions, _ = _drifting(rng, follow=1.0, seen_share=1.0)
    heads = positions[:, :, 1:2]  # the left shoulders alone, named H
    marker_set = MarkerSet(100.0, tuple(f"P{i}" for i in range(heads.shape[1])), ("H",), heads)
    assert _may_follow_walk(marker_set, rough_centre(heads), alpha) is False
