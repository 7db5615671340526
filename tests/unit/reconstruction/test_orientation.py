"""Orientation corrections from the shoulders: pooled by place along the lane.

The scene puts walkers on an oval lane whose shoulders face the lane direction
turned by a known error ``delta(s)`` (the same for everyone at the same place, as
when the fitted lane is off the walked path) plus each walker's own heading offset.
"""

import numpy as np
import pytest

from crowdmocap.errors import ConfigError
from crowdmocap.geometry.lane import OvalLane
from crowdmocap.reconstruction import EstimationOptions
from crowdmocap.reconstruction.orientation import (
    _drift,
    estimate_orientation,
    place_corrected,
    rough_centre,
    steady_walking_direction,
    walk_filtered,
    walk_turn_share,
    walk_turned,
)

MARKERS = ("H", "L", "R", "N")
LANE = OvalLane(2.0, 2.0)


def _delta(s: np.ndarray) -> np.ndarray:
    """Heading error (rad) by lane position: slow, a few degrees."""
    return np.radians(4.0) * np.sin(2 * np.pi * s / LANE.length)


def _shoulders(rng, xy: np.ndarray, heading: np.ndarray, share: float) -> np.ndarray:
    """Markers ``(n_frames, n_people, 4, 3)``: L and R 0.2 m either side of ``xy``
    across ``heading``, at 1.4 m, each frame seen with probability ``share``."""
    left = np.stack((-np.sin(heading), np.cos(heading)), axis=-1) * 0.2
    positions = np.full((*xy.shape[:2], 4, 3), np.nan)
    seen = rng.random(xy.shape[:2]) < share
    positions[seen, 1, :2] = (xy + left)[seen]
    positions[seen, 2, :2] = (xy - left)[seen]
    positions[seen, 1:3, 2] = 1.4
    return positions


def _scene(rng, *, n_people: int = 8, n_frames: int = 6000, shoulders: float = 1.0):
    """Walkers at 1 m/s for 60 s (four laps); L and R seen on a ``shoulders`` share."""
    t = np.arange(n_frames) / 100.0
    s = (rng.uniform(0, LANE.length, n_people)[None, :] + 1.0 * t[:, None]) % LANE.length
    xy = LANE.from_lane(s, np.zeros_like(s))
    centre = np.concatenate((xy, np.full((*s.shape, 1), 1.0)), axis=-1)
    alpha = estimate_orientation(LANE, centre, sign=np.ones(n_people))
    own = np.radians(rng.normal(0.0, 3.0, n_people))
    heading = alpha + _delta(s) + own[None, :]
    positions = _shoulders(rng, xy, heading, shoulders)
    return alpha, positions, centre, s


def test_place_error_shared_by_everyone_is_recovered(rng):
    alpha, positions, centre, s = _scene(rng)
    out = place_corrected(alpha, positions, MARKERS, LANE, centre, window_m=0.5, bin_m=0.1)
    # Averaging over 0.5 m of a sine of period ~14.6 m loses under 1 %; bins add a
    # little more, and so does each walker's median (own offset plus the median of
    # delta over the places walked). The walkers' own offsets are left to the skeleton.
    assert np.abs(out - alpha - _delta(s)).max() < np.radians(0.4)


def test_frames_without_own_shoulders_get_the_place_turn_too(rng):
    alpha, positions, centre, s = _scene(rng)
    positions[:, 0, 1:3] = np.nan  # walker 0 never shows both shoulders
    out = place_corrected(alpha, positions, MARKERS, LANE, centre, window_m=0.5, bin_m=0.1)
    assert np.abs(out[:, 0] - alpha[:, 0] - _delta(s[:, 0])).max() < np.radians(0.4)


def test_too_few_shoulder_frames_or_no_shoulder_markers_leave_alpha(rng):
    alpha, positions, centre, _ = _scene(rng, shoulders=0.002)
    out = place_corrected(alpha, positions, MARKERS, LANE, centre, min_frames=10**6)
    assert np.array_equal(out, alpha)
    out = place_corrected(alpha, positions[:, :, :1], ("H",), LANE, centre)
    assert out is alpha


