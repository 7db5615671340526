"""Floor levelling (paper section 3.1, made unbiased).

The paper fits one plane ``z = a x + b y + c`` through every sample and rotates its
normal to the vertical. Markers sit at different heights (heads, shoulders, tall and
short people), and where they are seen is not uniform (a jam, occlusion), so that plane
is tilted with respect to the floor: we measured 0.05-1.4 degrees of error.

The default (``floor="robust"``) uses what is exactly true instead: every marker keeps
a constant height above the floor while it travels, so all samples satisfy
``z = a x + b y + c_k`` with one intercept ``c_k`` per fragment and shared slopes. The
fixed-effects fit demeans each fragment (a fragment that travels far weighs more, one
that does not move weighs nothing: static reflections drop out by construction) and
solves for ``a, b`` by iteratively reweighted least squares with Huber weights, so gait
bob, noise and moving ghosts do not pull it. A fragment whose height steps by more
than 5 cm between consecutive samples (it switched to another marker) is cut there,
each piece with its own intercept.

``z = 0`` cannot be seen (no marker lies on the floor); see
:attr:`~crowdmocap.geometry.options.LaneOptions.floor_height` for the rule used.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from crowdmocap.data import Capture
from crowdmocap.errors import EstimationError, InvalidDataError
from crowdmocap.geometry.lane import Alignment
from crowdmocap.geometry.options import LaneOptions

__all__ = ["FloorFit", "fit_floor", "fit_floor_details", "rotation_to_vertical"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Huber tuning constant (95 % efficiency under Gaussian noise).
_HUBER_K = 1.345
#: Height step between consecutive samples of a fragment taken as a switch of marker
#: (walking changes a marker's height by about 1 cm per 30 ms at most), metres.
_HEIGHT_JUMP_M = 0.05
#: Iterations over which the robust scale is re-estimated before being held fixed.
_SCALE_ITERATIONS = 4
#: Smallest robust noise scale in metres (keeps noise-free scenes well posed).
_MIN_SCALE_M = 1e-4
#: Root-mean-square horizontal travel of the samples within their fragments below which
#: the crowd does not move (measurement noise only, about 1 mm): the fixed-effects fit
#: then fits noise, and the plane through all samples is used instead (issue 7).
_MIN_TRAVEL_M = 0.02
#: ... provided the still markers spread over the floor in two directions (metres).
_MIN_STILL_SPREAD_M = 0.5
#: Range of plausible median marker heights for the ``"origin"`` rule, metres.
_PLAUSIBLE_MEDIAN_M = (0.8, 2.2)


@dataclass(frozen=True)
class FloorFit:
    """Result of the floor levelling.

    Parameters
    ----------
    alignment
        Rotation (normal to vertical) and vertical translation (``z = 0`` on the floor);
        no horizontal translation.
    normal
        ``(3,)`` unit floor normal in the input frame (pointing up).
    slopes
        ``(a, b)`` of ``z = a x + b y + c`` in the input frame.
    tilt_deg
        Angle between the input's z axis and the floor normal, in degrees.
    method
        ``"robust"`` or ``"regression"``.
    height_rule
        Rule that placed ``z = 0``: ``"origin"`` or ``"head"``.
    residual_scale
        Robust scale (1.4826 MAD) of the plane residuals in metres.
    n_samples
        Samples used.
    n_fragments
        Sets of samples given their own height (robust method: fragments, cut at
        height jumps, or groups); the number of fragments for the regression.
    """

    alignment: Alignment
    normal: FloatArray
    slopes: tuple[float, float]
    tilt_deg: float
    method: str
    height_rule: str
    residual_scale: float
    n_samples: int
    n_fragments: int

    def to_dict(self) -> dict[str, object]:
        """Return a JSON-ready summary (for ``summary.json``)."""
        return {
            "method": self.method,
            "height_rule": self.height_rule,
            "tilt_deg": self.tilt_deg,
            "normal": self.normal.tolist(),
            "residual_scale_m": self.residual_scale,
            "n_samples": self.n_samples,
            "n_fragments": self.n_fragments,
        }


def rotation_to_vertical(normal: FloatArray) -> FloatArray:
    """Return the smallest rotation that maps ``normal`` onto ``+z``.

    Parameters
    ----------
    normal
        ``(3,)`` vector with a positive z component (need not be unit).

    Returns
    -------
    numpy.ndarray
        ``(3, 3)`` proper rotation ``R`` with ``R @ normal / |normal| = (0, 0, 1)``; it
        turns about the horizontal axis ``normal x z``, so headings change as little as
        possible.
    """
    n = np.asarray(normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    v = np.array([n[1], -n[0], 0.0])  # n x e_z
    cos = n[2]
    skew = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    rotation = np.eye(3) + skew + skew @ skew / (1.0 + cos)
    # Re-orthonormalise against rounding.
    u, _, vt = np.linalg.svd(rotation)
    return np.asarray(u @ vt, dtype=np.float64)


def _even_rows(n: int, limit: int) -> IntArray:
    """At most ``limit`` row indices spread evenly over ``range(n)``."""
    if n <= limit:
        return np.arange(n, dtype=np.int64)
    return np.linspace(0, n - 1, limit).astype(np.int64)


def _mad_scale(residuals: FloatArray) -> float:
    return float(max(1.4826 * np.median(np.abs(residuals)), _MIN_SCALE_M))


def _fixed_effects_slopes(
    xyz: FloatArray, group: IntArray, *, max_iterations: int = 50
) -> tuple[float, float, float]:
    """Huber IRLS for ``z = a x + b y + c_group``; return ``(a, b, scale)``.

    ``group`` must be non-decreasing (samples of a group contiguous), numbered from 0.
    """
    n_groups = int(group[-1]) + 1
    counts = np.bincount(group, minlength=n_groups)
    x, y, z = (np.ascontiguousarray(xyz[:, k]) for k in range(3))
    weight = np.ones(x.size)
    slopes = np.zeros(2)
    scale = _MIN_SCALE_M

    def demean(values: FloatArray, total: FloatArray) -> FloatArray:
        means = np.bincount(group, weight * values, n_groups) / total
        return values - np.repeat(means, counts)

    for iteration in range(max_iterations):
        total = np.asarray(np.bincount(group, weight, n_groups), dtype=np.float64)
        total[total <= 0] = 1.0
        xt, yt, zt = demean(x, total), demean(y, total), demean(z, total)
        wx, wy = weight * xt, weight * yt
        # einsum, not BLAS: threaded dot products of 1-D arrays are slow on busy machines.
        sxx, sxy, syy = (np.einsum("i,i->", u, v) for u, v in ((wx, xt), (wx, yt), (wy, yt)))
        normal_matrix = np.array([[sxx, sxy], [sxy, syy]])
        rhs = np.array([np.einsum("i,i->", wx, zt), np.einsum("i,i->", wy, zt)])
        spread = np.trace(normal_matrix) / max(weight.sum(), 1.0)
        if spread < 1e-6 or np.linalg.cond(normal_matrix) > 1e8:
            raise EstimationError(
                "Cannot level the floor: the markers do not travel horizontally in two "
                f"directions (mean within-fragment spread {np.sqrt(spread):.3g} m).",
                hint="give a capture where people walk along the lane (check its units, "
                '--units mm|cm|m), or set lane.floor = "regression"',
            )
        new = np.linalg.solve(normal_matrix, rhs)
        residual = zt - new[0] * xt - new[1] * yt
        if iteration < _SCALE_ITERATIONS:  # then frozen: IRLS with a fixed scale
            scale = _mad_scale(residual)
        threshold = _HUBER_K * scale
        magnitude = np.abs(residual)
        weight = threshold / np.maximum(magnitude, threshold)
        converged = np.max(np.abs(new - slopes)) < 1e-9
        slopes = new
        if converged:
            break
    return float(slopes[0]), float(slopes[1]), scale


def _within_group_travel(xy: FloatArray, group: IntArray) -> float:
    """Root-mean-square horizontal distance of samples from their group's mean, metres.

    ``group`` must be non-decreasing and numbered from 0.
    """
    counts = np.bincount(group)
    means = np.stack([np.bincount(group, xy[:, k]) for k in range(2)], axis=1)
    centred = xy - np.repeat(means / np.maximum(counts, 1)[:, None], counts, axis=0)
    return float(np.sqrt(np.mean(np.sum(centred * centred, axis=1))))


def _regression_slopes(xyz: FloatArray) -> tuple[float, float, float]:
    """The paper's plane ``z = a x + b y + c`` through all samples (ordinary LSQ)."""
    design = np.column_stack((xyz[:, 0], xyz[:, 1], np.ones(len(xyz))))
    coef, *_ = np.linalg.lstsq(design, xyz[:, 2], rcond=None)
    residual = xyz[:, 2] - design @ coef
    return float(coef[0]), float(coef[1]), _mad_scale(residual)


