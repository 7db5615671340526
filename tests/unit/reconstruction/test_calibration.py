"""Self-calibration of the gap bridges on hidden spans."""

import numpy as np

from crowdmocap.reconstruction.calibration import Calibration, calibrate, fill_ends_in_turn
from crowdmocap.reconstruction.neighbour_fill import fill_neighbours

from .test_neighbour_fill import FR, _wave_scene


def _calibrate(s_all: np.ndarray, length: float) -> Calibration:
    n, n_part = s_all.shape
    has = np.ones((n, n_part), dtype=bool)
    return calibrate(
        s_all, np.zeros((n, n_part)), np.ones((n, n_part)), has, has, s_all,
        frame_rate=FR, length=length, velocity_width=60, level_width=55, end_width=100,
        relax=15.0, vmax=0.05, amax=0.5 / FR**2, gap_lengths_s=(3.0,), end_lengths_s=(2.0,),
    )  # fmt: skip


def test_calibration_measures_the_wave_delay_and_picks_the_delayed_transfer():
    """Everyone repeats the leader's speed 1 s later: only the delayed transfer knows it."""
    s_all, length = _wave_scene(n=4000, delay=100)
    cal = _calibrate(s_all, length)
    assert abs(cal.delay_frames - 100) <= 5
    assert cal.choose(3.0) == "transfer"
    k = cal.lengths_s.index(3.0)
    assert cal.gap_error["transfer"][k] < 0.6 * min(
        cal.gap_error[c][k] for c in ("lane", "neighbours")
    )
    assert cal.to_dict()["wave_delay_frames"] == cal.delay_frames
    # Not for trial ends: there the delayed neighbour lies outside the recording.
    assert set(cal.end_error) == {"lane", "neighbours"}
    assert cal.choose(2.0, end=True) in ("lane", "neighbours")


def test_calibration_at_constant_speed_keeps_the_lane():
    n, n_part, spacing = 4000, 8, 2.5
    t = np.arange(n) / FR
    s_all = 0.9 * t[:, None] - spacing * np.arange(n_part)[None, :]
    cal = _calibrate(s_all, n_part * spacing)
    k = cal.lengths_s.index(3.0)
    assert cal.gap_error["lane"][k] < 1e-6
    assert cal.gap_error[cal.choose(3.0)][k] < 1e-6


def test_fill_ends_in_turn_when_two_neighbours_are_missing_at_the_start():
    """Participants 2 and 3 (neighbours) both unseen at first: bridge 3, then 2 from it.

    Everyone walks the same speed wave in step, so that eq. 6-8 is exact with
    measured neighbours, while the lane speed held (the first pass) is not.
    """
    s_true, length = _wave_scene(n=3000, delay=0)
    n, n_part = s_true.shape
    has = np.ones((n, n_part), dtype=bool)
    has[:300, 2] = False
    has[:200, 3] = False
    s = np.where(has, s_true, np.nan)
    first_pass = s.copy()  # the lane speed held before the first sample
    for p, first in ((2, 300), (3, 200)):
        speed = s_true[first + 1, p] - s_true[first, p]
        first_pass[:first, p] = s_true[first, p] + speed * (np.arange(first) - first)
    cal = Calibration(end_choice=("neighbours",) * 4)
    out = fill_ends_in_turn(
        s, first_pass, has, cal,
        frame_rate=FR, length=length, end_width=100, min_end_s=0.3,
    )  # fmt: skip
    assert np.array_equal(out[has], s_true[has])
    assert np.abs(out - s_true).max() < 1e-9
    # Each from the other's first pass instead: both off.
    for p, first in ((2, 300), (3, 200)):
        frames, alone, _ = fill_neighbours(
            first_pass, p, s[:, p], np.array([-1]), np.array([first]), length=length, sides="after"
        )
        assert np.abs(alone - s_true[frames, p]).max() > 0.02
