"""Hand-built tilted scenes for the geometry tests (no simulator needed).

People are rigid four-marker bodies (H on the head, L, R, N on the shoulders) of
different statures walking counter-clockwise along a circle or an oval at a lateral
offset of their own, with a vertical gait bob. Marker visibility follows a two-state
Markov chain, so every marker breaks into many fragments. The whole scene is seen in a
tilted, turned and shifted input frame whose origin lies on the true floor.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crowdmocap.data import Capture
from crowdmocap.geometry.lane import Alignment, CircleLane, Lane, OvalLane


@dataclass(frozen=True)
class Scene:
    capture: Capture
    truth: Alignment  # input frame -> true lane frame
    lane: Lane
    markers_lane: np.ndarray  # (n_frames, n_people, 4, 3) noise-free, true lane frame
    stature: np.ndarray  # (n_people,)


def tilt_rotation(tilt_deg: float, azimuth_deg: float, yaw_deg: float) -> np.ndarray:
    """Rotation turning by ``yaw`` about z, then tilting by ``tilt`` about a horizontal axis."""
    a = np.radians(azimuth_deg)
    axis = np.array([np.cos(a), np.sin(a), 0.0])
    t = np.radians(tilt_deg)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    tilt = np.eye(3) + np.sin(t) * k + (1 - np.cos(t)) * k @ k
    y = np.radians(yaw_deg)
    yaw = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1.0]])
    return tilt @ yaw


def tilt_error_deg(estimate: Alignment, truth: Alignment) -> float:
    """Angle between the estimated and true floor normals, in the input frame."""
    cos = np.clip(estimate.rotation[2] @ truth.rotation[2], -1.0, 1.0)
    return float(np.degrees(np.arccos(cos)))


def make_scene(
    rng: np.random.Generator,
    *,
    lane: Lane | None = None,
    n_people: int = 12,
    seconds: float = 30.0,
    frame_rate: float = 50.0,
    speed: float = 1.0,
    jam: bool = False,
    tilt_deg: float = 2.0,
    azimuth_deg: float = 30.0,
    yaw_deg: float = 20.0,
    shift: tuple[float, float] = (1.5, -0.7),
    loss: float = 0.2,
    tau_s: float = 0.5,
    noise_m: float = 0.001,
    bob_m: float = 0.02,
    n_static_ghosts: int = 2,
    n_moving_ghosts: int = 20,
) -> Scene:
    """Build a tilted scene (see the module docstring).

    ``jam=True`` makes people walk slowly (all at ``speed``, e.g. 0.1-0.3 m/s) in order of
    stature from a packed start, so the tall ones stay on one side of the lane: the
    situation that biases one plane fitted through all samples.
    """
    lane = CircleLane(2.0) if lane is None else lane
    n_frames = round(seconds * frame_rate)
    t = np.arange(n_frames) / frame_rate
    stature = rng.uniform(1.50, 1.95, n_people)
    if jam:
        stature = np.sort(stature)
        speeds = np.full(n_people, speed)
        s0 = np.linspace(0, 0.6 * lane.length, n_people)
    else:
        speeds = speed * rng.uniform(0.8, 1.2, n_people)
        s0 = np.sort(rng.uniform(0, lane.length, n_people))
    offset = rng.uniform(-0.12, 0.12, n_people)
    s = s0[None, :] + speeds[None, :] * t[:, None]  # (n_frames, n_people)
    centre = lane.from_lane(s, np.broadcast_to(offset, s.shape))
    forward = lane.tangent(s)
    left = np.stack((-forward[..., 1], forward[..., 0]), axis=-1)  # towards the centre
    # Body frame offsets: (forward, left, height as a share of stature).
    rig = np.array([[0.02, 0.0, 1.0], [0.0, 0.19, 0.82], [0.0, -0.19, 0.82], [0.06, -0.10, 0.83]])
    phase = rng.uniform(0, 2 * np.pi, n_people)
    bob = bob_m * np.sin(2 * np.pi * 1.8 * t[:, None] + phase[None, :])
    markers = np.empty((n_frames, n_people, 4, 3))
    for m, (fw, lf, share) in enumerate(rig):
        markers[:, :, m, :2] = centre + fw * forward + lf * left
        markers[:, :, m, 2] = share * stature[None, :] + bob
    lane_points = markers.reshape(n_frames, n_people * 4, 3).copy()
    # Ghosts: static reflections at marker height inside the lane, short moving ones.
    ghosts = np.full((n_frames, n_static_ghosts + n_moving_ghosts, 3), np.nan)
    for g in range(n_static_ghosts):
        where = lane.from_lane(rng.uniform(0, lane.length), rng.uniform(-0.3, 0.3))
        ghosts[:, g, :2] = where
        ghosts[:, g, 2] = rng.uniform(0.2, 1.8)
    for g in range(n_static_ghosts, n_static_ghosts + n_moving_ghosts):
        start = int(rng.integers(0, max(n_frames - 20, 1)))
        stop = min(n_frames, start + int(rng.integers(5, 40)))
        steps = rng.normal(0, 0.02, (stop - start, 3)).cumsum(axis=0)
        ghosts[start:stop, g] = np.array([*rng.uniform(-4, 4, 2), rng.uniform(0.0, 2.0)]) + steps
    lane_points = np.concatenate((lane_points, ghosts), axis=1)
    lane_points = lane_points + rng.normal(0, noise_m, lane_points.shape)
    # Two-state Markov visibility for the participants' markers.
    n_markers = n_people * 4
    p_recover = 1.0 / (tau_s * frame_rate)
    p_lose = loss * p_recover / (1 - loss) if loss > 0 else 0.0
    visible = np.empty((n_frames, n_markers), dtype=bool)
    visible[0] = rng.random(n_markers) >= loss
    draws = rng.random((n_frames, n_markers))
    for f in range(1, n_frames):
        prev = visible[f - 1]
        visible[f] = np.where(prev, draws[f] >= p_lose, draws[f] < p_recover)
    lane_points[:, :n_markers][~visible] = np.nan
    rotation = tilt_rotation(tilt_deg, azimuth_deg, yaw_deg)
    truth = Alignment(rotation, np.array([shift[0], shift[1], 0.0]))
    input_points = truth.invert(lane_points)
    labels = [f"*{k}" for k in range(input_points.shape[1])]
    capture = Capture.from_dense(input_points, labels, frame_rate, source="scene")
    return Scene(capture, truth, lane, markers, stature)


__all__ = ["CircleLane", "OvalLane", "Scene", "make_scene", "tilt_error_deg", "tilt_rotation"]
