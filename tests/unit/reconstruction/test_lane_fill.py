"""Gap bridging along the lane: ``s``, ``d`` and ``z`` in gaps and at the trial ends."""

import numpy as np
import pytest

from crowdmocap.errors import ConfigError
from crowdmocap.reconstruction.gaps import find_gaps
from crowdmocap.reconstruction.lane_fill import extend_ends, fill_lane

from .test_kriging import FR, _sway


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
