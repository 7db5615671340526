"""Position error statistics and the paper's section 4.2 figures.

Truth comes before estimate in every comparison. Participants are matched by id when
both hold the same ids, and otherwise up to relabelling (Hungarian assignment on the
mean horizontal distance), so an estimate that names its participants ``P01``,
``P02``... is compared with the right true participant.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment

from crowdmocap.data import Trajectories
from crowdmocap.errors import InvalidDataError
from crowdmocap.geometry.lane import Lane

__all__ = [
    "floor_tilt_error",
    "match_by_distance",
    "match_participants",
    "position_error",
    "position_errors",
    "theta_r_differences",
    "theta_r_statistics",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Cost of pairing two participants never seen together (metres).
_NO_OVERLAP_COST = 1e6
_THETA_R_KEYS = (
    "theta_mean_diff_rad",
    "theta_std_rad",
    "theta_max_rad",
    "r_mean_diff_m",
    "r_std_m",
    "r_max_m",
)


def _check_frames(truth: Trajectories, estimate: Trajectories) -> None:
    if truth.n_frames != estimate.n_frames:
        raise InvalidDataError(
            f"Expected truth and estimate over the same frames, but got {truth.n_frames} "
            f"and {estimate.n_frames} frames.",
            hint="compare a reconstruction with the truth of the same trial",
        )


def match_participants(truth: Trajectories, estimate: Trajectories) -> dict[str, str]:
    """Pair true participants with estimated ones.

    Parameters
    ----------
    truth, estimate
        Trajectories of the same frames, in the same frame of reference.

    Returns
    -------
    dict
        ``{true id: estimated id}``. When both hold the same set of ids, the identity.
        Otherwise the assignment minimising the sum of mean horizontal distances
        (over frames where both are finite) is used; a true participant left without a
        partner (fewer estimated than true), or whose only partner never overlaps it in
        time, is absent from the mapping.
    """
    _check_frames(truth, estimate)
    if set(truth.participants) == set(estimate.participants):
        return {p: p for p in truth.participants}
    match = match_by_distance(truth.positions, estimate.positions)
    return {
        truth.participants[r]: estimate.participants[int(match[r])]
        for r in np.flatnonzero(match >= 0)
    }


def match_by_distance(truth: FloatArray, estimate: FloatArray) -> IntArray:
    """Pair participants up to relabelling by their mean horizontal distance.

    Parameters
    ----------
    truth, estimate
        ``(n_frames, n_truth, >= 2)`` and ``(n_frames, n_estimate, >= 2)`` positions
        of the same frames, NaN where missing.

    Returns
    -------
    numpy.ndarray
        ``(n_truth,)`` index of the estimated participant paired with each true one
        (Hungarian assignment minimising the sum of mean distances over the frames
        where both are finite), -1 when left without a partner or when its partner
        never overlaps it in time.
    """
    n_truth, n_estimate = truth.shape[1], estimate.shape[1]
    counts = np.zeros((n_truth, n_estimate), dtype=np.int64)
    mean = np.zeros(counts.shape)
    others = estimate[:, :, :2]
    for k in range(n_truth):  # bounded loop: memory n_frames x n_estimate
        dist = np.sqrt(((others - truth[:, k, None, :2]) ** 2).sum(axis=-1))
        both = np.isfinite(dist)
        counts[k] = both.sum(axis=0)
        mean[k] = np.where(both, dist, 0.0).sum(axis=0) / np.maximum(counts[k], 1)
    cost = np.where(counts > 0, mean, _NO_OVERLAP_COST)
    rows, cols = linear_sum_assignment(cost)
    out = np.full(n_truth, -1, dtype=np.int64)
    good = counts[rows, cols] > 0
    out[rows[good]] = cols[good]
    return out


def _aligned(truth: Trajectories, estimate: Trajectories) -> tuple[FloatArray, FloatArray]:
    """``(n_frames, n_truth, 3)`` truth and the matched estimate (NaN when unmatched)."""
    mapping = match_participants(truth, estimate)
    index = {p: k for k, p in enumerate(estimate.participants)}
    matched = np.full(truth.positions.shape, np.nan)
    for k, p in enumerate(truth.participants):
        if p in mapping:
            matched[:, k] = estimate.positions[:, index[mapping[p]]]
    return np.asarray(truth.positions), matched


def position_errors(
    truth: Trajectories, estimate: Trajectories, *, horizontal: bool = True
) -> FloatArray:
    """Per participant-frame distance in metres, ``(n_frames, n_truth_participants)``.

    NaN where the truth is missing; ``inf`` where the truth is finite but the estimate
    is missing (or the participant is unmatched).
    """
    true_xyz, est_xyz = _aligned(truth, estimate)
    axes = 2 if horizontal else 3
    diff = est_xyz[..., :axes] - true_xyz[..., :axes]
    error = np.sqrt((diff**2).sum(axis=-1))
    truth_ok = np.isfinite(true_xyz[..., :axes]).all(axis=-1)
    error = np.where(truth_ok & ~np.isfinite(error), np.inf, error)
    return np.where(truth_ok, error, np.nan)


def position_error(
    truth: Trajectories, estimate: Trajectories, *, horizontal: bool = True
) -> dict[str, float]:
    """Statistics of the position error over every participant-frame of the truth.

    Parameters
    ----------
    truth, estimate
        Trajectories of the same frames, in the same (lane) frame; participants are
        matched by :func:`match_participants`.
    horizontal
        Distance in the horizontal plane (default) or in 3-D.

    Returns
    -------
    dict
        ``mean_m``, ``median_m``, ``p99_m``, ``max_m``, ``rms_m`` over the
        participant-frames where both are finite (NaN when there are none);
        ``n_evaluated`` such participant-frames; ``n_missing`` participant-frames where
        the truth is finite and the estimate is not (failures, left out of the
        statistics); ``missing_share`` = n_missing / (n_evaluated + n_missing).
    """
    error = position_errors(truth, estimate, horizontal=horizontal)
    finite = error[np.isfinite(error)]
    n_missing = int(np.isinf(error).sum())
    n_total = finite.size + n_missing
    stats = {
        "mean_m": float(finite.mean()) if finite.size else float("nan"),
        "median_m": float(np.median(finite)) if finite.size else float("nan"),
        "p99_m": float(np.quantile(finite, 0.99)) if finite.size else float("nan"),
        "max_m": float(finite.max()) if finite.size else float("nan"),
        "rms_m": float(np.sqrt(np.mean(finite**2))) if finite.size else float("nan"),
        "n_evaluated": int(finite.size),
        "n_missing": n_missing,
        "missing_share": float(n_missing / n_total) if n_total else float("nan"),
    }
    return stats


def theta_r_differences(
    reference: Trajectories, estimate: Trajectories, lane: Lane
) -> dict[str, float]:
    """The paper's section 4.2 comparison along and across the lane.

    Parameters
    ----------
    reference
        Trajectories taken as reference (the paper: the reconstruction of the good
        trial), lane frame.
    estimate
        Trajectories compared with it (the reconstruction of the degraded trial).
    lane
        The lane of the lane frame. For a circle, ``theta`` is the polar angle and ``r``
        the distance to the centre; for any lane ``theta = s / R`` and ``r = R + d`` with
        ``R = lane.mean_radius``, so the differences are ``|delta s| / R`` and ``|delta d|``.

    Returns
    -------
    dict
        ``theta_mean_diff_rad``, ``theta_std_rad``, ``theta_max_rad`` (mean, standard
        deviation and maximum of ``|delta theta|``, wrapped to ``[0, pi]``),
        ``r_mean_diff_m``, ``r_std_m``, ``r_max_m`` (same for ``|delta r|``), over the
        participant-frames where both are finite, and ``n_evaluated``.
    """
    ref_xyz, est_xyz = _aligned(reference, estimate)
    s_ref, d_ref = lane.to_lane(ref_xyz[..., :2])
    s_est, d_est = lane.to_lane(est_xyz[..., :2])
    delta_s = np.mod(s_est - s_ref + 0.5 * lane.length, lane.length) - 0.5 * lane.length
    radius = lane.mean_radius
    d_theta = delta_s / radius
    d_r = d_est - d_ref
    ok = np.isfinite(d_theta) & np.isfinite(d_r)
    return {**theta_r_statistics(d_theta[ok], d_r[ok]), "n_evaluated": int(ok.sum())}


def theta_r_statistics(d_theta: FloatArray, d_r: FloatArray) -> dict[str, float]:
    """Mean, standard deviation and maximum of ``|d_theta|`` and ``|d_r|``.

    Parameters
    ----------
    d_theta, d_r
        ``(n,)`` finite angle (rad) and radius (m) differences of the same
        participant-frames.

    Returns
    -------
    dict
        The keys of the paper's section 4.2 figures: ``theta_mean_diff_rad``,
        ``theta_std_rad``, ``theta_max_rad``, ``r_mean_diff_m``, ``r_std_m``,
        ``r_max_m``; NaN when ``n == 0``.
    """
    t, r = np.abs(d_theta), np.abs(d_r)
    if t.size == 0:
        return dict.fromkeys(_THETA_R_KEYS, float("nan"))
    return {
        "theta_mean_diff_rad": float(t.mean()),
        "theta_std_rad": float(t.std()),
        "theta_max_rad": float(t.max()),
        "r_mean_diff_m": float(r.mean()),
        "r_std_m": float(r.std()),
        "r_max_m": float(r.max()),
    }


def floor_tilt_error(truth_rotation: FloatArray, estimate_rotation: FloatArray) -> float:
    """Angle in degrees between the true and estimated floor normals.

    Parameters
    ----------
    truth_rotation, estimate_rotation
        ``(3, 3)`` rotations of the input-to-lane-frame transforms (``alignment.json``);
        their third rows are the floor normals in the input frame.
    """
    a = np.asarray(truth_rotation, dtype=np.float64)
    b = np.asarray(estimate_rotation, dtype=np.float64)
    if a.shape != (3, 3) or b.shape != (3, 3):
        raise InvalidDataError(f"Expected two (3, 3) rotations, but got {a.shape} and {b.shape}.")
    return float(np.degrees(np.arctan2(np.linalg.norm(np.cross(a[2], b[2])), a[2] @ b[2])))
