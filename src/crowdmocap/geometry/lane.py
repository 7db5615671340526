"""Lane shapes and the transform from the input frame to the lane frame.

The *lane frame* has its origin at the lane centre, z up and z = 0 on the floor.
Lane coordinates are ``s`` (metres along the centre line, increasing
counter-clockwise seen from above, in ``[0, length)``) and ``d`` (metres across it,
positive away from the lane centre, i.e. outwards). For a circle of radius ``R``,
``s = R * theta`` and ``d = r - R``: the paper's cylindrical coordinates.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from crowdmocap.errors import InvalidDataError

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Alignment:
    """Rigid transform from the input frame (metres) to the lane frame.

    ``lane_frame = rotation @ input + translation``.

    Parameters
    ----------
    rotation
        ``(3, 3)`` proper rotation matrix.
    translation
        ``(3,)`` translation in metres.
    """

    rotation: FloatArray
    translation: FloatArray

    def __post_init__(self) -> None:
        rotation = np.asarray(self.rotation, dtype=np.float64)
        translation = np.asarray(self.translation, dtype=np.float64)
        if rotation.shape != (3, 3) or translation.shape != (3,):
            raise InvalidDataError(
                "Expected a (3, 3) rotation and a (3,) translation, but got "
                f"{rotation.shape} and {translation.shape}."
            )
        if not np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-9) or not np.isclose(
            np.linalg.det(rotation), 1.0, atol=1e-9
        ):
            raise InvalidDataError("Expected a proper rotation matrix (orthonormal, det +1).")
        object.__setattr__(self, "rotation", rotation)
        object.__setattr__(self, "translation", translation)

    @classmethod
    def identity(cls) -> Alignment:
        """Return the identity transform."""
        return cls(np.eye(3), np.zeros(3))

    def apply(self, points: FloatArray) -> FloatArray:
        """Map ``(..., 3)`` input points (metres) into the lane frame."""
        return np.asarray(points, dtype=np.float64) @ self.rotation.T + self.translation

    def invert(self, points: FloatArray) -> FloatArray:
        """Map ``(..., 3)`` lane-frame points back to the input frame (metres)."""
        return (np.asarray(points, dtype=np.float64) - self.translation) @ self.rotation

    def compose(self, other: Alignment) -> Alignment:
        """Return the transform ``other`` applied after ``self``."""
        return Alignment(
            other.rotation @ self.rotation, other.rotation @ self.translation + other.translation
        )

    def tilt_deg(self) -> float:
        """Angle in degrees between the input's z axis and the lane frame's z axis."""
        cos = np.clip(self.rotation[2, 2], -1.0, 1.0)
        return float(np.degrees(np.arccos(cos)))

    def to_dict(self) -> dict[str, object]:
        """Return the JSON form used by ``alignment.json``."""
        return {
            "rotation": self.rotation.tolist(),
            "translation": self.translation.tolist(),
        }


class Lane(ABC):
    """A closed lane in the horizontal plane of the lane frame, centred on the origin."""

    #: Short name of the shape (``"circle"``, ``"oval"``).
    kind: str

    @property
    @abstractmethod
    def length(self) -> float:
        """Length of the centre line in metres."""

    @abstractmethod
    def to_lane(self, xy: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Map ``(..., 2)`` lane-frame positions to ``(s, d)``, ``s`` in ``[0, length)``."""

    @abstractmethod
    def from_lane(self, s: FloatArray, d: FloatArray) -> FloatArray:
        """Map lane coordinates back to ``(..., 2)`` positions; ``s`` may be unwrapped."""

    @abstractmethod
    def tangent(self, s: FloatArray) -> FloatArray:
        """Unit tangent ``(..., 2)`` in the direction of increasing ``s``."""

    @abstractmethod
    def to_dict(self) -> dict[str, object]:
        """Return a JSON-ready description of the lane."""

    def unwrap(self, s: FloatArray, axis: int = 0) -> FloatArray:
        """Unwrap a time series of ``s`` so that it is continuous along ``axis``.

        Jumps larger than half the lane length are taken as crossings of ``s = 0``.
        NaN entries are skipped: the series is continued across them.
        """
        s = np.asarray(s, dtype=np.float64)
        moved = np.moveaxis(s, axis, 0)
        out = np.full_like(moved, np.nan)
        flat = moved.reshape(moved.shape[0], -1)
        flat_out = out.reshape(out.shape[0], -1)
        for column in range(flat.shape[1]):
            rows = np.flatnonzero(np.isfinite(flat[:, column]))
            if rows.size:
                flat_out[rows, column] = np.unwrap(
                    flat[rows, column], period=self.length, discont=self.length / 2
                )
        return np.moveaxis(out, 0, axis)


@dataclass(frozen=True)
class CircleLane(Lane):
    """A ring-shaped lane: a circle of radius ``radius`` centred on the origin.

    Parameters
    ----------
    radius
        Radius of the lane's centre line in metres.
    """

    radius: float
    kind = "circle"

    def __post_init__(self) -> None:
        if not np.isfinite(self.radius) or self.radius <= 0:
            raise InvalidDataError(
                f"Expected a positive lane radius, but got {self.radius}.",
                hint="give the radius in metres",
            )

    @property
    def length(self) -> float:
        """Circumference in metres."""
        return float(2 * np.pi * self.radius)

    def to_lane(self, xy: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Return ``(R * theta, r - R)`` with ``theta`` in ``[0, 2 pi)``."""
        xy = np.asarray(xy, dtype=np.float64)
        theta = np.mod(np.arctan2(xy[..., 1], xy[..., 0]), 2 * np.pi)
        r = np.hypot(xy[..., 0], xy[..., 1])
        return self.radius * theta, r - self.radius

    def from_lane(self, s: FloatArray, d: FloatArray) -> FloatArray:
        """Return positions at angle ``s / R`` and radius ``R + d``."""
        theta = np.asarray(s, dtype=np.float64) / self.radius
        r = self.radius + np.asarray(d, dtype=np.float64)
        return np.stack((r * np.cos(theta), r * np.sin(theta)), axis=-1)

    def tangent(self, s: FloatArray) -> FloatArray:
        """Counter-clockwise unit tangent."""
        theta = np.asarray(s, dtype=np.float64) / self.radius
        return np.stack((-np.sin(theta), np.cos(theta)), axis=-1)

    def to_dict(self) -> dict[str, object]:
        """Return ``{"kind": "circle", "radius": R}``."""
        return {"kind": self.kind, "radius": float(self.radius)}
