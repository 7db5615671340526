"""Single-file measures along a closed lane: speed, headway, time headway, density.

These are the quantities of single-file pedestrian experiments (Seyfried et al. 2005,
"The fundamental diagram of pedestrian movement revisited") that PedPy does not
compute for a closed lane. All are per participant and per frame, from the lane
coordinate ``s`` (metres along the centre line) of each trajectory:

``speed_m_s``
    Speed along the lane in the walking direction (positive when walking forwards):
    the central difference of the unwrapped ``s`` over a window of ``speed_window_s``
    (one-sided at the ends of the trial), i.e. the mean speed over that window. It
    is NaN where the participant or either end of the window is absent.
``headway_m``
    Spatial headway: the distance along the lane (periodic, in ``(0, length)``) from
    the participant to the next participant ahead in the walking direction, among the
    participants present on that frame. An absent participant is skipped, so the
    follower's headway then reaches the next present one (``predecessor`` says who).
``time_headway_s``
    ``headway_m / speed_m_s``: the time the participant needs at its current speed to
    reach the predecessor's current position. NaN where the participant is (nearly)
    stopped (speed below ``min_speed_m_s``), where the time headway is unbounded.
``density_1_m``
    Local density along the lane (1/m). ``"voronoi"`` (default): the inverse of the
    one-dimensional Voronoi cell, from half-way to the participant behind to half-way
    to the one ahead, ``2 / (headway_ahead + headway_behind)``; ``"headway"``: the
    individual density of Seyfried et al. (2005), ``1 / headway_ahead``. Both give
    ``N / length`` for ``N`` equally spaced walkers.

The walking direction is detected from the median sign of ``ds/dt`` over every
participant and frame (single-file walkers share one direction), or given.
"""

from __future__ import annotations

from typing import Any, Final

import numpy as np
from numpy.typing import NDArray

from crowdmocap.data import Trajectories
from crowdmocap.errors import InvalidDataError
from crowdmocap.geometry.lane import Lane

__all__ = ["DENSITY_METHODS", "single_file_measures", "walking_direction"]

#: Local density definitions accepted by :func:`single_file_measures`.
DENSITY_METHODS: Final = ("voronoi", "headway")

FloatArray = NDArray[np.float64]


def _windowed_derivative(series: FloatArray, frame_rate: float, half_window: int) -> FloatArray:
    """Central difference over ``+-half_window`` frames along axis 0, one-sided at the ends."""
    n_frames = series.shape[0]
    if n_frames < 2:
        return np.full_like(series, np.nan)
    frames = np.arange(n_frames)
    ahead = np.minimum(frames + half_window, n_frames - 1)
    behind = np.maximum(frames - half_window, 0)
    span = (ahead - behind) / frame_rate
    return (series[ahead] - series[behind]) / span[:, None]


def walking_direction(ds_dt: FloatArray) -> int:
    """Return the walking direction, +1 (increasing ``s``) or -1, from the median ``ds/dt``.

    Parameters
    ----------
    ds_dt
        Rates of change of ``s`` (m/s), any shape, NaN ignored.

    Returns
    -------
    int
        -1 when the median of the finite values is negative, +1 otherwise (also when
        there is none).
    """
    finite = np.asarray(ds_dt, dtype=np.float64)
    finite = finite[np.isfinite(finite)]
    if finite.size == 0:
        return 1
    return -1 if float(np.median(finite)) < 0 else 1


