"""Corrections of the measured frames: few-marker centres anchored to richer frames.

The scenes are hand-built implied centres (``c_i = centre + e_i``) whose errors are
known, so the corrected centre has an exact answer; the last test uses the ring
trials of :mod:`._scenes`, whose shoulders yaw with the gait.
"""

import numpy as np
import pytest

from crowdmocap.errors import ConfigError
from crowdmocap.reconstruction import EstimationOptions, estimate_trajectories
from crowdmocap.reconstruction.marker_centres import (
    anchor_centres,
    combine_centres,
    subset_weights,
)

from ._scenes import horizontal_error, make_ring_trial

N_FRAMES = 300
ALONE = slice(100, 160)  # only marker 1 (L) is seen on these frames


def _scene(error_l: np.ndarray, *, heading: float = 0.0) -> tuple[np.ndarray, ...]:
    """One walker along ``heading``; L's implied centre is off by ``error_l`` (n, 2).

    The other three markers carry ``-error_l / 3`` each, so that the four implied
    centres average to the true centre (the skeleton is centred), as in a trial.
    """
    t = np.arange(N_FRAMES) / 100.0
    truth = np.zeros((N_FRAMES, 1, 3))
    truth[:, 0, 0] = np.cos(heading) * 1.2 * t
    truth[:, 0, 1] = np.sin(heading) * 1.2 * t
    truth[:, 0, 2] = 1.0
    errors = np.zeros((N_FRAMES, 1, 4, 3))
    errors[:, 0, 1, :2] = error_l
    errors[:, 0, [0, 2, 3], :2] = -error_l[:, None, :] / 3
    visible = np.ones((N_FRAMES, 1, 4), dtype=bool)
    visible[ALONE, 0, [0, 2, 3]] = False
    centres = np.where(visible[..., None], truth[:, :, None, :] + errors, np.nan)
    alpha = np.full((N_FRAMES, 1), heading)
    return truth, centres, visible, alpha


def _anchored(centres, visible, alpha, **kw):
    horizontal, vertical = subset_weights(centres, visible)
    centre = combine_centres(centres, visible, horizontal, vertical)
    kw = {"decay": 100.0, "baseline": 200} | kw
    return centre, anchor_centres(centres, visible, centre, horizontal, alpha, **kw)


@pytest.mark.parametrize("heading", [0.0, 2.0, -2.5])
def test_constant_error_along_the_walk_is_removed_exactly(heading):
    along = np.array([np.cos(heading), np.sin(heading)])
    truth, centres, visible, alpha = _scene(np.tile(0.02 * along, (N_FRAMES, 1)), heading=heading)
    plain, out = _anchored(centres, visible, alpha)
    assert np.allclose(plain[ALONE], truth[ALONE] + [*(0.02 * along), 0.0])
    assert np.allclose(out, truth, atol=1e-12)


def test_error_drifting_linearly_across_the_run_is_interpolated():
    """Anchors on both sides: a linear drift of L's error is followed exactly."""
    drift = np.zeros((N_FRAMES, 2))
    drift[:, 0] = np.linspace(-0.03, 0.03, N_FRAMES)
    truth, centres, visible, alpha = _scene(drift)
    # A decay far longer than the run: the interpolation is used as it is.
    _, out = _anchored(centres, visible, alpha, decay=1e9)
    assert np.allclose(out, truth, atol=1e-6)


def test_interpolation_relaxes_to_the_local_mean_far_from_anchors():
    """A short bump at the run's edges only: the middle of a long run keeps the mean."""
    bump = np.zeros((N_FRAMES, 2))
    bump[95:100, 0] = bump[160:165, 0] = 0.02
    truth, centres, visible, alpha = _scene(bump)
    _, out = _anchored(centres, visible, alpha, decay=5.0, hold=2)
    # The anchors' mean error over the baseline (a few frames of 0.02 among many of
    # 0) is tiny; in the middle of the run the correction has decayed to it.
    assert abs(out[130, 0, 0] - truth[130, 0, 0]) < 1e-3
    # Next to the anchors the bump is carried over (L is not off there: the
    # correction overshoots by the bump, which is what carrying it means).
    assert out[101, 0, 0] < truth[101, 0, 0] - 0.005


def test_lateral_error_frames_with_all_markers_and_lone_frames_far_away_are_kept():
    lateral = np.tile([0.0, 0.02], (N_FRAMES, 1))
    _, centres, visible, alpha = _scene(lateral)
    plain, out = _anchored(centres, visible, alpha)
    assert np.array_equal(out, plain)
    # No anchor within the baseline: unchanged.
    along = np.tile([0.02, 0.0], (N_FRAMES, 1))
    _, centres, visible, alpha = _scene(along)
    plain, out = _anchored(centres, visible, alpha, baseline=5)
    assert np.array_equal(out[110:150], plain[110:150])
    assert np.array_equal(out[:100], plain[:100])


def test_anchoring_lowers_the_error_of_few_marker_frames_on_a_lossy_ring(rng):
    trial = make_ring_trial(rng, n_people=4, seconds=30, a=0.6, tau=1.0)
    # Without the final smoothing, which mixes neighbouring frames.
    raw = EstimationOptions(smooth_s=0)
    on = estimate_trajectories(trial.markers, trial.lane, options=raw)
    off = estimate_trajectories(
        trial.markers, trial.lane, options=EstimationOptions(smooth_s=0, anchor_decay_s=0)
    )
    few = (on.n_markers >= 1) & (on.n_markers <= 2)
    err_on = horizontal_error(trial.truth, on.positions)[few]
    err_off = horizontal_error(trial.truth, off.positions)[few]
    assert err_on.mean() < 0.9 * err_off.mean()
    full = on.n_markers == 4
    assert np.array_equal(on.positions[full], off.positions[full])


def test_bad_anchor_options_are_refused():
    with pytest.raises(ConfigError, match="anchor_decay_s"):
        EstimationOptions(anchor_decay_s=-1.0)
    with pytest.raises(ConfigError, match="anchor_baseline_s"):
        EstimationOptions(anchor_baseline_s=0.0)
