"""Small hand-built scenes for the labeling tests.

Rigid four-marker bodies walking single file on a lane (the lane frame already: metres,
z up, floor at z = 0), each marker's visibility cut into random fragments, optional
ghosts. The truth of every fragment (participant, marker, or ghost) comes with it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from crowdmocap.data import STATUS_GHOST, STATUS_LABELED, Capture, Labeling
from crowdmocap.geometry.lane import CircleLane, Lane

#: Marker offsets (forward, left, up) relative to the shoulder centre.
SKELETON = np.array(
    [
        [0.03, 0.0, 0.22],  # H
        [0.0, 0.19, 0.0],  # L
        [-0.01, -0.2, 0.0],  # R (outer)
        [0.02, -0.1, 0.03],  # N (inner)
    ]
)


@dataclass(frozen=True)
class Scene:
    """A scene and its truth.

    Parameters
    ----------
    capture
        Lane-frame capture.
    lane
        The lane.
    point_participant, point_marker
        Truth per input point (-1 for ghost points).
    centres
        ``(n_frames, n_participants, 2)`` true horizontal centres.
    """

    capture: Capture
    lane: Lane
    point_participant: NDArray[np.int64]
    point_marker: NDArray[np.int64]
    centres: NDArray[np.float64]

    @property
    def n_participants(self) -> int:
        """Number of participants."""
        return int(self.centres.shape[1])

    def truth(self) -> Labeling:
        """The true labeling."""
        cap = self.capture
        who = self.point_participant[cap.fragment_point]
        which = self.point_marker[cap.fragment_point]
        status = np.where(who >= 0, STATUS_LABELED, STATUS_GHOST).astype(np.int8)
        names = tuple(f"T{i:02d}" for i in range(self.n_participants))
        return Labeling(cap, names, ("H", "L", "R", "N"), who, which, status)


def visibility(
    n_frames: int, n_series: int, loss: float, tau_frames: float, rng: np.random.Generator
) -> NDArray[np.bool_]:
    """Two-state Markov visibility (paper section 4.1), ``(n_frames, n_series)``."""
    out = np.ones((n_frames, n_series), dtype=bool)
    if loss <= 0:
        return out
    mean_on = (1 - loss) * tau_frames / loss
    for k in range(n_series):
        t = 0
        on = rng.random() > loss
        while t < n_frames:
            length = 1 + int(rng.exponential(mean_on if on else tau_frames))
            out[t : t + length, k] = on
            t += length
            on = not on
    return out


def bodies(
    s: NDArray[np.float64],
    d: NDArray[np.float64],
    lane: Lane,
    direction: NDArray[np.float64] | float,
    heights: NDArray[np.float64],
    widths: NDArray[np.float64] | None = None,
    turn: NDArray[np.float64] | float = 0.0,
    skeleton: NDArray[np.float64] = SKELETON,
) -> NDArray[np.float64]:
    """Marker positions ``(n_frames, n_participants, 4, 3)`` of rigid bodies.

    ``s``, ``d`` are ``(n_frames, n_participants)`` centre lane coordinates,
    ``direction`` +1 (counter-clockwise) or -1 per participant, ``heights`` the
    shoulder heights, ``turn`` the torsos' angle (rad, to the left) from the lane,
    ``skeleton`` the marker offsets (as :data:`SKELETON`).
    """
    n_frames, n_people = s.shape
    centre = lane.from_lane(s, d)  # (f, p, 2)
    tangent = lane.tangent(s) * np.asarray(direction, dtype=float).reshape(1, -1, 1)
    cos, sin = np.cos(turn), np.sin(turn)
    tangent = np.stack(
        (
            cos * tangent[..., 0] - sin * tangent[..., 1],
            sin * tangent[..., 0] + cos * tangent[..., 1],
        ),
        axis=-1,
    )
    left = np.stack((-tangent[..., 1], tangent[..., 0]), axis=-1)
    skel = np.broadcast_to(skeleton, (n_people, 4, 3)).copy()
    if widths is not None:
        skel[:, :, 1] *= widths[:, None] / 0.39
    out = np.empty((n_frames, n_people, 4, 3))
    out[..., :2] = (
        centre[:, :, None, :]
        + skel[None, :, :, 0, None] * tangent[:, :, None, :]
        + skel[None, :, :, 1, None] * left[:, :, None, :]
    )
    out[..., 2] = heights[None, :, None] + skel[None, :, :, 2]
    return out


def make_scene(
    s: NDArray[np.float64],
    d: NDArray[np.float64],
    *,
    rng: np.random.Generator,
    lane: Lane | None = None,
    direction: float | NDArray[np.float64] = 1.0,
    frame_rate: float = 120.0,
    loss: float = 0.1,
    tau_s: float = 0.3,
    hidden: NDArray[np.bool_] | None = None,
    ghosts: list[NDArray[np.float64]] | None = None,
    ghost_starts: list[int] | None = None,
    noise_m: float = 0.002,
    turn: NDArray[np.float64] | float = 0.0,
    skeleton: NDArray[np.float64] = SKELETON,
) -> Scene:
    """Build a scene from centre trajectories in lane coordinates.

    Parameters
    ----------
    s, d
        ``(n_frames, n_participants)`` centre lane coordinates (s may be unwrapped).
    hidden
        ``(n_frames, n_participants)`` True where a whole participant is hidden.
    turn
        Torsos' angle (rad, to the left) from the lane, scalar or
        ``(n_frames, n_participants)``.
    skeleton
        Marker offsets (forward, left, up) of every body, as :data:`SKELETON`.
    ghosts
        Ghost trajectories, each ``(length, 3)`` lane-frame positions, starting at
        the matching ``ghost_starts`` frame.
    """
    lane = lane or CircleLane(2.0)
    n_frames, n_people = s.shape
    heights = 1.35 + 0.15 * rng.random(n_people)
    widths = 0.36 + 0.06 * rng.random(n_people)
    pos = bodies(s, d, lane, direction, heights, widths, turn, skeleton)
    pos += rng.normal(0.0, noise_m, pos.shape)
    vis = visibility(n_frames, n_people * 4, loss, tau_s * frame_rate, rng)
    vis = vis.reshape(n_frames, n_people, 4)
    if hidden is not None:
        vis &= ~hidden[:, :, None]
    pos[~vis] = np.nan
    dense = pos.reshape(n_frames, n_people * 4, 3)
    who = np.repeat(np.arange(n_people), 4)
    which = np.tile(np.arange(4), n_people)
    if ghosts:
        starts = ghost_starts or [0] * len(ghosts)
        extra = np.full((n_frames, len(ghosts), 3), np.nan)
        for k, (g, t0) in enumerate(zip(ghosts, starts, strict=True)):
            extra[t0 : t0 + len(g), k] = g[: n_frames - t0]
        dense = np.concatenate((dense, extra), axis=1)
        who = np.concatenate((who, -np.ones(len(ghosts), np.int64)))
        which = np.concatenate((which, -np.ones(len(ghosts), np.int64)))
    labels = tuple(f"*{k}" for k in range(dense.shape[1]))
    capture = Capture.from_dense(dense, labels, frame_rate, units="m")
    centres = lane.from_lane(s, d)
    return Scene(capture, lane, who.astype(np.int64), which.astype(np.int64), centres)


def single_file(
    n_people: int,
    duration_s: float,
    *,
    rng: np.random.Generator,
    frame_rate: float = 120.0,
    speed: float = 0.9,
    lane: Lane | None = None,
    direction: float = 1.0,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Centre lane coordinates of ``n_people`` walking single file, evenly spaced."""
    lane = lane or CircleLane(2.0)
    n_frames = round(duration_s * frame_rate)
    t = np.arange(n_frames) / frame_rate
    spacing = lane.length / n_people
    base = speed * t + 0.25 * np.sin(2 * np.pi * t / 11.0)
    phase = rng.uniform(0, 2 * np.pi, n_people)
    wobble = 0.08 * spacing * np.sin(2 * np.pi * t[:, None] / 7.0 + phase[None, :])
    s = direction * (np.arange(n_people)[None, :] * spacing + base[:, None] + wobble)
    d = 0.03 * np.sin(2 * np.pi * t[:, None] / 1.1 + phase[None, :])
    return s, d