def test_place_window_option_is_validated():
    with pytest.raises(ConfigError, match="place_window_m"):
        EstimationOptions(place_window_m=-0.5)


def _drifting(
    rng,
    *,
    follow: float,
    n_people: int = 8,
    n_frames: int = 3000,
    seen_share: float = 0.5,
    delay: int = 0,
):
    """Walkers at 1 m/s weaving across the lane (0.15 m at 0.2 Hz, ~11 degrees of
    drift); their shoulders face the lane direction turned by ``follow`` times the
    drift (of ``delay`` frames before), plus their own heading offset and a gait yaw
    of 4 degrees. Each frame shows both shoulders with probability ``seen_share``."""
    t = np.arange(n_frames) / 100.0
    s = (rng.uniform(0, LANE.length, n_people)[None, :] + 1.0 * t[:, None]) % LANE.length
    phase = rng.uniform(0, 2 * np.pi, n_people)[None, :]
    d = 0.15 * np.sin(2 * np.pi * 0.2 * t[:, None] + phase)
    xy = LANE.from_lane(s, d)
    centre = np.concatenate((xy, np.full((*s.shape, 1), 1.0)), axis=-1)
    alpha = estimate_orientation(LANE, centre, sign=np.ones(n_people))
    walk = estimate_orientation(
        LANE, centre, sign=np.ones(n_people), mode="velocity", frame_rate=100.0
    )
    drift = np.angle(np.exp(1j * (walk - alpha)))
    own = np.radians(rng.normal(0.0, 3.0, n_people))
    gait = np.radians(4.0) * np.sin(2 * np.pi * 0.9 * t[:, None] + phase)
    followed = np.concatenate((np.repeat(drift[:1], delay, axis=0), drift[: n_frames - delay]))
    heading = alpha + follow * followed + own[None, :] + gait
    positions = _shoulders(rng, xy, heading, seen_share)
    return alpha, walk, positions, followed


@pytest.mark.parametrize("follow", [0.6, 1.0])
def test_torsos_that_turn_with_their_drift_are_measured_and_followed(rng, follow):
    """The shoulders, seen half the time, show how much of the drift the torsos follow;
    the orientation then turns with the drift in every frame, shoulders seen or not."""
    alpha, walk, positions, drift = _drifting(rng, follow=follow)
    assert np.degrees(drift.std()) > 5.0  # the scene drifts far more than the gait yaw
    out, share = walk_turned(alpha, walk, positions, MARKERS)
    assert share == pytest.approx(follow, abs=0.05)
    assert walk_turn_share(alpha, walk, positions, MARKERS) == (
        share,
        np.isfinite(positions[..., 1, 0]).sum(),
    )
    assert np.abs(out - alpha - follow * drift).max() < np.radians(0.6)


def test_torsos_facing_the_lane_keep_the_lane_direction(rng):
    """Drift the shoulders do not follow (only the gait's yaw) leaves alpha as it is."""
    alpha, walk, positions, _ = _drifting(rng, follow=0.0)
    out, share = walk_turned(alpha, walk, positions, MARKERS)
    assert share == 0.0
    assert out is alpha
    # Without shoulder markers nothing measures the share; a given share is applied.
    out, share = walk_turned(alpha, walk, positions[:, :, :1], ("H",))
    assert (share, out is alpha) == (0.0, True)
    out, share = walk_turned(alpha, walk, positions, MARKERS, share=1.0)
    assert share == 1.0
    assert np.abs(np.angle(np.exp(1j * (out - walk)))).max() < 1e-9


def test_drift_beyond_the_limit_turns_nothing(rng):
    """A walking direction far off the lane (a step back, a lone marker's implied centre
    turning with its torso) is not where the torso faces."""
    alpha, walk, positions, _ = _drifting(rng, follow=1.0)
    walk = walk.copy()
    walk[100:200, 0] = alpha[100:200, 0] + np.pi  # walking backwards for a second
    walk[300:320, 1] = np.nan  # unknown
    out, share = walk_turned(alpha, walk, positions, MARKERS)
    assert share == pytest.approx(1.0, abs=0.05)
    assert np.array_equal(out[100:200, 0], alpha[100:200, 0])
    assert np.array_equal(out[300:320, 1], alpha[300:320, 1])


