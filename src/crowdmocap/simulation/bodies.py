"""Participants' bodies, their four-marker rigs and gait.

Body frame: x forward (walking direction), y to the left, z up, origin on the floor
below the body centre. The rig, per participant of height ``h`` and shoulder width
``w``:

- ``H`` top of the head ``(f_h, 0, h)``;
- ``L`` left shoulder ``(0, w/2, 0.82 h)``;
- ``R`` right shoulder, outer ``(0, -w/2, 0.82 h)``;
- ``N`` right shoulder, inner: 6-8 cm from R towards the neck and 2-4 cm forward or
  backward, 1 cm higher (so the four markers are never coplanar-degenerate).

Gait at step frequency ``f = 1.85 sqrt(v / 1.2)`` Hz (0.8-2.3 Hz): vertical bob at ``f``,
lateral sway and shoulder yaw at ``f / 2``, amplitudes scaled by ``min(1, v / 0.5)``
so that a standing person is still.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import uniform_filter1d

from crowdmocap.geometry.lane import Lane

__all__ = ["Bodies", "draw_bodies", "place_bodies"]

FloatArray = NDArray[np.float64]

SHOULDER_RATIO = 0.82


@dataclass(frozen=True)
class Bodies:
    """Sizes, rigs and gait parameters of the participants.

    Parameters
    ----------
    height
        ``(n,)`` body height (top of the head) in metres.
    shoulder_width
        ``(n,)`` distance between the L and R markers.
    depth
        ``(n,)`` half depth of the occluding torso (front to back).
    head_radius
        ``(n,)`` radius of the occluding head sphere.
    rig
        ``(n, 4, 3)`` marker positions H, L, R, N in the body frame.
    sway, bob, yaw
        ``(n,)`` amplitudes: lateral sway (m), vertical bob (m), shoulder yaw (rad).
    heading
        ``(n,)`` constant yaw offset of the body from the walking direction (rad).
    phase
        ``(n,)`` initial gait phase (rad).
    """

    height: FloatArray
    shoulder_width: FloatArray
    depth: FloatArray
    head_radius: FloatArray
    rig: FloatArray
    sway: FloatArray
    bob: FloatArray
    yaw: FloatArray
    heading: FloatArray
    phase: FloatArray

    @property
    def shoulder_height(self) -> FloatArray:
        """``(n,)`` height of the shoulder markers."""
        return SHOULDER_RATIO * self.height

    def to_dict(self) -> dict[str, object]:
        """Return a JSON-ready description (rounded to 0.1 mm)."""
        return {
            name: np.round(np.asarray(getattr(self, name)), 5).tolist()
            for name in (
                "height",
                "shoulder_width",
                "depth",
                "head_radius",
                "rig",
                "sway",
                "bob",
                "yaw",
                "heading",
                "phase",
            )
        }


def draw_bodies(n: int, *, rng: np.random.Generator, heights: FloatArray | None = None) -> Bodies:
    """Draw ``n`` participants' sizes, rigs and gait amplitudes.

    Parameters
    ----------
    n
        Number of participants.
    rng
        Source of randomness.
    heights
        Known heights (e.g. from a trajectory file); drawn in 1.55-1.95 m otherwise.
    """
    height = (
        np.asarray(heights, dtype=np.float64)
        if heights is not None
        else np.clip(rng.normal(1.75, 0.09, n), 1.55, 1.95)
    )
    width = np.clip(0.23 * height + rng.normal(0.0, 0.015, n), 0.32, 0.48)
    depth = np.clip(rng.normal(0.13, 0.01, n), 0.1, 0.16)
    head = np.clip(rng.normal(0.095, 0.005, n), 0.08, 0.11)
    hs = SHOULDER_RATIO * height
    rig = np.zeros((n, 4, 3))
    rig[:, 0] = np.column_stack((rng.uniform(-0.02, 0.02, n), np.zeros(n), height))
    rig[:, 1] = np.column_stack((np.zeros(n), width / 2, hs))
    rig[:, 2] = np.column_stack((np.zeros(n), -width / 2, hs))
    inward = rng.uniform(0.06, 0.08, n)
    forward = rng.choice([-1.0, 1.0], n) * rng.uniform(0.02, 0.04, n)
    rig[:, 3] = np.column_stack((forward, -width / 2 + inward, hs + 0.01))
    return Bodies(
        height=height,
        shoulder_width=width,
        depth=depth,
        head_radius=head,
        rig=rig,
        sway=rng.uniform(0.015, 0.03, n),
        bob=rng.uniform(0.01, 0.025, n),
        yaw=np.radians(rng.uniform(3.0, 7.0, n)),
        heading=np.radians(rng.normal(0.0, 3.0, n)),
        phase=rng.uniform(0, 2 * np.pi, n),
    )


#: Speed (m/s) from which the torso faces the walking direction fully (slower: blended
#: with the lane direction, which a person standing in a jam keeps).
FULL_HEADING_SPEED = 0.2


def _walking_direction(
    base: FloatArray, along_lane: FloatArray, frame_rate: float, smooth_s: float
) -> FloatArray:
    """Unit walking direction ``(F, n, 2)`` of the positions ``base``.

    Averaged over ``smooth_s`` seconds and blended with ``along_lane`` below
    :data:`FULL_HEADING_SPEED`.
    """
    velocity = np.gradient(base, axis=0) * frame_rate
    size = max(1, round(smooth_s * frame_rate))
    velocity = uniform_filter1d(velocity, size, axis=0, mode="nearest")
    speed = np.linalg.norm(velocity, axis=-1, keepdims=True)
    share = np.clip(speed / FULL_HEADING_SPEED, 0.0, 1.0)
    blend = share * velocity / np.maximum(speed, 1e-9) + (1.0 - share) * along_lane
    return blend / np.maximum(np.linalg.norm(blend, axis=-1, keepdims=True), 1e-9)


def place_bodies(
    bodies: Bodies,
    lane: Lane,
    s: FloatArray,
    d: FloatArray,
    speed: FloatArray,
    *,
    direction: int,
    frame_rate: float,
    heading_smooth_s: float | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Place the rigs along the lane with gait.

    Parameters
    ----------
    bodies
        The participants.
    lane
        The lane.
    s, d, speed
        ``(n_frames, n)`` arc length, lateral offset and walking speed.
    direction
        +1 counter-clockwise, -1 clockwise.
    frame_rate
        Frames per second.
    heading_smooth_s
        None: the torsos face along the lane. Otherwise they face along each
        person's walking direction averaged over this many seconds (turning with
        their drift across the lane), along the lane when standing still.

    Returns
    -------
    markers
        ``(n_frames, n, 4, 3)`` noise-free markers in the lane frame.
    centre
        ``(n_frames, n, 3)`` torso axis on the floor (x, y, bob) used for occlusion.
    forward
        ``(n_frames, n, 2)`` unit facing direction of the torso.
    """
    walk_dir = lane.tangent(s) * direction  # (F, n, 2)
    base = lane.from_lane(s, d)  # (F, n, 2)
    if heading_smooth_s is not None:
        walk_dir = _walking_direction(base, walk_dir, frame_rate, heading_smooth_s)
    scale = np.clip(speed / 0.5, 0.0, 1.0)
    freq = np.clip(1.85 * np.sqrt(np.maximum(speed, 0.0) / 1.2), 0.8, 2.3)
    phase = bodies.phase + 2 * np.pi * np.cumsum(freq, axis=0) / frame_rate  # step phase
    sway = bodies.sway * scale * np.sin(phase / 2)
    bob = bodies.bob * scale * np.cos(phase)
    shoulder_yaw = bodies.yaw * scale * np.sin(phase / 2)
    left_dir = np.stack((-walk_dir[..., 1], walk_dir[..., 0]), axis=-1)
    centre_xy = base + sway[..., None] * left_dir
    # Torso heading: walking direction turned by the personal offset and the shoulder yaw.
    yaw = bodies.heading + shoulder_yaw  # (F, n)
    cos, sin = np.cos(yaw), np.sin(yaw)
    fwd = np.stack(
        (
            cos * walk_dir[..., 0] - sin * walk_dir[..., 1],
            sin * walk_dir[..., 0] + cos * walk_dir[..., 1],
        ),
        axis=-1,
    )
    lft = np.stack((-fwd[..., 1], fwd[..., 0]), axis=-1)
    # Head turns with the personal offset only.
    head_fwd = np.stack(
        (
            np.cos(bodies.heading) * walk_dir[..., 0] - np.sin(bodies.heading) * walk_dir[..., 1],
            np.sin(bodies.heading) * walk_dir[..., 0] + np.cos(bodies.heading) * walk_dir[..., 1],
        ),
        axis=-1,
    )
    rig = bodies.rig  # (n, 4, 3)
    n_frames, n = s.shape
    markers = np.empty((n_frames, n, 4, 3))
    shoulders = (
        centre_xy[:, :, None, :]
        + rig[None, :, 1:, 0, None] * fwd[:, :, None, :]
        + rig[None, :, 1:, 1, None] * lft[:, :, None, :]
    )
    markers[:, :, 1:, :2] = shoulders
    markers[:, :, 0, :2] = centre_xy + rig[None, :, 0, 0, None] * head_fwd
    markers[..., 2] = rig[None, :, :, 2] + bob[..., None]
    centre = np.concatenate((centre_xy, bob[..., None]), axis=-1)
    return markers, centre, fwd