def single_file_measures(
    trajectories: Trajectories,
    lane: Lane,
    *,
    speed_window_s: float = 0.5,
    min_speed_m_s: float = 0.05,
    density: str = "voronoi",
    direction: int | None = None,
) -> dict[str, NDArray[Any]]:
    """Compute speed, headway, time headway and density of every participant and frame.

    Parameters
    ----------
    trajectories
        Positions in the lane frame (NaN where absent).
    lane
        The lane, giving ``s`` and its length.
    speed_window_s
        Duration of the window of the speed's central difference (s); at least one
        frame either side.
    min_speed_m_s
        Below this speed the time headway is undefined (NaN).
    density
        ``"voronoi"`` or ``"headway"`` (see the module documentation).
    direction
        +1 (walking towards increasing ``s``, counter-clockwise) or -1; None detects it.

    Returns
    -------
    dict
        ``time_s`` ``(n_frames,)``; ``s_m``, ``ds_dt_m_s`` (signed rate of ``s``),
        ``speed_m_s``, ``headway_m``, ``headway_behind_m``, ``time_headway_s``,
        ``density_1_m`` ``(n_frames, n_participants)`` floats, NaN where undefined;
        ``predecessor`` ``(n_frames, n_participants)`` index of the participant ahead
        (-1 when none); ``direction`` a 0-d int array.

    Raises
    ------
    InvalidDataError
        For an unknown density method, a non-positive window or a direction not +-1.
    """
    if density not in DENSITY_METHODS:
        raise InvalidDataError(
            f"Expected density to be one of {', '.join(DENSITY_METHODS)}, but got {density!r}."
        )
    if not np.isfinite(speed_window_s) or speed_window_s <= 0:
        raise InvalidDataError(f"Expected speed_window_s > 0, but got {speed_window_s}.")
    if direction is not None and direction not in (1, -1):
        raise InvalidDataError(f"Expected direction +1 or -1, but got {direction}.")
    rate = trajectories.frame_rate
    n_frames, n_people = trajectories.n_frames, trajectories.n_participants
    length = float(lane.length)
    xy = trajectories.positions[..., :2]
    s, _ = lane.to_lane(xy)
    s = np.where(np.isfinite(xy).all(axis=-1), s, np.nan)
    half_window = max(1, round(speed_window_s * rate / 2))
    ds_dt = _windowed_derivative(lane.unwrap(s, axis=0), rate, half_window)
    ds_dt = np.where(np.isfinite(s), ds_dt, np.nan)
    sign = walking_direction(ds_dt) if direction is None else int(direction)
    speed = sign * ds_dt

    # Order the participants along the walking direction on every frame at once.
    forward = np.mod(sign * s, length)  # NaN stays NaN and sorts last
    order = np.argsort(forward, axis=1, kind="stable")
    ranked = np.take_along_axis(forward, order, axis=1)
    n_present = np.isfinite(forward).sum(axis=1)[:, None]
    rank = np.arange(n_people)[None, :]
    present = rank < n_present
    ahead_rank = np.where(rank + 1 < n_present, rank + 1, 0)
    gap = np.mod(np.take_along_axis(ranked, ahead_rank, axis=1) - ranked, length)
    gap = np.where(present & (n_present >= 2), gap, np.nan)
    behind_rank = np.where(rank > 0, rank - 1, np.maximum(n_present - 1, 0))
    gap_behind = np.where(present, np.take_along_axis(gap, behind_rank, axis=1), np.nan)
    ahead_who = np.where(
        present & (n_present >= 2), np.take_along_axis(order, ahead_rank, axis=1), -1
    )

    headway = np.full((n_frames, n_people), np.nan)
    headway_behind = np.full((n_frames, n_people), np.nan)
    predecessor = np.full((n_frames, n_people), -1, dtype=np.int64)
    np.put_along_axis(headway, order, gap, axis=1)
    np.put_along_axis(headway_behind, order, gap_behind, axis=1)
    np.put_along_axis(predecessor, order, ahead_who, axis=1)

    with np.errstate(divide="ignore", invalid="ignore"):
        moving = np.isfinite(speed) & (speed >= min_speed_m_s)
        time_headway = np.where(moving, headway / np.where(moving, speed, 1.0), np.nan)
        local = 2.0 / (headway + headway_behind) if density == "voronoi" else 1.0 / headway
    local = np.where(np.isfinite(local), local, np.nan)
    return {
        "time_s": np.arange(n_frames) / rate,
        "s_m": s,
        "ds_dt_m_s": ds_dt,
        "speed_m_s": speed,
        "headway_m": headway,
        "headway_behind_m": headway_behind,
        "time_headway_s": time_headway,
        "density_1_m": local,
        "predecessor": predecessor,
        "direction": np.asarray(sign, dtype=np.int64),
    }
