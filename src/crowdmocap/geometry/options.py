"""Options of the floor alignment and lane fit."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

from crowdmocap.errors import ConfigError

#: Accepted values of :attr:`LaneOptions.shape`.
SHAPES: Final[tuple[str, ...]] = ("auto", "circle", "oval")
#: Accepted values of :attr:`LaneOptions.floor`.
FLOOR_METHODS: Final[tuple[str, ...]] = ("robust", "regression")
#: Accepted values of :attr:`LaneOptions.floor_height`.
FLOOR_HEIGHTS: Final[tuple[str, ...]] = ("auto", "origin", "head")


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
    floor_height
        Where ``z = 0`` is put, since no sample lies on the floor: ``"origin"``, the
        floor passes through the origin of the input frame (capture software sets its
        origin on the floor when the volume is calibrated with an L-frame); ``"head"``,
        the median level of the head markers (the top quarter of the samples) is put at
        ``head_height``; ``"auto"`` (default), ``"origin"`` unless it leaves the median
        marker height outside ``[0.8, 2.2]`` m, then ``"head"``.
    head_height
        Assumed median head-marker height above the floor in metres (``"head"`` rule).
    max_samples
        At most this many samples (taken evenly) are used by each fit, for speed.
    """

    shape: str = "auto"
    center: tuple[float, float] | None = None
    radius: float | None = None
    straight_length: float | None = None
    floor: str = "robust"
    floor_height: str = "auto"
    head_height: float = 1.70
    max_samples: int = 200_000

    def __post_init__(self) -> None:
        for name, value, allowed in (
            ("shape", self.shape, SHAPES),
            ("floor", self.floor, FLOOR_METHODS),
            ("floor_height", self.floor_height, FLOOR_HEIGHTS),
        ):
            if value not in allowed:
                raise ConfigError(
                    f"Expected lane.{name} to be one of {', '.join(allowed)}, but got {value!r}."
                )
        if self.radius is not None and not self.radius > 0:
            raise ConfigError(f"Expected lane.radius > 0 (metres), but got {self.radius}.")
        if self.straight_length is not None and not self.straight_length >= 0:
            raise ConfigError(
                f"Expected lane.straight_length >= 0 (metres), but got {self.straight_length}."
            )
        if self.shape == "circle" and self.straight_length:
            raise ConfigError(
                "A circle lane has no straights, but lane.straight_length = "
                f"{self.straight_length} was given.",
                hint='set lane.shape = "oval" or drop lane.straight_length',
            )
        if self.center is not None and len(self.center) != 2:
            raise ConfigError(f"Expected lane.center = [x, y], but got {self.center!r}.")
        if not 0 < self.head_height < 3:
            raise ConfigError(
                f"Expected lane.head_height in metres (0, 3), but got {self.head_height}."
            )
        if self.max_samples < 100:
            raise ConfigError(f"Expected lane.max_samples >= 100, but got {self.max_samples}.")
