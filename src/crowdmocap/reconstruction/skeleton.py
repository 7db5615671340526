"""The rigid skeleton ``L_i`` of eq. 4: marker offsets in the body frame.

Body frame: origin at the mean of the four markers, x forward (the walking
direction ``alpha``), y to the participant's left, z up (the lane frame's z).

The paper (section 3.3) centres the markers on their mean, rotates them "to align
``(Z'_L - Z'_N) x (Z'_R - Z'_N)`` on the y axis" and takes the median. With the
markers of this project (L, R and N all at shoulder height) that normal is nearly
vertical, and a rotation taking it to y would lay the skeleton on its back, which
contradicts eq. 4's rotation about z alone. We keep the paper's three steps and its
intent (a body frame fixed by the markers) with a rotation about z that takes the
horizontal shoulder line ``L - R`` onto +y, so that x points forward.

``"pairs"`` (the default method's skeleton) expresses the marker differences
``Z_i - Z_j`` directly in the frame of the orientation ``alpha(t)`` used for the
estimate, takes the median of every pair seen together, and solves the offsets by
least squares with ``sum_i L_i = 0``. It needs only two markers at a time (at 90 %
loss the four are rarely seen together) and absorbs any constant angle between the
body and the lane direction.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations

import numpy as np
from numpy.typing import NDArray

from crowdmocap.data import MarkerSet
from crowdmocap.geometry.lane import Lane
from crowdmocap.reconstruction.options import EstimationOptions
from crowdmocap.reconstruction.orientation import (
    estimate_orientation,
    rotate_z,
    rough_centre,
)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

__all__ = ["Skeleton", "estimate_skeleton"]

#: Minimum frames for a participant's own estimate (of all four, or of one pair).
MIN_FRAMES = 10
#: The medians use at most this many frames, evenly spread over the trial (the
#: median of a few thousand frames is as good as that of a long trial, and cheap).
MAX_FRAMES = 3000


def _spread(rows: IntArray) -> IntArray:
    step = max(1, -(-rows.size // MAX_FRAMES))
    return rows[::step]


@dataclass(frozen=True)
class Skeleton:
    """Rigid marker offsets of every participant.

    Parameters
    ----------
    markers
        Marker names.
    offsets
        ``(n_participants, n_markers, 3)`` offsets ``L_i`` in metres, in the body
        frame (x forward, y left, z up; origin at the mean of the markers).
    source
        Per participant: ``"all_four"`` (median over frames showing all markers),
        ``"pairs"`` (from pairs of markers), ``"mean"`` (mean skeleton of the
        others: never enough frames of its own) or ``"none"`` (no skeleton at all
        in the trial: zero offsets).
    n_frames
        Per participant, frames its own estimate used (0 for ``"mean"``).
    frame
        ``"markers"`` (body frame fixed by the shoulder line) or ``"orientation"``
        (frame of ``alpha``).
    """

    markers: tuple[str, ...]
    offsets: FloatArray
    source: tuple[str, ...]
    n_frames: IntArray
    frame: str

    @property
    def used_mean(self) -> tuple[int, ...]:
        """Indices of the participants on the mean skeleton of the others (or none)."""
        return tuple(p for p, s in enumerate(self.source) if s in ("mean", "none"))


def _marker_index(markers: tuple[str, ...], name: str, default: int) -> int:
    return markers.index(name) if name in markers else default


def _skeleton_paper(positions: FloatArray, markers: tuple[str, ...]) -> Skeleton:
    _, n_part, n_mark, _ = positions.shape
    i_l = _marker_index(markers, "L", 1 % n_mark)
    i_r = _marker_index(markers, "R", 2 % n_mark)
    valid = ~np.isnan(positions[..., 0])
    offsets = np.zeros((n_part, n_mark, 3))
    own = np.zeros(n_part, dtype=bool)
    used = np.zeros(n_part, dtype=np.int64)
    for p in range(n_part):
        rows = np.flatnonzero(valid[:, p].all(axis=1))
        if rows.size < MIN_FRAMES:
            continue
        used[p] = rows.size
        rows = _spread(rows)
        z = positions[rows, p]
        z = z - z.mean(axis=1, keepdims=True)
        lateral = z[:, i_l, :2] - z[:, i_r, :2]
        beta = np.arctan2(lateral[:, 1], lateral[:, 0]) - np.pi / 2
        body = rotate_z(-beta[:, None], z)
        offsets[p] = np.median(body, axis=0)
        own[p] = True
    source = ["all_four" if o else "mean" for o in own]
    if own.any():
        offsets[~own] = offsets[own].mean(axis=0)
        return Skeleton(markers, offsets, tuple(source), used, "markers")
    return Skeleton(markers, offsets, ("none",) * n_part, used, "markers")


def _skeleton_pairs(
    positions: FloatArray, alpha: FloatArray, markers: tuple[str, ...]
) -> Skeleton:
    _, n_part, n_mark, _ = positions.shape
    valid = ~np.isnan(positions[..., 0])
    pairs = list(combinations(range(n_mark), 2))
    diff = np.full((n_part, len(pairs), 3), np.nan)
    counts = np.zeros((n_part, len(pairs)), dtype=np.int64)
    for p in range(n_part):
        own = positions[:, p]
        for k, (i, j) in enumerate(pairs):
            rows = np.flatnonzero(valid[:, p, i] & valid[:, p, j])
            counts[p, k] = rows.size
            if rows.size >= MIN_FRAMES:
                rows = _spread(rows)
                d = own[rows, i] - own[rows, j]
                diff[p, k] = np.median(rotate_z(-alpha[rows, p], d), axis=0)
    known = np.isfinite(diff[..., 0])
    population = np.zeros((len(pairs), 3))
    for k in range(len(pairs)):
        if known[:, k].any():
            population[k] = np.median(diff[known[:, k], k], axis=0)
    offsets = np.zeros((n_part, n_mark, 3))
    source: list[str] = []
    for p in range(n_part):
        d = np.where(known[p][:, None], diff[p], population)
        # Least squares with sum L = 0 over the complete graph: L_i = mean_j D_ij.
        for k, (i, j) in enumerate(pairs):
            offsets[p, i] += d[k] / n_mark
            offsets[p, j] -= d[k] / n_mark
        if known[p].all() and n_mark == 4 and valid[:, p].all(axis=1).sum() >= MIN_FRAMES:
            source.append("all_four")
        elif known[p].any():
            source.append("pairs")
        else:
            source.append("mean" if known.any() else "none")
    used = np.where(known, counts, 0).sum(axis=1)
    return Skeleton(markers, offsets, tuple(source), used, "orientation")


def estimate_skeleton(
    marker_set: MarkerSet,
    lane: Lane,
    *,
    options: EstimationOptions | None = None,
    alpha: FloatArray | None = None,
) -> Skeleton:
    """Estimate every participant's rigid skeleton (paper section 3.3).

    Parameters
    ----------
    marker_set
        Markers in the lane frame (metres), NaN where not measured.
    lane
        The lane (for the orientation of the ``"pairs"`` skeleton).
    options
        ``options.skeleton`` selects ``"paper"`` (default) or ``"pairs"``.
    alpha
        ``(n_frames, n_participants)`` orientation for ``"pairs"``; estimated from
        the lane when None.

    Returns
    -------
    Skeleton
        Offsets per participant, with the participants that used the mean skeleton
        of the others marked ``"mean"`` in ``source``.
    """
    options = options or EstimationOptions()
    positions = marker_set.positions
    if (options.skeleton or "paper") == "paper":
        return _skeleton_paper(positions, marker_set.markers)
    if alpha is None:
        centre = rough_centre(positions)
        alpha = estimate_orientation(
            lane,
            centre,
            mode=options.orientation,
            frame_rate=marker_set.frame_rate,
            stop_speed=options.stop_speed,
        )
    return _skeleton_pairs(positions, alpha, marker_set.markers)
