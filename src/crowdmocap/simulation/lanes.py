"""Lane shapes of the simulated scenes.

The circle is :class:`crowdmocap.geometry.CircleLane`. The oval is
``crowdmocap.geometry.OvalLane`` when the geometry package provides it, otherwise
:class:`SimOvalLane`, a minimal description with the same interface: two straights
along the x axis at ``y = +-end_radius``, joined by half circles centred on
``(+-straight_length / 2, 0)``. ``s = 0`` is the rightmost point ``(L/2 + R, 0)`` and
``s`` grows counter-clockwise; ``d`` is the distance to the segment joining the two
centres minus the end radius (positive outwards).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any, cast

import numpy as np

from crowdmocap.errors import InvalidDataError
from crowdmocap.geometry.lane import CircleLane, FloatArray, Lane

__all__ = ["SimOvalLane", "make_lane"]


@dataclass(frozen=True)
class SimOvalLane(Lane):
    """A closed oval: two straights along x joined by two half circles.

    Parameters
    ----------
    straight_length
        Length of each straight in metres.
    radius
        Radius of the two ends in metres.
    """

    straight_length: float
    radius: float
    kind = "oval"

    def __post_init__(self) -> None:
        if not (np.isfinite(self.straight_length) and self.straight_length >= 0):
            raise InvalidDataError(f"Expected straight_length >= 0, got {self.straight_length}.")
        if not (np.isfinite(self.radius) and self.radius > 0):
            raise InvalidDataError(f"Expected a positive end radius, got {self.radius}.")

    @property
    def length(self) -> float:
        """Length of the centre line in metres."""
        return float(2 * self.straight_length + 2 * np.pi * self.radius)

    def _marks(self) -> tuple[float, float, float, float]:
        half, r = self.straight_length / 2, self.radius
        s1 = r * np.pi / 2  # top-right end of the right arc
        s2 = s1 + self.straight_length  # top-left
        s3 = s2 + r * np.pi  # bottom-left
        s4 = s3 + self.straight_length  # bottom-right
        del half
        return s1, s2, s3, s4

    def to_lane(self, xy: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Map ``(..., 2)`` positions to ``(s, d)``."""
        xy = np.asarray(xy, dtype=np.float64)
        x, y = xy[..., 0], xy[..., 1]
        half, r = self.straight_length / 2, self.radius
        s1, s2, s3, _ = self._marks()
        px = np.clip(x, -half, half)
        d = np.hypot(x - px, y) - r
        right = np.mod(r * np.arctan2(y, x - half), self.length)
        left = s2 + r * (np.mod(np.arctan2(y, x + half), 2 * np.pi) - np.pi / 2)
        middle = np.where(y >= 0, s1 + (half - x), s3 + (x + half))
        s = np.where(x > half, right, np.where(x < -half, left, middle))
        return np.mod(s, self.length), d

    def from_lane(self, s: FloatArray, d: FloatArray) -> FloatArray:
        """Map lane coordinates to ``(..., 2)`` positions; ``s`` may be unwrapped."""
        s = np.mod(np.asarray(s, dtype=np.float64), self.length)
        d = np.asarray(d, dtype=np.float64)
        s, d = np.broadcast_arrays(s, d)
        half, r = self.straight_length / 2, self.radius
        s1, s2, s3, s4 = self._marks()
        rr = r + d
        phi_right = np.where(s < s1, s / r, (s - self.length) / r)
        phi_left = np.pi / 2 + (s - s2) / r
        x = np.select(
            [(s < s1) | (s >= s4), s < s2, s < s3],
            [half + rr * np.cos(phi_right), half - (s - s1), -half + rr * np.cos(phi_left)],
            default=-half + (s - s3),
        )
        y = np.select(
            [(s < s1) | (s >= s4), s < s2, s < s3],
            [rr * np.sin(phi_right), rr, rr * np.sin(phi_left)],
            default=-rr,
        )
        return np.stack((x, y), axis=-1)

    def tangent(self, s: FloatArray) -> FloatArray:
        """Unit tangent in the direction of increasing ``s`` (counter-clockwise)."""
        s = np.mod(np.asarray(s, dtype=np.float64), self.length)
        r = self.radius
        s1, s2, s3, s4 = self._marks()
        phi_right = np.where(s < s1, s / r, (s - self.length) / r)
        phi_left = np.pi / 2 + (s - s2) / r
        arc_r, arc_l = (s < s1) | (s >= s4), (s >= s2) & (s < s3)
        phi = np.where(arc_r, phi_right, phi_left)
        tx = np.where(arc_r | arc_l, -np.sin(phi), np.where(s < s2, -1.0, 1.0))
        ty = np.where(arc_r | arc_l, np.cos(phi), 0.0)
        return np.stack((tx, ty), axis=-1)

    def to_dict(self) -> dict[str, object]:
        """Return ``{"kind": "oval", "straight_length": L, "radius": R, ...}``."""
        return {
            "kind": self.kind,
            "straight_length": float(self.straight_length),
            "radius": float(self.radius),
            "axis": "x",
            "center": [0.0, 0.0],
            "s_origin": "rightmost point (L/2 + R, 0), s counter-clockwise",
        }


def _geometry_oval(straight_length: float, radius: float) -> Lane | None:
    """Build ``crowdmocap.geometry.OvalLane`` when it exists and its fields are known."""
    oval_lane: Any = getattr(importlib.import_module("crowdmocap.geometry"), "OvalLane", None)
    declared: Any = getattr(oval_lane, "__dataclass_fields__", None)
    if oval_lane is None or not isinstance(declared, dict):
        return None
    names = {name for name, f in declared.items() if getattr(f, "init", False)}
    kwargs: dict[str, float] = {}
    for name in ("straight_length", "straight_length_m", "straight"):
        if name in names:
            kwargs[name] = straight_length
    for name in ("radius", "end_radius", "radius_m", "end_radius_m"):
        if name in names:
            kwargs[name] = radius
    try:
        lane = oval_lane(**kwargs)
    except (TypeError, ValueError):
        return None
    # Keep it only when it agrees with the simulator's convention (straights along x).
    probe = SimOvalLane(straight_length, radius)
    try:
        _, d = lane.to_lane(np.array([[0.0, radius], [straight_length / 2 + radius, 0.0]]))
    except (TypeError, ValueError):
        return None
    if not np.allclose(d, 0.0, atol=1e-9) or not np.isclose(lane.length, probe.length):
        return None
    return cast(Lane, lane)


def make_lane(kind: str, *, radius: float, straight_length: float, end_radius: float) -> Lane:
    """Return the true lane of a scene (the lane frame's centre line)."""
    if kind == "circle":
        return CircleLane(radius)
    return _geometry_oval(straight_length, end_radius) or SimOvalLane(straight_length, end_radius)
