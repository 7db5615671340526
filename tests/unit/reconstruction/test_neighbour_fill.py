"""Gap bridging from the lane neighbours: the wave delay, the delayed transfer."""

import numpy as np
import pytest

from crowdmocap.reconstruction.gaps import find_gaps
from crowdmocap.reconstruction.neighbour_fill import fill_transfer, wave_delay

FR = 100.0


def _wave_scene(n_part=8, n=3000, delay=100, spacing=2.0, direction=1):
    """Single file: everyone repeats the speed of the one in front ``delay`` frames later.

    The speed wave's period (8 s) is ``n_part * delay``, so that the first participant
    repeats the last one's speed too (consistent all around the ring).
    """
    t = np.arange(n) / FR

    def s0(time):
        return 0.8 * time - 0.4 * 8 / (2 * np.pi) * np.cos(2 * np.pi * time / 8)

    s = np.stack([s0(t - k * delay / FR) - k * spacing for k in range(n_part)], axis=1)
    # Mean distance between consecutive participants: spacing plus the delay's walk.
    return direction * s, n_part * (spacing + 0.8 * delay / FR)


@pytest.mark.parametrize("direction", [1, -1])
def test_wave_delay_found(direction):
    s_all, length = _wave_scene(direction=direction)
    found = wave_delay(s_all, length=length, max_lag=200, smooth=50)
    assert abs(found - 100) <= 5


@pytest.mark.parametrize("direction", [1, -1])
def test_fill_transfer_with_the_wave_delay_is_exact(direction):
    s_all, length = _wave_scene(direction=direction)
    p = 2
    has = np.ones(s_all.shape[0], dtype=bool)
    has[1000:1300] = False
    a, b = find_gaps(has)
    s_own = np.where(has, s_all[:, p], np.nan)
    kwargs = {"length": length, "velocity_width": 60, "vmax": 0.05}
    frames, sf, ok = fill_transfer(s_all, p, s_own, has, a, b, delay=100, weight=1.0, **kwargs)
    assert ok.all()
    assert np.abs(sf - s_all[frames, p]).max() < 1e-9
    # Without the delay, or with the own bridge mixed in, the speed wave is missed.
    _, sf0, _ = fill_transfer(s_all, p, s_own, has, a, b, delay=0, weight=1.0, **kwargs)
    assert np.abs(sf0 - s_all[frames, p]).max() > 0.005
    _, sf_est, _ = fill_transfer(s_all, p, s_own, has, a, b, weight=1.0, **kwargs)
    assert np.abs(sf_est - s_all[frames, p]).max() < 0.01  # delay estimated


def test_fill_transfer_trial_end_uses_the_known_neighbour():
    s_all, length = _wave_scene()
    p, n = 2, s_all.shape[0]
    has = np.ones(n, dtype=bool)
    has[-200:] = False
    s_own = np.where(has, s_all[:, p], np.nan)
    frames, sf, ok = fill_transfer(
        s_all, p, s_own, has, np.array([n - 201]), np.array([n]),
        length=length, velocity_width=60, vmax=0.05, sides="before", delay=100, weight=1.0,
    )  # fmt: skip
    assert ok.all()
    assert np.array_equal(frames, np.arange(n - 200, n))
    # The leader (100 frames earlier) is known throughout: exact; the follower is
    # beyond the trial for the last 100 frames and left out there.
    assert np.abs(sf - s_all[frames, p]).max() < 1e-9