def test_the_turn_fades_beyond_the_limit_without_a_jump():
    """A drift growing past the limit turns the torso as far as the limit, then less,
    to nothing at 1.5 times it: no frame-to-frame jump for the marker check to see."""
    drift = np.radians(np.linspace(0.0, 120.0, 1201))[:, None]
    alpha = np.zeros_like(drift)
    turn = _drift(alpha, alpha + drift, np.radians(60.0))
    assert np.abs(np.diff(turn, axis=0)).max() < np.radians(0.5)
    below = drift <= np.radians(60.0)
    assert np.allclose(turn[below], drift[below])
    assert np.allclose(turn[drift >= np.radians(90.0)], 0.0)
    assert np.allclose(_drift(alpha, alpha - drift, np.radians(60.0)), -turn)


def test_a_delayed_turn_is_followed_by_the_filter_not_by_one_share(rng):
    """Torsos that follow the drift a quarter of a second late: one share of the
    drift cannot say so (it misses by the change over the delay), the filter of the
    drifts at several lags fits it; it turns nothing without both shoulders."""
    alpha, walk, positions, followed = _drifting(rng, follow=1.0, delay=25)
    one, _ = walk_turned(alpha, walk, positions, MARKERS)
    out, coefficients = walk_filtered(alpha, (walk,), positions, MARKERS, frame_rate=100.0)
    assert coefficients.shape == (1, 5)
    assert coefficients.sum() == pytest.approx(1.0, abs=0.05)
    inner = slice(100, -100)  # a window and a lag from the trial's ends
    filtered = np.degrees(np.abs(out - alpha - followed)[inner])
    plain = np.degrees(np.abs(one - alpha - followed)[inner])
    # The delay: up to 11 degrees x 2 sin(pi 0.2 x 0.25 s) = 3.4 degrees, and the gait.
    assert plain.mean() > 1.5
    assert plain.max() > 3.0
    assert filtered.mean() < 0.3  # 0.15 when written
    assert filtered.max() < 1.5
    same, zeros = walk_filtered(alpha, (walk,), positions[:, :, :1], ("H",), frame_rate=100.0)
    assert same is alpha
    assert not zeros.any()


def test_walk_turn_share_option_is_validated():
    with pytest.raises(ConfigError, match="walk_turn_share"):
        EstimationOptions(walk_turn_share=1.5)


@pytest.mark.parametrize("follow", [0.0, 1.0])
def test_steady_walking_direction_measures_the_share_cheaply(rng, follow):
    """Where the same markers stay seen, the mean of the markers seen walks with the
    body: its direction measures the share without a skeleton; where the markers seen
    change within the window (every frame here, half the time) it gives nothing."""
    alpha, walk, positions, _ = _drifting(rng, follow=follow, seen_share=1.0)
    steady = steady_walking_direction(positions, rough_centre(positions), frame_rate=100.0)
    inner = slice(25, -25)  # half a window from the trial's ends
    assert np.isfinite(steady[inner]).all()
    assert np.abs(np.angle(np.exp(1j * (steady - walk))))[inner].max() < np.radians(1.0)
    share, n_frames = walk_turn_share(alpha, steady, positions, MARKERS)
    assert share == pytest.approx(follow, abs=0.05)
    assert n_frames == np.isfinite(steady).sum()
    _, _, flickering, _ = _drifting(rng, follow=follow, seen_share=0.5)
    flicker = steady_walking_direction(flickering, rough_centre(flickering), frame_rate=100.0)
    assert np.isnan(flicker).all()
    standing = np.repeat(positions[:1], positions.shape[0], axis=0)
    assert np.isnan(
        steady_walking_direction(standing, rough_centre(standing), frame_rate=100.0)
    ).all()
