"""Lane shapes and the transform from the input frame to the lane frame.

The *lane frame* has its origin at the lane centre, z up and z = 0 on the floor.
Lane coordinates are ``s`` (metres along the centre line, increasing
counter-clockwise seen from above, in ``[0, length)``) and ``d`` (metres across it,
positive away from the lane centre, i.e. outwards). For a circle of radius ``R``,
``s = R * theta`` and ``d = r - R``: the paper's cylindrical coordinates.

Two shapes are provided: :class:`CircleLane` (the paper's ring) and :class:`OvalLane`
(a stadium: two straights joined by half circles, as in the Jülich single-file
experiments). :func:`lane_from_dict` rebuilds either from its ``to_dict`` form.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from crowdmocap.errors import InvalidDataError

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: Rows multiplied at once by :func:`_times`. numpy hands a product to BLAS, and
#: OpenBLAS shares one above about 260,000 multiply-adds between threads, which wait
#: for each other on a busy machine: the 421,305 samples of a 16-person minute took
#: 0.17 s instead of 5 ms on two cores beside another job. Blocks of 4,096 rows stay
#: on one thread, and each row is computed as in one product (same values).
_ROWS_PER_PRODUCT = 4096


def _times(points: FloatArray, matrix: FloatArray) -> FloatArray:
    """``points @ matrix`` for ``(..., 3)`` points, a C-contiguous table in row blocks."""
    if points.ndim != 2 or points.shape[0] <= _ROWS_PER_PRODUCT or not points.flags.c_contiguous:
        return np.asarray(points @ matrix, dtype=np.float64)
    out = np.empty((points.shape[0], matrix.shape[1]))
    for begin in range(0, points.shape[0], _ROWS_PER_PRODUCT):
        block = slice(begin, begin + _ROWS_PER_PRODUCT)
        np.matmul(points[block], matrix, out=out[block])
    return out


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
        return _times(np.asarray(points, dtype=np.float64), self.rotation.T) + self.translation

    def invert(self, points: FloatArray) -> FloatArray:
        """Map ``(..., 3)`` lane-frame points back to the input frame (metres)."""
        return _times(np.asarray(points, dtype=np.float64) - self.translation, self.rotation)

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

    @property
    def mean_radius(self) -> float:
        """Radius of the circle of the same length, ``length / (2 pi)``, in metres.

        For a circle this is its radius; for an oval it turns ``s`` into a
        pseudo-angle ``theta = s / mean_radius`` in ``[0, 2 pi)``.
        """
        return float(self.length / (2 * np.pi))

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


@dataclass(frozen=True)
class OvalLane(Lane):
    """A closed oval lane (a stadium) centred on the origin.

    Two straights of length ``straight_length``, parallel to the x axis at
    ``y = +radius`` and ``y = -radius``, are joined by half circles of radius
    ``radius`` centred on ``(+straight_length / 2, 0)`` and ``(-straight_length / 2, 0)``.

    ``s = 0`` is the rightmost point of the centre line, ``(straight_length / 2 + radius,
    0)`` on the positive x axis, as for :class:`CircleLane`; ``s`` then grows
    counter-clockwise: the upper quarter of the right half circle, the upper straight
    (walked towards -x), the left half circle, the lower straight (towards +x) and the
    lower quarter of the right half circle. With ``straight_length = 0`` the lane is the
    circle of radius ``radius`` and ``(s, d)`` equal those of :class:`CircleLane`.

    ``d`` is the signed distance to the centre line (positive outwards); it is the
    exact distance to the nearest point of the centre line for every point with
    ``d > -radius``.

    Parameters
    ----------
    straight_length
        Length of each straight in metres (``>= 0``).
    radius
        Radius of the half circles' centre line in metres.
    """

    straight_length: float
    radius: float
    kind = "oval"

    def __post_init__(self) -> None:
        if not np.isfinite(self.radius) or self.radius <= 0:
            raise InvalidDataError(
                f"Expected a positive oval end radius, but got {self.radius}.",
                hint="give the radius of the half circles in metres",
            )
        if not np.isfinite(self.straight_length) or self.straight_length < 0:
            raise InvalidDataError(
                f"Expected a straight length >= 0, but got {self.straight_length}.",
                hint="give the length of each straight in metres (0 for a circle)",
            )
        object.__setattr__(self, "radius", float(self.radius))
        object.__setattr__(self, "straight_length", float(self.straight_length))

    # Cumulative s at the end of each piece: right upper quarter, top straight,
    # left half circle, bottom straight (the lower right quarter ends at length).
    def _breaks(self) -> tuple[float, float, float, float]:
        quarter = 0.5 * np.pi * self.radius
        s1 = quarter
        s2 = s1 + self.straight_length
        s3 = s2 + 2 * quarter
        s4 = s3 + self.straight_length
        return float(s1), float(s2), float(s3), float(s4)

    @property
    def length(self) -> float:
        """Length of the centre line, ``2 * straight_length + 2 pi radius``, in metres."""
        return float(2 * self.straight_length + 2 * np.pi * self.radius)

    def to_lane(self, xy: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Return ``(s, d)`` of ``(..., 2)`` positions, ``s`` in ``[0, length)``."""
        xy = np.asarray(xy, dtype=np.float64)
        x, y = xy[..., 0], xy[..., 1]
        half = 0.5 * self.straight_length
        radius = self.radius
        length = self.length
        s1, s2, s3, _ = self._breaks()
        right = x > half
        left = x < -half
        # Arcs: angle about the centre of the nearer half circle.
        cx = np.where(left, -half, half)
        rho = np.hypot(x - cx, y)
        phi = np.arctan2(y, x - cx)
        s_right = np.mod(radius * phi, length)
        s_left = s2 + radius * (np.mod(phi, 2 * np.pi) - 0.5 * np.pi)
        # Straights: the top one is walked towards -x, the bottom one towards +x.
        top = y >= 0
        s_mid = np.where(top, s1 + (half - x), s3 + (x + half))
        d_mid = np.abs(y) - radius
        s = np.where(right, s_right, np.where(left, s_left, s_mid))
        d = np.where(right | left, rho - radius, d_mid)
        s = np.where(s >= length, s - length, s)
        return s, d

    def _pieces(self, s: FloatArray) -> tuple[FloatArray, BoolArray, BoolArray, BoolArray]:
        """Wrapped ``s`` and masks of the four pieces (right arc, top, left arc, bottom)."""
        s = np.mod(np.asarray(s, dtype=np.float64), self.length)
        s1, s2, s3, s4 = self._breaks()
        right = (s < s1) | (s >= s4)
        top = (s >= s1) & (s < s2)
        left_arc = (s >= s2) & (s < s3)
        return s, right, top, left_arc

    def _phi(self, s: FloatArray, right: BoolArray) -> FloatArray:
        """Angle of a point on either half circle about that half circle's centre."""
        _, s2, _, s4 = self._breaks()
        phi_right = np.where(s >= s4, s - self.length, s) / self.radius
        phi_left = 0.5 * np.pi + (s - s2) / self.radius
        return np.where(right, phi_right, phi_left)

    def from_lane(self, s: FloatArray, d: FloatArray) -> FloatArray:
        """Return ``(..., 2)`` positions at ``(s, d)``; ``s`` may be unwrapped."""
        d = np.asarray(d, dtype=np.float64)
        s, right, top, left_arc = self._pieces(s)
        s, d = np.broadcast_arrays(s, d)
        s1, _, s3, _ = self._breaks()
        half = 0.5 * self.straight_length
        r = self.radius + d
        phi = self._phi(s, right)
        arc = right | left_arc
        cx = np.where(right, half, -half)
        x_arc = cx + r * np.cos(phi)
        y_arc = r * np.sin(phi)
        x_straight = np.where(top, half - (s - s1), -half + (s - s3))
        y_straight = np.where(top, r, -r)
        return np.stack(
            (np.where(arc, x_arc, x_straight), np.where(arc, y_arc, y_straight)), axis=-1
        )

    def tangent(self, s: FloatArray) -> FloatArray:
        """Counter-clockwise unit tangent at ``s`` (``s`` may be unwrapped)."""
        s, right, top, left_arc = self._pieces(s)
        phi = self._phi(s, right)
        arc = right | left_arc
        tx = np.where(arc, -np.sin(phi), np.where(top, -1.0, 1.0))
        ty = np.where(arc, np.cos(phi), 0.0)
        return np.stack((tx, ty), axis=-1)

    def to_dict(self) -> dict[str, object]:
        """Return ``{"kind": "oval", "straight_length": L, "radius": R}``."""
        return {
            "kind": self.kind,
            "straight_length": float(self.straight_length),
            "radius": float(self.radius),
        }


def lane_from_dict(description: dict[str, object]) -> Lane:
    """Rebuild a lane from the output of its ``to_dict``.

    Parameters
    ----------
    description
        ``{"kind": "circle", "radius": R}`` or
        ``{"kind": "oval", "straight_length": L, "radius": R}``; other keys are ignored.

    Returns
    -------
    Lane
        A :class:`CircleLane` or an :class:`OvalLane`.

    Raises
    ------
    InvalidDataError
        When the kind is unknown or a dimension is missing or not a number.
    """
    kind = description.get("kind")
    needed = {"circle": ("radius",), "oval": ("straight_length", "radius")}
    if kind not in needed:
        raise InvalidDataError(
            f"Expected a lane kind 'circle' or 'oval', but got {kind!r}.",
            hint="write the lane as CircleLane.to_dict() or OvalLane.to_dict() does",
        )
    values: dict[str, float] = {}
    for key in needed[str(kind)]:
        value = description.get(key)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise InvalidDataError(
                f"Expected a number for the {kind} lane's {key!r}, but got {value!r}.",
                hint="give lane dimensions in metres",
            )
        values[key] = float(value)
    if kind == "circle":
        return CircleLane(values["radius"])
    return OvalLane(values["straight_length"], values["radius"])
