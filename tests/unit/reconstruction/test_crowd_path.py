"""The crowd's place across the lane, and the trial's ends bent by it (crowd_path)."""

from __future__ import annotations

import numpy as np
import pytest

from crowdmocap.reconstruction.crowd_path import (
    BIN_M,
    MIN_SAMPLES,
    bend_ends,
    lateral_profile,
    profile_at,
)

LENGTH = 2.0  # eight bins of 0.25 m


def test_the_profile_is_the_mean_place_per_bin_of_lane_with_enough_frames():
    """Two walkers measured 100 frames each in bin 1 (d 0.1 and 0.3: mean 0.2), one
    in bin 5 on another lap (s + 2 m; d -0.1), and a few frames in bin 6: unknown."""
    n = 100 + 100 + MIN_SAMPLES - 1
    s = np.full((n, 2), np.nan)
    d = np.full((n, 2), np.nan)
    s[:100] = 0.3
    d[:100] = [0.1, 0.3]
    s[100:200, 0], d[100:200, 0] = 1.3 + LENGTH, -0.1
    s[200:, 1], d[200:, 1] = 1.6, 0.5
    has = np.isfinite(s)
    profile = lateral_profile(s, d, has, LENGTH)
    assert profile.size == round(LENGTH / BIN_M)
    assert profile[1] == pytest.approx(0.2)
    assert profile[5] == pytest.approx(-0.1)
    assert np.isnan(profile[[0, 2, 3, 4, 6, 7]]).all()


def test_the_profile_is_interpolated_around_the_lane():
    """Known bins 1 (centre 0.375 m, 0.2) and 5 (1.375 m, -0.2): exact at the centres,
    linear between them, across the wrap too; no bin known: 0."""
    profile = np.full(8, np.nan)
    profile[1], profile[5] = 0.2, -0.2
    at = profile_at(profile, np.array([0.375, 1.375, 0.875, 1.875, 1.875 + LENGTH]), LENGTH)
    assert at == pytest.approx([0.2, -0.2, 0.0, 0.0, 0.0])
    assert profile_at(profile, np.array([0.125]), LENGTH) == pytest.approx([0.1])
    assert profile_at(np.full(8, np.nan), np.array([0.3]), LENGTH) == pytest.approx([0.0])


def test_the_ends_follow_a_share_of_the_swing_and_the_rest_is_untouched():
    """A walker measured on frames 3-6 at s = 0.375 m (bin 1, the crowd at 0.2) walks on
    to 1.375 m (the crowd at -0.2) after its last sample and came from 0.875 m (the
    crowd at 0) before its first: half the swing bends its ends by -0.2 and -0.1 m. A
    participant never measured, and the measured frames, keep their places; share 0
    changes nothing."""
    profile = np.full(8, np.nan)
    profile[1], profile[5] = 0.2, -0.2
    s = np.column_stack((np.r_[np.full(3, 0.875), np.full(4, 0.375), np.full(3, 1.375)],
                         np.full(10, 0.375)))  # fmt: skip
    d = np.full((10, 2), 0.05)
    has = np.zeros((10, 2), dtype=bool)
    has[3:7, 0] = True
    out = bend_ends(d, s, has, profile, length=LENGTH, share=0.5)
    bent = np.r_[np.full(3, -0.1), np.zeros(4), np.full(3, -0.2)]
    assert out[:, 0] == pytest.approx(0.05 + bent)
    assert out[:, 1] == pytest.approx(d[:, 1])
    assert bend_ends(d, s, has, profile, length=LENGTH, share=0.0) == pytest.approx(d)
