"""Marker layout of each participant in the walking frame (the paper's skeleton, Fig. 4).

The walking frame of a participant at a frame has its origin at the mean of the four
markers, ``x`` forwards (along the lane in the walking direction), ``y`` to the
participant's left and ``z`` up. A participant's skeleton is the median, over the
frames where all its markers are measured, of each marker's offset from that mean in
the walking frame. Unlike the paper (section 3.3) the orientation comes from the
lane, not from the markers themselves, so that a swapped R/N pair stays visible.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from crowdmocap.data import MarkerSet
from crowdmocap.errors import InvalidDataError
from crowdmocap.geometry.lane import Lane

__all__ = ["loss_statistics", "walking_frame_skeletons"]

FloatArray = NDArray[np.float64]


def walking_frame_skeletons(
    marker_set: MarkerSet, lane: Lane, *, direction: int, max_frames: int = 5000
) -> tuple[FloatArray, NDArray[np.int64]]:
    """Median marker offsets of every participant in its walking frame.

    Parameters
    ----------
    marker_set
        Labeled markers in the lane frame.
    lane
        The lane (gives the forward direction).
    direction
        +1 when walking towards increasing ``s`` (counter-clockwise), -1 otherwise.
    max_frames
        At most this many evenly spaced frames are used (the median is stable).

    Returns
    -------
    offsets
        ``(n_participants, n_markers, 3)`` metres (forward, left, up); NaN for a
        participant never seen with all its markers.
    n_used
        ``(n_participants,)`` number of frames the median was taken over.
    """
    if direction not in (1, -1):
        raise InvalidDataError(f"Expected direction +1 or -1, but got {direction}.")
    n_frames = marker_set.n_frames
    # Evenly spaced, strictly increasing (spacing >= 1) frame indices.
    frames = np.linspace(0, max(n_frames - 1, 0), min(n_frames, max_frames)).astype(np.int64)
    positions = marker_set.positions[frames] if n_frames else marker_set.positions
    complete = np.asarray(np.isfinite(positions[..., 0]).all(axis=2), dtype=bool)
    centre = positions.mean(axis=2)  # NaN unless complete
    s, _ = lane.to_lane(np.where(complete[..., None], centre[..., :2], 0.0))
    forward = direction * lane.tangent(s)  # (frames, participants, 2)
    left = np.stack((-forward[..., 1], forward[..., 0]), axis=-1)
    offset = positions - centre[:, :, None, :]
    body = np.stack(
        (
            np.einsum("fpmk,fpk->fpm", offset[..., :2], forward),
            np.einsum("fpmk,fpk->fpm", offset[..., :2], left),
            offset[..., 2],
        ),
        axis=-1,
    )
    body = np.where(complete[:, :, None, None], body, np.nan)
    n_used = complete.sum(axis=0).astype(np.int64)
    shape = (marker_set.n_participants, len(marker_set.markers), 3)
    offsets = np.full(shape, np.nan)
    seen = n_used > 0
    if seen.any():
        offsets[seen] = np.nanmedian(body[:, seen], axis=0)
    return offsets, n_used


def loss_statistics(
    visible: NDArray[np.bool_], frame_rate: float
) -> tuple[FloatArray, FloatArray]:
    """Share of lost samples and mean loss duration of each participant's markers.

    These are the two parameters ``a`` and ``tau`` of the paper's marker-loss model
    (section 4.1), measured on real data: ``a`` is the share of (frame, marker)
    samples not measured, ``tau`` the mean duration of a run of consecutive missing
    samples of one marker, over all the participant's markers.

    Parameters
    ----------
    visible
        ``(n_frames, n_participants, n_markers)`` True where measured.
    frame_rate
        Frames per second.

    Returns
    -------
    loss_share
        ``(n_participants,)`` in ``[0, 1]`` (NaN with no frame).
    mean_loss_s
        ``(n_participants,)`` seconds; 0 when nothing is lost.
    """
    visible = np.asarray(visible, dtype=bool)
    if visible.ndim != 3:
        raise InvalidDataError(
            "Expected visible of shape (n_frames, n_participants, n_markers), but got "
            f"{visible.shape}."
        )
    n_frames, n_people, n_markers = visible.shape
    lost = ~visible.reshape(n_frames, n_people * n_markers)
    with np.errstate(invalid="ignore"):
        share = lost.reshape(n_frames, n_people, n_markers).mean(axis=(0, 2))
    if n_frames == 0:
        return np.full(n_people, np.nan), np.zeros(n_people)
    padded = np.zeros((n_frames + 2, lost.shape[1]), dtype=np.int8)
    padded[1:-1] = lost
    starts = (np.diff(padded, axis=0) == 1).sum(axis=0).reshape(n_people, n_markers)
    n_runs = starts.sum(axis=1)
    n_lost = lost.sum(axis=0).reshape(n_people, n_markers).sum(axis=1)
    mean_loss = np.where(n_runs > 0, n_lost / np.maximum(n_runs, 1), 0.0) / frame_rate
    return share.astype(np.float64), mean_loss.astype(np.float64)