def _floor_offset(heights: FloatArray, options: LaneOptions) -> tuple[float, str]:
    """Vertical translation putting the floor at ``z = 0``, and the rule used.

    ``heights`` are levelled sample heights with the floor through the input origin.
    """
    rule = options.floor_height
    if rule == "auto":
        median = float(np.median(heights))
        low, high = _PLAUSIBLE_MEDIAN_M
        rule = "origin" if low <= median <= high else "head"
    if rule == "origin":
        return 0.0, "origin"
    # Head markers are one of four markers and the highest: the centre of the top
    # quarter of the samples is the median head level.
    head_level = float(np.quantile(heights, 0.875))
    return options.head_height - head_level, "head"


def _height_groups(
    fragment: IntArray, z: FloatArray, groups: IntArray | None, n_fragments: int
) -> IntArray:
    """Number the sets of samples that share one height, ``0..n-1``.

    A run is a piece of a fragment between height jumps (a fragment that switches to
    another marker is cut where its height steps by more than ``_HEIGHT_JUMP_M``).
    Without ``groups`` every run has its own height. With ``groups`` (one id per
    fragment, -1 for none), the first run of every fragment of a group shares the
    group's height; the other runs keep their own.
    """
    same_fragment = fragment[1:] == fragment[:-1]
    jump = np.abs(np.diff(z)) > _HEIGHT_JUMP_M
    run = np.concatenate(([0], np.cumsum(~same_fragment | jump))).astype(np.int64)
    if groups is None:
        return run
    groups = np.asarray(groups, dtype=np.int64)
    if groups.shape != (n_fragments,):
        raise InvalidDataError(
            f"Expected groups of shape ({n_fragments},) (one per fragment), but got "
            f"{groups.shape}.",
            hint="pass one group id per fragment of the capture, -1 for none",
        )
    # The first run of a fragment is the one with no jump before it in that fragment.
    first_in_fragment = np.concatenate(([True], ~same_fragment))
    jumps_so_far = np.cumsum(np.concatenate(([False], jump & same_fragment)))
    jumps_at_start = np.maximum.accumulate(np.where(first_in_fragment, jumps_so_far, 0))
    in_first_run = jumps_so_far == jumps_at_start
    shared = in_first_run & (groups[fragment] >= 0)
    key = np.where(shared, groups[fragment], int(groups.max(initial=-1)) + 1 + run)
    return np.unique(key, return_inverse=True)[1].astype(np.int64)


