"""Builders of small hand-made captures for the io tests (imported by the test modules)."""

from __future__ import annotations

import numpy as np

from crowdmocap.data import Capture


def make_capture(
    rng: np.random.Generator,
    *,
    n_frames: int = 50,
    n_points: int = 5,
    frame_rate: float = 100.0,
    labels: tuple[str, ...] | None = None,
    first_frame: int = 1,
    units: str = "mm",
    hole_share: float = 0.3,
) -> Capture:
    """A capture whose points hold random runs of samples (millimetre-scale coordinates)."""
    positions = rng.uniform(-3.0, 3.0, size=(n_frames, n_points, 3))
    # Remove random runs of samples so that points hold several fragments.
    hidden = np.zeros((n_frames, n_points), dtype=bool)
    for point in range(n_points):
        for _ in range(int(hole_share * n_frames / 5)):
            start = int(rng.integers(0, n_frames))
            hidden[start : start + int(rng.integers(1, 8)), point] = True
    positions[hidden] = np.nan
    labels = labels or tuple(f"*{k}" for k in range(n_points))
    return Capture.from_dense(
        positions, labels, frame_rate, first_frame=first_frame, units=units, source="test"
    )
