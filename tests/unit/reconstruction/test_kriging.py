"""Kriging across gaps: the autocovariance and the universal kriging predictor."""

import numpy as np
import pytest

from crowdmocap.reconstruction.gaps import find_gaps
from crowdmocap.reconstruction.kriging import autocovariance, krige_gaps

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
