"""The sparse anchor sums of :mod:`crowdmocap.reconstruction.marker_centres`."""

from __future__ import annotations

import numpy as np

from crowdmocap.reconstruction._windows import WindowSums
from crowdmocap.reconstruction.marker_centres import _AnchorSums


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
