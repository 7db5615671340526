"""Options of the position estimation."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, kw_only=True)
class EstimationOptions:
    """Parameters of the position estimation (paper section 3.3 and 4.1).

    Parameters
    ----------
    t0_s
        Initial window duration and increment of the adaptive window (paper 0.1 s).
    n_coefficients
        ``(N1, N2, N3)``: polynomial coefficients in x, y and z (paper 2, 2, 1).
    min_samples_factor
        The window grows until it holds ``factor * max(N_k)`` measurements (paper 10).
    long_gap_s
        Gaps longer than this use lane neighbours (paper 2 s).
    orientation
        ``"lane"`` (direction of the lane, the paper) or ``"velocity"``.
    """

    t0_s: float = 0.1
    n_coefficients: tuple[int, int, int] = (2, 2, 1)
    min_samples_factor: int = 10
    long_gap_s: float = 2.0
    orientation: str = "lane"
