"""Ghost markers: points the capture system reports where there is no marker.

Two kinds, as the paper describes (section 3.1):

- *short ghosts*: Poisson arrivals at ``short_ghost_rate_hz``, exponential durations of
  mean ``short_ghost_mean_s`` (at least one frame); half appear near a participant's
  marker (a reflection off clothing, 5-25 cm away) and then stay where they appeared,
  the others anywhere in the captured volume; each drifts slowly on its own (it
  moves with no one);
- *static reflections*: ``n_static_ghosts`` long-lived fixed points lasting 30-100 % of
  the trial; the first half of them at marker height (1.2-1.8 m) inside the lane, where
  people walk through them, the others on top of a wall or on the floor.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from crowdmocap.geometry.lane import Lane
from crowdmocap.simulation.options import SceneOptions

__all__ = ["Ghosts", "simulate_ghosts"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class Ghosts:
    """Ghost tracks, compact: one contiguous block of samples per ghost.

    Parameters
    ----------
    start
        ``(G,)`` first frame.
    offset
        ``(G + 1,)`` offsets into ``samples``.
    samples
        ``(n_samples, 3)`` noise-free lane-frame positions.
    static
        ``(G,)`` True for long static reflections.
    """

    start: IntArray
    offset: IntArray
    samples: FloatArray
    static: NDArray[np.bool_]

    @property
    def n_ghosts(self) -> int:
        """Number of ghosts."""
        return int(self.start.size)

    @property
    def length(self) -> IntArray:
        """``(G,)`` number of frames of each ghost."""
        return np.diff(self.offset)


def simulate_ghosts(
    options: SceneOptions,
    lane: Lane,
    markers: FloatArray,
    *,
    rng: np.random.Generator,
) -> Ghosts:
    """Draw the ghosts of a trial.

    Parameters
    ----------
    options
        Ghost rates and durations.
    lane
        The lane (static reflections sit inside it or on its walls).
    markers
        ``(n_frames, n, 4, 3)`` true markers (short ghosts may appear near one).
    rng
        Source of randomness.
    """
    n_frames = markers.shape[0]
    frame_rate = options.frame_rate
    duration = n_frames / frame_rate
    width = options.lane_width_m
    starts: list[int] = []
    blocks: list[FloatArray] = []
    static: list[bool] = []
    n_short = int(rng.poisson(options.short_ghost_rate_hz * duration)) if n_frames else 0
    for _ in range(n_short):
        start = int(rng.integers(0, n_frames))
        length = max(1, round(rng.exponential(options.short_ghost_mean_s) * frame_rate))
        length = min(length, n_frames - start)
        if rng.random() < 0.5:
            who = int(rng.integers(0, markers.shape[1]))
            which = int(rng.integers(0, 4))
            direction = rng.normal(size=3)
            direction /= np.linalg.norm(direction)
            origin = markers[start, who, which] + direction * rng.uniform(0.05, 0.25)
        else:
            s = rng.uniform(0, lane.length)
            d = rng.uniform(-width, width)
            origin = np.append(lane.from_lane(np.array(s), np.array(d)), rng.uniform(0.0, 2.2))
        velocity = rng.normal(0.0, 0.05, 3)
        t = np.arange(length)[:, None] / frame_rate
        starts.append(start)
        blocks.append(origin + velocity * t)
        static.append(False)
    for g in range(options.n_static_ghosts):
        length = max(1, round(rng.uniform(0.3, 1.0) * n_frames))
        start = int(rng.integers(0, n_frames - length + 1)) if n_frames else 0
        s = rng.uniform(0, lane.length)
        if g < (options.n_static_ghosts + 1) // 2:
            d = rng.uniform(-0.3, 0.3) * width
            z = rng.uniform(1.2, 1.8)
        elif rng.random() < 0.5:
            d = rng.choice([-0.5, 0.5]) * width
            z = options.inner_wall_height_m if d < 0 else options.outer_wall_height_m
        else:
            d = rng.uniform(-0.5, 0.5) * width
            z = 0.01
        point = np.append(lane.from_lane(np.array(s), np.array(d)), z)
        starts.append(start)
        blocks.append(np.repeat(point[None], length, axis=0))
        static.append(True)
    lengths = np.array([len(b) for b in blocks], dtype=np.int64)
    keep = lengths > 0
    offset = np.concatenate(([0], np.cumsum(lengths[keep]))).astype(np.int64)
    samples = (
        np.concatenate([b for b, k in zip(blocks, keep, strict=True) if k])
        if keep.any()
        else np.zeros((0, 3))
    )
    return Ghosts(
        start=np.asarray(starts, dtype=np.int64)[keep],
        offset=offset,
        samples=samples,
        static=np.asarray(static, dtype=bool)[keep],
    )
