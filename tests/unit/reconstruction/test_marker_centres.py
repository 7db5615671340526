"""The subset weights and sparse anchor sums of :mod:`crowdmocap.reconstruction.marker_centres`."""

from __future__ import annotations

import numpy as np
import pytest

from crowdmocap.reconstruction._windows import WindowSums
from crowdmocap.reconstruction.marker_centres import (
    _AnchorSums,
    _min_variance,
    _weights_from_moments,
)


def test_anchor_sums_fit_bit_for_bit_as_full_window_sums(rng: np.random.Generator) -> None:
    n = 900
    series = []
    for fraction in (0.3, 0.05, 0.9):
        anchor = rng.random(n) < fraction
        anchor[:5] = False  # data starting late, and windows reaching past both ends
        at = np.flatnonzero(anchor)
        series.append((anchor, at, rng.normal(size=(at.size, 2))))
    sparse = _AnchorSums([(at, value) for _, at, value in series])
    centre = rng.integers(-20, n + 20, size=400)
    for k, (anchor, at, value) in enumerate(series):
        full_value = np.zeros((n, 2))
        full_value[at] = value
        full = WindowSums(anchor.astype(np.float64), full_value)
        for half, n_coef in ((3, 2), (40, 1), (0, 2)):
            lo, hi = centre - half, centre + half
            expected = full.fit(lo, hi, centre.astype(np.float64), n_coef)
            first, last = sparse.windows(k, at, lo, hi)
            got = sparse.fit(first, last, centre.astype(np.float64), n_coef)
            for e, g in zip(expected, got, strict=True):
                np.testing.assert_array_equal(g, e)
                assert g.tobytes() == e.tobytes()


def _correlated(rho: float, sd: tuple[float, float, float]) -> np.ndarray:
    """Error moments of three markers, the first two correlated by ``rho``."""
    corr = np.array([[1.0, rho, 0.0], [rho, 1.0, 0.0], [0.0, 0.0, 1.0]])
    return corr * np.outer(sd, sd)


def test_min_variance_weights_extrapolate_only_a_little(rng: np.random.Generator) -> None:
    """Two markers whose errors are correlated, a third independent.

    At 0.9 the optimum ``C^-1 1`` gives the noisier of the pair -0.34: kept as it is.
    At 0.98 it gives -1.95 and +2.92, beyond ``WEIGHT_RANGE``: the best non-negative
    weights are taken instead (no weighting sampled on the simplex does better).
    """
    moments = _correlated(0.9, (0.01, 0.03, 0.02))
    free = np.linalg.solve(moments, np.ones(3))
    np.testing.assert_allclose(_min_variance(moments), free / free.sum())
    assert _min_variance(moments)[1] == pytest.approx(-0.338, abs=1e-3)
    moments = _correlated(0.98, (0.01, 0.012, 0.05))
    w = _min_variance(moments)
    assert w.min() >= 0
    assert w.sum() == pytest.approx(1.0)
    samples = rng.dirichlet(np.ones(3), size=5000)
    variances = np.einsum("ki,ij,kj->k", samples, moments, samples)
    assert w @ moments @ w <= variances.min() + 1e-12
    # Independent errors: the inverse-variance weights.
    sd = np.array([0.01, 0.03, 0.02])
    np.testing.assert_allclose(_min_variance(np.diag(sd**2)), sd**-2 / np.sum(sd**-2))


def test_moments_that_are_no_covariance_give_equal_weights() -> None:
    """Moments measured from pooled pair differences may have a negative eigenvalue
    (a negative variance for the head): a subset whose optimum then extrapolates
    beyond ``WEIGHT_RANGE`` (H, R, N: -1.04 on the head) is weighed equally, and the
    full set always is."""
    moments = np.diag([-1e-4, 4e-4, 1e-4, 1e-4])
    table = _weights_from_moments(moments)
    np.testing.assert_allclose(table[0b0011][:2], [0.5, 0.5])
    np.testing.assert_allclose(table[0b1101], [1 / 3, 0.0, 1 / 3, 1 / 3])
    np.testing.assert_allclose(table[0b1111], 0.25)
    # Without the head: inverse variances (L four times noisier than R and N).
    np.testing.assert_allclose(table[0b1110], [0.0, 1 / 9, 4 / 9, 4 / 9], atol=1e-3)
