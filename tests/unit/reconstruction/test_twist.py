"""Torso twist: the orientation follows a body turned far from the lane direction."""

import numpy as np
import pytest

from crowdmocap.data import MarkerSet
from crowdmocap.errors import ConfigError
from crowdmocap.reconstruction import EstimationOptions, estimate_trajectories_with_report
from crowdmocap.reconstruction.orientation import rotate_z
from crowdmocap.reconstruction.twist import measured_twist, twist_corrected

from ._scenes import horizontal_error, make_ring_trial

# H, L, R, N offsets of one body (walking along +x), about their mean.
OFFSETS = np.array([[0.02, 0.0, 0.2], [0.0, 0.2, -0.05], [0.0, -0.2, -0.05], [0.03, -0.13, -0.05]])
OFFSETS = OFFSETS - OFFSETS.mean(axis=0)


def _body(twist_deg: np.ndarray, alpha: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
    """Markers ``(n_frames, 1, 4, 3)`` of a body at (1, 2) turned by ``alpha + twist``."""
    yaw = alpha + np.radians(twist_deg)
    markers = rotate_z(yaw[:, None, None], OFFSETS[None, None]) + np.array([1.0, 2.0, 1.5])
    return markers, np.full((twist_deg.size, 1), alpha)


def test_measured_twist_is_the_turn_of_the_markers_seen():
    """Any two or more markers give the turn exactly, with no misfit."""
    markers, alpha = _body(np.array([0.0, 25.0, -40.0, 40.0]))
    markers[1, 0, 0] = np.nan  # no H: L, R, N
    markers[2, 0, [0, 2]] = np.nan  # L and N only
    markers[3, 0, 1:] = np.nan  # H alone: no turn can be measured
    angle, leverage, residual = measured_twist(markers, alpha, OFFSETS[None])
    np.testing.assert_allclose(np.degrees(angle[:3, 0]), [0.0, 25.0, -40.0], atol=1e-9)
    np.testing.assert_allclose(residual[:3, 0], 0.0, atol=1e-9)
    assert leverage[2, 0] == pytest.approx(((OFFSETS[1, :2] - OFFSETS[3, :2]) ** 2).sum() / 2)
    assert angle[3, 0] == 0.0
    assert leverage[3, 0] == 0.0
    assert np.isnan(residual[3, 0])


def test_r_and_n_named_the_other_way_round_still_measure_the_twist():
    """The labeling may swap R and N (6-8 cm apart): with H and L seen and R's marker
    named N, the skeleton fits 3.4 cm off and reads 35 degrees (the twist refuses such a
    frame: its misfit is over 2 cm);
    told that R and N are interchangeable, the fit takes the exchanged names and reads
    the 40-degree turn exactly. Where the names are right, nothing changes."""
    markers, alpha = _body(np.full(20, 40.0))
    markers[:10, 0] = markers[:10, 0][:, [0, 1, 3, 2]]  # R's marker named N, and N's R
    markers[:10, 0, 2] = np.nan  # ... and the one named R hidden
    plain, _, plain_residual = measured_twist(markers, alpha, OFFSETS[None])
    angle, _, residual = measured_twist(markers, alpha, OFFSETS[None], interchangeable=(2, 3))
    assert np.abs(np.degrees(plain[:10]) - 40.0).min() > 1.0
    assert plain_residual[:10].min() > 0.02
    np.testing.assert_allclose(np.degrees(angle), 40.0, atol=1e-9)
    np.testing.assert_allclose(residual, 0.0, atol=1e-9)
    np.testing.assert_array_equal(angle[10:], plain[10:])


def test_two_markers_are_not_fitted_with_r_and_n_exchanged():
    """With L and R alone (R's marker 5 cm inward), the exchanged names would fit by the
    L-N distance alone and read a wrong turn at under 1 cm misfit: two markers are never
    tried the other way, and the poor fit stays poor (refused by the twist)."""
    markers, alpha = _body(np.full(5, 20.0))
    markers[:, 0, [0, 3]] = np.nan
    across = markers[:, 0, 1] - markers[:, 0, 2]  # from R to L
    markers[:, 0, 2] += 0.05 * across / np.linalg.norm(across, axis=-1, keepdims=True)
    plain = measured_twist(markers, alpha, OFFSETS[None])
    tolerant = measured_twist(markers, alpha, OFFSETS[None], interchangeable=(2, 3))
    for a, b in zip(plain, tolerant, strict=True):
        np.testing.assert_array_equal(a, b)
    assert plain[2].min() > 0.02


def test_a_marker_without_skeleton_offset_is_left_out():
    """An offset the skeleton does not know (NaN) neither measures nor spoils the twist."""
    markers, alpha = _body(np.full(50, 30.0))
    offsets = OFFSETS.copy()
    offsets[0] = np.nan
    angle, _, residual = measured_twist(markers, alpha, offsets[None])
    np.testing.assert_allclose(np.degrees(angle), 30.0, atol=1e-9)
    assert np.isfinite(residual).all()


def test_large_twists_are_added_and_small_ones_left():
    """The gait's few degrees change nothing; 40 degrees is followed in full."""
    twist = np.concatenate((np.full(100, 5.0), np.full(100, 40.0), np.full(100, -8.0)))
    markers, alpha = _body(twist)
    markers[:, 0, 0] = np.nan  # H hidden throughout
    out, n_changed = twist_corrected(alpha, markers, OFFSETS[None], frame_rate=100.0)
    np.testing.assert_array_equal(out[:85], alpha[:85])
    np.testing.assert_allclose(np.degrees(out[115:185] - alpha[115:185]), 40.0, atol=1e-9)
    np.testing.assert_array_equal(out[215:], alpha[215:])
    assert 70 <= n_changed <= 130


def test_twist_is_carried_to_a_shoulder_seen_alone():
    """L alone for 0.5 s inside a 40-degree twist takes the twist measured around it."""
    markers, alpha = _body(np.full(300, 40.0))
    markers[100:150, 0, [0, 2, 3]] = np.nan
    out, _ = twist_corrected(alpha, markers, OFFSETS[None], frame_rate=100.0)
    np.testing.assert_allclose(np.degrees(out - alpha), 40.0, atol=1e-9)
    far, _ = twist_corrected(alpha, markers, OFFSETS[None], frame_rate=100.0, hold_s=0.1)
    np.testing.assert_array_equal(far[121:129], alpha[121:129])
    none, _ = twist_corrected(alpha, markers, OFFSETS[None], frame_rate=100.0, hold_s=0.0)
    np.testing.assert_allclose(np.degrees(none[:100] - alpha[:100]), 40.0, atol=1e-9)
    np.testing.assert_array_equal(none[111:139], alpha[111:139])


def test_markers_that_fit_no_turned_body_give_no_twist():
    """A shoulder 30 cm off its place (a neighbour's marker) is no evidence of a turn."""
    markers, alpha = _body(np.full(200, 40.0))
    markers[:, 0, 0] = np.nan
    markers[:, 0, 1, 0] += 0.3
    out, n_changed = twist_corrected(alpha, markers, OFFSETS[None], frame_rate=100.0)
    np.testing.assert_array_equal(out, alpha)
    assert n_changed == 0


def test_twisted_torso_without_head_is_estimated_at_its_centre(rng):
    """A walker turns the torso 40 degrees for 1.5 s with H hidden.

    L, R and N alone give the centre only with the right orientation: the lane's
    direction puts it centimetres off, the measured twist at the noise level.
    """
    trial = make_ring_trial(rng, n_people=4, seconds=10)
    positions = trial.markers.positions.copy()
    frames = slice(300, 450)
    centre = trial.truth[frames, 0]
    turned = rotate_z(np.radians(40.0), positions[frames, 0] - centre[:, None])
    positions[frames, 0] = turned + centre[:, None]
    positions[frames, 0, 0] = np.nan
    markers = MarkerSet(100.0, trial.markers.participants, trial.markers.markers, positions)
    errors, twisted = {}, {}
    for threshold in (0.0, 12.0):
        options = EstimationOptions(twist_threshold_deg=threshold)
        traj, report = estimate_trajectories_with_report(markers, trial.lane, options=options)
        errors[threshold] = horizontal_error(trial.truth, traj.positions)[frames, 0]
        twisted[threshold] = report.twisted_frames
        assert "twisted_frames" not in (report.marker_check or {})
    assert twisted[0.0] == 0
    assert 150 <= twisted[12.0] <= 260  # the 150 frames and the average's reach
    assert errors[0.0].max() > 0.03
    assert errors[12.0][15:-15].max() < 0.005
    assert errors[12.0].max() < 0.02


def test_the_carried_twist_fades_out_without_a_jump():
    """A 40-degree twist measured for 1 s, then L alone for 3 s: the twist is held, then
    fades to nothing between 0.5 s and 1 s beyond the frames the average reaches, never
    changing by more than 3 degrees from one frame to the next (a 40-degree drop at
    once, before the fade)."""
    markers, alpha = _body(np.full(400, 40.0))
    markers[100:, 0, [0, 2, 3]] = np.nan
    out, _ = twist_corrected(alpha, markers, OFFSETS[None], frame_rate=100.0)
    turn = np.degrees(out - alpha)[:, 0]
    np.testing.assert_allclose(turn[:150], 40.0, atol=1e-9)
    assert np.abs(np.diff(turn)).max() < 3.0
    np.testing.assert_array_equal(turn[210:], 0.0)


@pytest.mark.parametrize("threshold", [-1.0, float("inf"), float("nan")])
def test_twist_option_is_validated(threshold):
    with pytest.raises(ConfigError, match="twist_threshold_deg"):
        EstimationOptions(twist_threshold_deg=threshold)
    markers, alpha = _body(np.zeros(10))
    with pytest.raises(ConfigError, match="threshold"):
        twist_corrected(alpha, markers, OFFSETS[None], frame_rate=100.0, threshold=threshold)
