"""Gap bridging along the lane: kriging of ``d``, the wave delay, the delayed transfer."""

import numpy as np
import pytest

from crowdmocap.errors import ConfigError
from crowdmocap.reconstruction.lane_fill import (
    autocovariance,
    extend_ends,
    fill_lane,
    fill_transfer,
    find_gaps,
    krige_gaps,
    wave_delay,
)

FR = 100.0


def _sway(n: int, period_s: float = 2.0, amplitude: float = 0.04, phase: float = 0.3):
    t = np.arange(n) / FR
    return amplitude * np.sin(2 * np.pi * t / period_s + phase)


def test_autocovariance_of_a_sinusoid_and_positive_definite():
    n = 4000
    x = _sway(n, period_s=2.0, amplitude=0.05)
    acf = autocovariance(x, 600)
    assert acf[0] == pytest.approx(np.mean((x - x.mean()) ** 2), rel=1e-9)
    lags = np.array([0, 50, 100, 200, 400])
    expected = 0.05**2 / 2 * np.cos(2 * np.pi * lags / 200) * (1 - lags / n)
    assert np.allclose(acf[lags], expected, atol=2e-5)
    toeplitz = acf[np.abs(np.arange(300)[:, None] - np.arange(300)[None, :])]
    assert np.linalg.eigvalsh(toeplitz).min() > -1e-10
    assert np.all(autocovariance(x[:10], 20)[10:] == 0)


def test_krige_gaps_follows_a_sway_a_line_cannot():
    n = 3000
    d = 0.1 + _sway(n)
    has = np.ones(n, dtype=bool)
    for lo, hi in ((500, 700), (1200, 1350), (2000, 2260)):
        has[lo:hi] = False
    a, b = find_gaps(has)
    covariance = autocovariance(d, 2000)
    frames, values = krige_gaps(
        np.where(has, d, np.nan), has, a, b, covariance, window=200, step=5, noise=1e-4
    )
    assert np.array_equal(frames, np.flatnonzero(~has))
    assert np.abs(values - d[frames]).max() < 2e-3
    straight = np.interp(frames, np.flatnonzero(has), d[has])
    assert np.abs(straight - d[frames]).max() > 0.03


def test_krige_gaps_reproduces_a_line_and_joins_the_boundaries():
    n = 800
    y = 0.5 - 0.002 * np.arange(n)
    has = np.ones(n, dtype=bool)
    has[300:450] = False
    a, b = find_gaps(has)
    zero = np.zeros(10)  # no covariance: the trend fit alone
    frames, values = krige_gaps(y, has, a, b, zero, window=100, step=7, noise=0.01, relax=5.0)
    assert np.allclose(values, y[frames], atol=1e-9)


def test_krige_gaps_one_sided_relaxes_to_the_mean():
    n = 3000
    d = 0.2 + _sway(n)
    has = np.zeros(n, dtype=bool)
    has[:1000] = True
    covariance = autocovariance(d[:1000], 2500)
    frames, values = krige_gaps(
        d, has, np.array([999]), np.array([n]), covariance,
        window=400, step=5, noise=1e-3, trend=False,
    )  # fmt: skip
    assert frames[0] == 1000
    assert frames[-1] == n - 1
    assert abs(values[0] - d[1000]) < 3e-3  # the sway goes on at first
    assert abs(values[-1] - d[600:1000].mean()) < 0.01  # far away: the window mean


@pytest.mark.parametrize("across", ["krige", "linear"])
def test_fill_lane_across_methods(across):
    n = 3000
    s = 1.0 * np.arange(n) / FR
    d = 0.05 + _sway(n, period_s=1.8)
    z = np.full(n, 1.3)
    has = np.ones(n, dtype=bool)
    has[800:950] = has[1800:1990] = False
    a, b = find_gaps(has)
    frames, sf, df, zf = fill_lane(
        np.where(has, s, np.nan), np.where(has, d, np.nan), np.where(has, z, np.nan), has, a, b,
        velocity_width=60, level_width=55, relax=15.0, vmax=0.03, across=across,
    )  # fmt: skip
    assert np.allclose(sf, s[frames], atol=1e-9)
    assert np.allclose(zf, 1.3)
    error = np.abs(df - d[frames]).max()
    assert error < 0.005 if across == "krige" else error > 0.03


def test_fill_lane_along_krige_follows_the_gait_surge_in_short_gaps():
    """``s`` with a step-to-step surge: kriged in short gaps, Hermite from a window on."""
    n = 3000
    s = 0.8 * np.arange(n) / FR + 0.02 * np.sin(2 * np.pi * np.arange(n) / 60)
    d = z = np.zeros(n)
    has = np.ones(n, dtype=bool)
    has[500:540] = has[1500:1545] = has[2200:2700] = False
    a, b = find_gaps(has)
    out = {}
    for along in ("krige", "hermite"):
        frames, sf, _, _ = fill_lane(
            np.where(has, s, np.nan), d, z, has, a, b,
            velocity_width=60, level_width=55, relax=15.0, vmax=0.03, along=along,
        )  # fmt: skip
        out[along] = np.abs(sf - s[frames])
    short = frames < 2000
    assert out["krige"][short].max() < 0.25 * out["hermite"][short].max()
    assert np.array_equal(out["krige"][~short], out["hermite"][~short])  # a long gap


def test_fill_lane_and_extend_ends_reject_an_unknown_method():
    has = np.ones(10, dtype=bool)
    has[4] = False
    x = np.where(has, np.arange(10.0), np.nan)
    a, b = find_gaps(has)
    for wrong in ({"across": "spline"}, {"along": "spline"}):
        with pytest.raises(ConfigError, match="along"):
            fill_lane(
                x, x, x, has, a, b, velocity_width=2, level_width=2, relax=1.0, vmax=1.0, **wrong
            )
    with pytest.raises(ConfigError, match="across"):
        extend_ends(x, x, x, has, velocity_width=2, level_width=2, relax=1.0, vmax=1.0, across="x")


def test_extend_ends_kriged_across_stays_near_the_data():
    n = 2000
    s = np.arange(n) / FR
    d = 0.1 + _sway(n)
    has = np.zeros(n, dtype=bool)
    has[200:1700] = True
    nan = np.where(has, 1.0, np.nan)
    frames, _, df, _ = extend_ends(
        s * nan, d * nan, nan, has, velocity_width=60, level_width=55, relax=15.0, vmax=0.03
    )
    assert np.array_equal(frames, np.flatnonzero(~has))
    near = (frames >= 150) & (frames < 1750)  # within half a second of the data
    assert np.abs(df[near] - d[frames[near]]).max() < 0.01
    assert np.abs(df - 0.1).max() < 0.05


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