def fit_floor_details(
    capture: Capture, *, options: LaneOptions, groups: IntArray | None = None
) -> FloorFit:
    """Level the floor of a capture and say how.

    Parameters
    ----------
    capture
        The capture, in metres in the input frame.
    options
        ``options.floor`` picks the method, ``options.floor_height`` the ``z = 0`` rule,
        ``options.max_samples`` the subsample size.
    groups
        Optional ``(n_fragments,)`` id per fragment of fragments known to hold the same
        marker (after labeling: ``participant * n_markers + marker``; -1 for none). The
        fragments of a group then share one height, which lets a marker's fragments
        all around the lane level the floor even when each fragment travels little (a
        jam). Default: every fragment has its own height.

    Returns
    -------
    FloorFit
        The alignment and facts about the fit.

    Raises
    ------
    EstimationError
        When the capture holds too few samples, or they do not move horizontally.

    Warns
    -----
    UserWarning
        When the robust method is asked for but the markers barely move (a crowd
        standing still): the plane through all samples is used instead.
    """
    if capture.n_samples < 10:
        raise EstimationError(
            f"Cannot level the floor from {capture.n_samples} samples; expected at least 10.",
            path=capture.source or None,
            hint="check that the capture holds marker data",
        )
    rows = _even_rows(capture.n_samples, options.max_samples)
    sampled = np.asarray(capture.samples[rows], dtype=np.float64)
    # Centre for conditioning; slopes do not change.
    xyz = sampled - np.median(sampled, axis=0)
    method = options.floor
    if options.floor == "regression":
        a, b, scale = _regression_slopes(xyz)
        n_fragments = capture.n_fragments
    else:
        fragment = capture.sample_fragment()[rows]
        counts = np.bincount(fragment, minlength=capture.n_fragments)
        keep = counts[fragment] >= 2
        if keep.sum() < 10:
            raise EstimationError(
                "Cannot level the floor: fewer than 10 samples lie in fragments of two "
                "samples or more.",
                path=capture.source or None,
                hint='set lane.floor = "regression"',
            )
        kept, kept_xyz = fragment[keep], xyz[keep]
        group = _height_groups(kept, kept_xyz[:, 2], groups, capture.n_fragments)
        order = np.argsort(group, kind="stable")
        travel = _within_group_travel(kept_xyz[order, :2], group[order])
        across = float(np.sqrt(max(np.linalg.eigvalsh(np.cov(xyz[:, :2].T))[0], 0.0)))
        if travel < _MIN_TRAVEL_M and across < _MIN_STILL_SPREAD_M:
            raise EstimationError(
                "Cannot level the floor: the markers do not travel horizontally in two "
                f"directions (root-mean-square travel {travel:.3g} m within fragments, "
                f"spread {across:.3g} m across the capture).",
                path=capture.source or None,
                hint="give a capture where people walk along the lane (check its units, "
                "--units mm|cm|m)",
            )
        if travel < _MIN_TRAVEL_M:
            warnings.warn(
                f"The markers barely move (root-mean-square travel {travel:.3g} m within "
                "their fragments): the floor is levelled by one plane through all the "
                "samples (the paper's regression), which is tilted when the people do not "
                "stand all around the lane.",
                UserWarning,
                stacklevel=2,
            )
            a, b, scale = _regression_slopes(xyz)
            method = "regression"
        else:
            a, b, scale = _fixed_effects_slopes(kept_xyz[order], group[order])
        n_fragments = int(group.max()) + 1
    normal = np.array([-a, -b, 1.0]) / np.sqrt(1.0 + a * a + b * b)
    rotation = rotation_to_vertical(normal)
    heights = sampled[:, 0] * normal[0] + sampled[:, 1] * normal[1] + sampled[:, 2] * normal[2]
    offset, rule = _floor_offset(heights, options)
    alignment = Alignment(rotation, np.array([0.0, 0.0, offset]))
    tilt = float(np.degrees(np.arccos(np.clip(normal[2], -1.0, 1.0))))
    return FloorFit(
        alignment=alignment,
        normal=normal,
        slopes=(a, b),
        tilt_deg=tilt,
        method=method,
        height_rule=rule,
        residual_scale=scale,
        n_samples=int(rows.size),
        n_fragments=n_fragments,
    )


def fit_floor(
    capture: Capture, *, options: LaneOptions, groups: IntArray | None = None
) -> Alignment:
    """Return the rotation that levels the floor and puts it at ``z = 0``.

    See :func:`fit_floor_details` for the parameters; this returns only its
    ``alignment`` (rotation plus vertical translation, no horizontal translation).
    """
    return fit_floor_details(capture, options=options, groups=groups).alignment
