import numpy as np
import pytest

from crowdmocap.data import MarkerSet
from crowdmocap.reconstruction import EstimationOptions, estimate_skeleton
from crowdmocap.reconstruction.orientation import rotate_z

from ._scenes import make_ring_trial


def _rigid_trial(rng, n_frames=800):
    """A rigid four-marker body translating along a curve and turning with it."""
    t = np.arange(n_frames) / 100.0
    heading = 0.3 + 0.4 * t  # turns at 0.4 rad/s
    xy = np.stack((np.cumsum(np.cos(heading)), np.cumsum(np.sin(heading))), axis=-1) / 100.0
    body = np.array(
        [[0.02, 0.0, 0.2], [0.0, 0.21, -0.05], [0.0, -0.19, -0.05], [0.03, -0.12, -0.1]]
    )
    body -= body.mean(axis=0)
    centre = np.concatenate((xy, np.full((n_frames, 1), 1.5)), axis=-1)
    markers = centre[:, None, :] + rotate_z(heading[:, None], body[None])
    noisy = markers + rng.normal(0, 0.001, markers.shape)
    return body, centre, heading, noisy


@pytest.mark.parametrize("kind", ["paper", "pairs"])
def test_rigid_body_skeleton_recovered_to_noise_level(rng, kind):
    from crowdmocap.geometry.lane import CircleLane

    body, _, heading, noisy = _rigid_trial(rng)
    ms = MarkerSet(100.0, ("A",), ("H", "L", "R", "N"), noisy[:, None])
    if kind == "paper":
        skeleton = estimate_skeleton(ms, CircleLane(2.0), options=EstimationOptions())
    else:
        skeleton = estimate_skeleton(
            ms,
            CircleLane(2.0),
            options=EstimationOptions(skeleton="pairs"),
            alpha=heading[:, None],
        )
    assert np.abs(skeleton.offsets[0] - body).max() < 1.5e-3
    assert skeleton.source == ("all_four",)


def test_participant_never_showing_all_four_uses_mean_skeleton(rng):
    trial = make_ring_trial(rng, n_people=4, seconds=5, a=0.0, gait=False)
    positions = np.array(trial.markers.positions)
    positions[::2, 1, 0] = np.nan  # participant 1: H hidden on even frames...
    positions[1::2, 1, 1] = np.nan  # ...and L on odd frames: never all four
    ms = trial.markers.with_positions(positions)
    skeleton = estimate_skeleton(ms, trial.lane)
    assert skeleton.source[1] == "mean"
    assert skeleton.used_mean == (1,)
    others = skeleton.offsets[[0, 2, 3]].mean(axis=0)
    assert np.allclose(skeleton.offsets[1], others)
