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
from crowdmocap.reconstruction.orientation import estimate_orientation, place_corrected

MARKERS = ("H", "L", "R", "N")
LANE = OvalLane(2.0, 2.0)


def _delta(s: np.ndarray) -> np.ndarray:
    """Heading error (rad) by lane position: slow, a few degrees."""
    return np.radians(4.0) * np.sin(2 * np.pi * s / LANE.length)


def _scene(rng, *, n_people: int = 8, n_frames: int = 6000, shoulders: float = 1.0):
    """Walkers at 1 m/s for 60 s (four laps); L and R seen on a ``shoulders`` share."""
    t = np.arange(n_frames) / 100.0
    s = (rng.uniform(0, LANE.length, n_people)[None, :] + 1.0 * t[:, None]) % LANE.length
    xy = LANE.from_lane(s, np.zeros_like(s))
    centre = np.concatenate((xy, np.full((*s.shape, 1), 1.0)), axis=-1)
    alpha = estimate_orientation(LANE, centre, sign=np.ones(n_people))
    own = np.radians(rng.normal(0.0, 3.0, n_people))
    heading = alpha + _delta(s) + own[None, :]
    left = np.stack((-np.sin(heading), np.cos(heading)), axis=-1) * 0.2
    positions = np.full((n_frames, n_people, 4, 3), np.nan)
    seen = rng.random((n_frames, n_people)) < shoulders
    positions[seen, 1, :2] = (xy + left)[seen]
    positions[seen, 2, :2] = (xy - left)[seen]
    positions[seen, 1:3, 2] = 1.4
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
