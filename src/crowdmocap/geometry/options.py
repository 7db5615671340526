"""Options of the floor alignment and lane fit."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, kw_only=True)
class LaneOptions:
    """How the floor is levelled and the lane is found.

    Parameters
    ----------
    shape
        ``"auto"`` (fit both and keep the better), ``"circle"`` or ``"oval"``.
    center
        Lane centre ``(x, y)`` in metres in the levelled input frame, or None to fit.
    radius
        Circle radius, or the end radius of an oval, in metres; None to fit.
    straight_length
        Length of each straight of an oval in metres; None to fit.
    floor
        ``"robust"`` (default: levels the floor to within 0.05 degrees) or
        ``"regression"`` (the paper's single plane regression through all samples).
    """

    shape: str = "auto"
    center: tuple[float, float] | None = None
    radius: float | None = None
    straight_length: float | None = None
    floor: str = "robust"