def ghost_fragments(
    n: int,
    n_frames: int,
    lane: Lane,
    rng: np.random.Generator,
    *,
    max_length: int = 40,
) -> tuple[list[NDArray[np.float64]], list[int]]:
    """Short static ghosts anywhere on the lane (random heights and lengths)."""
    out = []
    starts = []
    for _ in range(n):
        length = int(rng.integers(1, max_length))
        s0 = rng.uniform(0, lane.length)
        d0 = rng.uniform(-0.5, 0.5)
        xy = lane.from_lane(np.full(length, s0), np.full(length, d0))
        z = np.full(length, rng.uniform(0.2, 2.2))
        out.append(np.column_stack((xy, z)))
        starts.append(int(rng.integers(0, n_frames - length)))
    return out, starts


def lane_pieces(
    pieces: list[tuple[int, int, float, float, float]],
    lane: Lane,
    frame_rate: float,
    *,
    speed_m_s: float = 0.0,
) -> Capture:
    """A capture of one point per piece ``(first, stop, s, d, z)``.

    Each piece is seen on frames ``first`` to ``stop - 1`` at lateral offset ``d`` and
    height ``z``, along the lane at ``s + speed_m_s * t`` (``t`` the frame's time: pieces
    with one ``s`` move together); standing by default, the levels exact.
    """
    n = max(stop for _, stop, *_ in pieces)
    dense = np.full((n, len(pieces), 3), np.nan)
    for k, (a, b, s, d, z) in enumerate(pieces):
        s_t = s + speed_m_s * np.arange(a, b) / frame_rate
        dense[a:b, k, :2] = lane.from_lane(s_t, np.full(b - a, d))
        dense[a:b, k, 2] = z
    return Capture.from_dense(dense, [f"*{k}" for k in range(len(pieces))], frame_rate, units="m")
