"""Where the crowd walks across the lane, place by place, for the trial's ends.

A fitted lane is not the walked path: on the CroMa ovals the walkers swing 0.2-0.25 m
outwards at both ends of the oval and keep close to the centre line along the
straights. Before a participant's first sample and after its last, its place across the
lane is held at its own level (:func:`~crowdmocap.reconstruction.lane_fill.extend_ends`);
:func:`bend_ends` adds a share of the crowd's swing between the place where the
participant was last seen and where its end takes it. Tried offline on the outputs of
44 replays of the real oval (ends of 0.5 s or more, against the truth), half the swing
lowers the across-lane error of the ends (RMS 80 -> 74 mm, 99th percentile 268 -> 229
mm on 27 replays; 74 -> 73 and 233 -> 195 mm on 17 others); the whole swing is too
much (the walkers keep their own offsets from the crowd's path), and in interior gaps,
bridged from both sides, any share makes it worse (RMS 54 -> 62 mm at half).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

__all__ = ["BIN_M", "MIN_SAMPLES", "bend_ends", "lateral_profile", "profile_at"]

#: Length (m) of lane over which the crowd's place across it is averaged ...
BIN_M = 0.25
#: ... from this many measured frames at least (else the bin is unknown).
MIN_SAMPLES = 50


def lateral_profile(
    s: FloatArray, d: FloatArray, has: BoolArray, length: float, origin: float = 0.0
) -> FloatArray:
    """Mean place across the lane of every measured centre, per :data:`BIN_M` of lane.

    Parameters
    ----------
    s, d
        ``(n, n_participants)`` place along (any lap) and across the lane.
    has
        ``(n, n_participants)`` frames measured.
    length
        Lane length (m).
    origin
        Where along the lane the first bin starts (a place taken from the data, e.g.
        its first sample, keeps the result the same when the data are turned about the
        centre of a circular lane).

    Returns
    -------
    FloatArray
        ``(n_bins,)`` mean ``d`` per bin (bin ``k`` from ``origin + k * length /
        n_bins``), NaN where fewer than :data:`MIN_SAMPLES` frames fall.
    """
    n_bins = max(1, round(length / BIN_M))
    ok = has & np.isfinite(s) & np.isfinite(d)
    k = np.minimum((np.mod(s[ok] - origin, length) / length * n_bins).astype(np.int64), n_bins - 1)
    counts = np.bincount(k, minlength=n_bins)
    sums = np.bincount(k, d[ok], minlength=n_bins)
    return np.where(counts >= MIN_SAMPLES, sums / np.maximum(counts, 1), np.nan)


def profile_at(
    profile: FloatArray, s: FloatArray, length: float, origin: float = 0.0
) -> FloatArray:
    """The profile at places ``s`` (periodic linear interpolation over the known bins).

    ``origin`` as for :func:`lateral_profile`; 0 everywhere when no bin is known.
    """
    n_bins = profile.size
    known = np.flatnonzero(np.isfinite(profile))
    if known.size == 0:
        return np.zeros(np.shape(s))
    centres = (known + 0.5) * length / n_bins
    return np.asarray(
        np.interp(np.mod(s - origin, length), centres, profile[known], period=length),
        dtype=np.float64,
    )


def bend_ends(
    d: FloatArray,
    s: FloatArray,
    has: BoolArray,
    profile: FloatArray,
    *,
    length: float,
    share: float,
    origin: float = 0.0,
) -> FloatArray:
    """Add ``share`` of the crowd's swing across the lane to every participant's ends.

    Before its first measured frame ``f`` and after its last, a participant's ``d``
    moves by ``share * (profile(s(t)) - profile(s(f)))``.

    Parameters
    ----------
    d, s
        ``(n, n_participants)`` gap-free place across and along the lane.
    has
        ``(n, n_participants)`` frames measured.
    profile
        :func:`lateral_profile` of the trial.
    length
        Lane length (m).
    share
        Share of the swing added (0: ``d`` unchanged).
    origin
        The profile's origin (:func:`lateral_profile`).

    Returns
    -------
    FloatArray
        A copy of ``d`` with the ends bent.
    """
    out = np.array(d, dtype=np.float64, copy=True)
    if share == 0 or not np.isfinite(profile).any():
        return out
    n = has.shape[0]
    frames = np.arange(n)[:, None]
    any_seen = has.any(axis=0)
    first = np.where(any_seen, np.argmax(has, axis=0), 0)
    last = np.where(any_seen, n - 1 - np.argmax(has[::-1], axis=0), n - 1)
    cols = np.arange(has.shape[1])
    base_first = profile_at(profile, s[first, cols], length, origin)
    base_last = profile_at(profile, s[last, cols], length, origin)
    before = (frames < first) & any_seen
    after = (frames > last) & any_seen
    ends = before | after
    if not ends.any():
        return out
    rows, cols_e = np.nonzero(ends)
    base = np.where(before[rows, cols_e], base_first[cols_e], base_last[cols_e])
    out[rows, cols_e] += share * (profile_at(profile, s[rows, cols_e], length, origin) - base)
    return out
