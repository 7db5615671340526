import numpy as np

from crowdmocap.reconstruction._windows import WindowSums
from crowdmocap.reconstruction.paper_fit import _cone_dilation, adaptive_half_width


def test_window_fit_matches_polyfit(rng):
    n = 500
    weight = (rng.random(n) < 0.6).astype(float) * rng.integers(1, 4, n)
    y = rng.normal(size=(n, 2)).cumsum(axis=0)
    sums = WindowSums(weight, weight[:, None] * y)
    lo = rng.integers(0, n - 40, 30)
    hi = lo + rng.integers(10, 40, 30)
    centre = (lo + hi) / 2 + rng.uniform(-3, 3, 30)
    value, slope, count = sums.fit(lo, hi, centre, (2, 1))
    for k in range(30):
        f = np.arange(lo[k], hi[k] + 1)
        w = weight[f]
        if (w > 0).sum() < 2:
            continue
        coef = np.polyfit(f[w > 0] - centre[k], y[f[w > 0], 0], 1, w=np.sqrt(w[w > 0]))
        assert np.isclose(value[k, 0], coef[1], atol=1e-8)
        assert np.isclose(slope[k, 0], coef[0], atol=1e-8)
        assert np.isclose(value[k, 1], np.average(y[f, 1], weights=w), atol=1e-8)
        assert count[k] == w.sum()


def test_cone_dilation_is_smallest_one_lipschitz_bound():
    half = np.array([1, 1, 6, 1, 1, 1, 1, 3, 1])
    out = _cone_dilation(half)
    assert np.all(out >= half)
    assert np.all(np.abs(np.diff(out)) <= 1)
    assert out.tolist() == [4, 5, 6, 5, 4, 3, 2, 3, 2]


def test_adaptive_window_needs_count_and_both_sides():
    count = np.zeros(200)
    count[:60] = 4
    count[140:] = 4  # a gap of 80 frames
    half, ok = adaptive_half_width(count, step=10, min_count=20, max_steps=30)
    assert ok.all()
    # In the middle of the gap the window must reach both sides: half >= 40.
    assert half[100] >= 40
    assert np.all(np.abs(np.diff(half)) <= 1)
    # The gap left to the neighbours: the data keep their own small windows
    # (10 frames hold 4 * 11 >= 20 measurements).
    gap = count == 0
    half, ok = adaptive_half_width(count, step=10, min_count=20, max_steps=30, mask=~gap)
    assert np.all(half[gap] == -1)
    assert not ok[gap].any()
    assert half[30] == 5
