"""Fitting the lane's centre line to horizontal marker positions.

A circle is a stadium with no straights, so both shapes share one geometric fit: the
parameters ``(cx, cy, angle, straight_length, radius)`` minimise a robust (soft-L1)
sum of the signed distances of the points to the stadium's centre line (reweighted
Gauss-Newton with an analytic Jacobian), so ghosts and reflections lose their pull.
Initial values come from an algebraic (Kåsa) circle fit, trimmed once of points far
from it, and, for an oval, from several starts (both principal axes of the points)
tried on a subsample. The final fit leaves out points further than ``max(4 sigma,
0.3 m)`` from the centre line, so that many outliers pulling the same way (a long
static reflection) cannot drag it either.

``shape="auto"`` fits both and keeps the oval when its straights are longer than
``max(0.10 m, 0.05 radius)`` **and** its robust residual scale is below 0.8 times the
circle's; a circle walked by people gives straights near 0 and the same residual.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from crowdmocap.errors import EstimationError, InvalidDataError
from crowdmocap.geometry.lane import Alignment, CircleLane, Lane, OvalLane
from crowdmocap.geometry.options import LaneOptions

__all__ = ["LANE_POINTS", "LaneFit", "fit_lane", "fit_lane_details"]

FloatArray = NDArray[np.float64]

#: Soft-L1 scale in metres: residuals beyond it (ghosts, reflections) lose weight.
_F_SCALE_M = 0.10
#: An oval is kept only if its straights exceed this and the next two criteria hold.
_MIN_STRAIGHT_M = 0.10
_MIN_STRAIGHT_SHARE = 0.05
_RESIDUAL_GAIN = 0.8
#: Smallest spread of the points across their main direction (a closed lane), metres.
_MIN_SPREAD_M = 0.1
#: Smallest distance from the centre line at which points are trimmed, metres.
_TRIM_MIN_M = 0.3
#: Points used by the lane fit (centre precision about 1 mm), and by its multi-start.
LANE_POINTS = 30_000
_COARSE_POINTS = 5_000


@dataclass(frozen=True)
class LaneFit:
    """Result of the lane fit.

    Parameters
    ----------
    lane
        The lane, centred on the origin of the lane frame.
    alignment
        Rigid transform from the levelled frame to the lane frame: a turn about z
        (straights of an oval onto the x axis) and a horizontal translation (centre to
        the origin); z is unchanged.
    center
        ``(x, y)`` of the lane centre in the levelled input frame, metres.
    angle
        Direction of the straights in the levelled frame, radians in
        ``(-pi/2, pi/2]`` (0 for a circle).
    residual_scale
        Robust scale (1.4826 MAD) of the points' distances to the centre line, metres.
    scores
        Residual scale of each shape fitted (``{"circle": ..., "oval": ...}``).
    n_points
        Points used.
    """

    lane: Lane
    alignment: Alignment
    center: tuple[float, float]
    angle: float
    residual_scale: float
    scores: dict[str, float]
    n_points: int

    def to_dict(self) -> dict[str, object]:
        """Return a JSON-ready summary (for ``summary.json``)."""
        return {
            "lane": self.lane.to_dict(),
            "center_levelled_m": list(self.center),
            "angle_rad": self.angle,
            "residual_scale_m": self.residual_scale,
            "scores_m": dict(self.scores),
            "n_points": self.n_points,
        }


def _rot(angle: float) -> FloatArray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s], [s, c]])


def _local(params: FloatArray, xy: FloatArray) -> tuple[FloatArray, ...]:
    """Points in the oval frame: along the straights ``u``, across ``v``, arc offset."""
    cx, cy, angle, straight, _ = params
    c, s = np.cos(angle), np.sin(angle)
    px, py = xy[:, 0] - cx, xy[:, 1] - cy
    u = c * px + s * py
    v = -s * px + c * py
    half = 0.5 * straight
    arc_x = u - np.clip(u, -half, half)  # 0 on the straights
    return u, v, arc_x, np.hypot(arc_x, v)


def _stadium_distance(params: FloatArray, xy: FloatArray) -> FloatArray:
    """Signed distances of the points to the stadium's centre line."""
    return _local(params, xy)[3] - params[4]


def _jacobian_at(params: FloatArray, local: tuple[FloatArray, ...]) -> FloatArray:
    """``(n, 5)`` Jacobian of :func:`_stadium_distance` from :func:`_local` coordinates."""
    angle = params[2]
    c, s = np.cos(angle), np.sin(angle)
    u, v, arc_x, rho = local
    safe = np.where(rho > 0, rho, 1.0)
    nu = np.where(rho > 0, arc_x / safe, 0.0)  # outward normal in the oval frame
    nv = np.where(rho > 0, v / safe, 1.0)
    jac = np.empty((u.shape[0], 5))
    # d depends on the point through the outward normal n: dd/dc = -n (world frame).
    jac[:, 0] = -(c * nu - s * nv)
    jac[:, 1] = -(s * nu + c * nv)
    jac[:, 2] = nu * v - nv * u
    jac[:, 3] = -0.5 * np.abs(nu)
    jac[:, 4] = -1.0
    return jac


def _mad(values: FloatArray) -> float:
    return float(1.4826 * np.median(np.abs(values - np.median(values))))


def _kasa(xy: FloatArray) -> tuple[FloatArray, float]:
    """Algebraic circle fit ``x^2 + y^2 + D x + E y + F = 0``; (centre, radius)."""
    design = np.column_stack((xy, np.ones(len(xy))))
    rhs = -(xy**2).sum(axis=1)
    (d_coef, e_coef, f_coef), *_ = np.linalg.lstsq(design, rhs, rcond=None)
    center = np.array([-d_coef / 2, -e_coef / 2])
    radius_sq = center @ center - f_coef
    if not np.isfinite(radius_sq) or radius_sq <= 0:
        raise EstimationError(
            "Cannot fit a lane: the horizontal positions do not lie around a centre.",
            hint="give lane.center and lane.radius in the configuration",
        )
    return center, float(np.sqrt(radius_sq))


def _robust_circle_start(xy: FloatArray) -> tuple[FloatArray, float, FloatArray]:
    """Kåsa fit, trimmed once of far points; return (centre, radius, inlier mask)."""
    center, radius = _kasa(xy)
    dist = np.hypot(*(xy - center).T) - radius
    inlier = np.abs(dist - np.median(dist)) <= max(3.0 * _mad(dist), 0.05)
    if inlier.sum() >= 10:
        center, radius = _kasa(xy[inlier])
        dist = np.hypot(*(xy - center).T) - radius
        inlier = np.abs(dist - np.median(dist)) <= max(3.0 * _mad(dist), 0.05)
    return center, radius, inlier


def _solve(
    xy: FloatArray, start: FloatArray, free: NDArray[np.bool_], *, max_iterations: int = 60
) -> FloatArray:
    """Robust geometric fit of the free parameters, the others held at ``start``.

    Minimises the soft-L1 cost ``sum 2 (sqrt(1 + (d / f)^2) - 1)`` of the distances
    ``d`` to the centre line by iteratively reweighted Gauss-Newton steps (weights
    ``1 / sqrt(1 + (d / f)^2)``, step halving until the cost falls). This is the
    problem ``scipy.optimize.least_squares(loss="soft_l1")`` solves, at a fraction of
    its cost per iteration for five parameters and tens of thousands of points.
    """
    params = start.astype(np.float64).copy()
    if not free.any():
        return params
    lower = np.array([-np.inf, -np.inf, -np.inf, 0.0, 1e-3])
    # The point-wise terms at the current parameters are those of the last accepted
    # trial: each iteration maps the points into the oval frame once per cost.
    local, dist, root, cost = _evaluate(params, xy)
    for _ in range(max_iterations):
        weight = 1.0 / root
        jac = _jacobian_at(params, local)[:, free]
        normal_matrix = jac.T @ (weight[:, None] * jac)
        gradient = jac.T @ (weight * dist)
        # A whisper of damping keeps undetermined directions (the straights'
        # direction of a near-circle) where they are.
        damping = 1e-9 * np.trace(normal_matrix) / normal_matrix.shape[0] + 1e-300
        step = -np.linalg.solve(normal_matrix + damping * np.eye(len(gradient)), gradient)
        for _ in range(20):
            trial = params.copy()
            trial[free] += step
            trial = np.maximum(trial, lower)
            trial_terms = _evaluate(trial, xy)
            if trial_terms[3] <= cost:
                break
            step = 0.5 * step
        else:
            break
        moved = np.max(np.abs(trial - params))
        params, (local, dist, root, cost) = trial, trial_terms
        if moved < 1e-6:
            break
    return params


def _refine(xy: FloatArray, params: FloatArray, free: NDArray[np.bool_]) -> FloatArray:
    """Drop the points far from the fitted centre line, then fit again.

    Soft-L1 bounds the pull of each outlier but not of many outliers pulling the same
    way (a long static reflection, ghosts in the middle of a ring). Points further
    than ``max(4 sigma, 0.3 m)`` from the centre line (sigma: robust residual scale)
    are left out of the final fit.
    """
    dist = _stadium_distance(params, xy)
    limit = max(4.0 * 1.4826 * float(np.median(np.abs(dist))), _TRIM_MIN_M)
    inlier = np.abs(dist) <= limit
    if inlier.sum() < 10 or inlier.all():
        return params
    return _solve(xy[inlier], params, free)


def _fit_circle(xy: FloatArray, options: LaneOptions) -> FloatArray:
    if options.center is not None:
        center = np.asarray(options.center, dtype=np.float64)
        radius = (
            options.radius
            if options.radius is not None
            else float(np.median(np.hypot(*(xy - center).T)))
        )
    else:
        center, radius, _ = _robust_circle_start(xy)
        if options.radius is not None:
            radius = options.radius
    start = np.array([center[0], center[1], 0.0, 0.0, radius])
    free = np.array([options.center is None] * 2 + [False, False, options.radius is None])
    return _refine(xy, _solve(xy, start, free), free)


def _oval_starts(xy: FloatArray, options: LaneOptions) -> list[FloatArray]:
    """Starting points of the oval fit: both principal axes, from extents and a circle."""
    if options.center is not None:
        center = np.asarray(options.center, dtype=np.float64)
        inlier = np.ones(len(xy), dtype=bool)
        radius0 = float(np.median(np.hypot(*(xy - center).T)))
    else:
        center, radius0, inlier = _robust_circle_start(xy)
    rel = xy[inlier] - center
    eigval, eigvec = np.linalg.eigh(np.cov(rel.T))
    major = eigvec[:, int(np.argmax(eigval))]
    starts = []
    for turn in (0.0, 0.5 * np.pi):
        angle = float(np.arctan2(major[1], major[0])) + turn
        local = rel @ _rot(angle)  # columns: along the straights, across them
        extent_u = float(np.quantile(np.abs(local[:, 0]), 0.98))
        extent_v = float(np.quantile(np.abs(local[:, 1]), 0.98))
        band = 2.0 * _mad(np.abs(local[:, 1]))
        guesses = [
            (max(2.0 * (extent_u - extent_v), 0.01), max(extent_v - band, 0.1)),
            (0.5 * radius0, 0.85 * radius0),
        ]
        for straight, radius in guesses:
            starts.append(
                np.array(
                    [
                        center[0],
                        center[1],
                        angle,
                        straight if options.straight_length is None else options.straight_length,
                        radius if options.radius is None else options.radius,
                    ]
                )
            )
    return starts


def _fit_oval(
    xy: FloatArray, options: LaneOptions, circle: FloatArray | None = None
) -> FloatArray:
    free = np.array(
        [options.center is None] * 2
        + [True, options.straight_length is None, options.radius is None]
    )
    # Several starts on a small subsample, then the best refined on all points.
    coarse = xy[np.linspace(0, len(xy) - 1, min(len(xy), _COARSE_POINTS)).astype(np.int64)]
    candidates = [_solve(coarse, start, free) for start in _oval_starts(coarse, options)]
    params = min(candidates, key=lambda params: _robust_cost(params, coarse))
    # A near-circle makes the straights' direction undetermined and the refinement
    # slow; when the coarse oval would lose to the circle anyway, it is not refined.
    if circle is None or _oval_wins(params, circle, coarse):
        params = _refine(xy, _solve(xy, params, free), free)
    # The straights' direction is defined modulo pi.
    params[2] = float(np.mod(params[2] + 0.5 * np.pi, np.pi) - 0.5 * np.pi)
    if params[2] <= -0.5 * np.pi + 1e-15:
        params[2] += np.pi
    return params


def _oval_wins(oval: FloatArray, circle: FloatArray, xy: FloatArray) -> bool:
    """The ``shape="auto"`` criterion (see the module docstring)."""
    long_enough = oval[3] > max(_MIN_STRAIGHT_M, _MIN_STRAIGHT_SHARE * oval[4])
    better = _residual_scale(oval, xy) < _RESIDUAL_GAIN * _residual_scale(circle, xy)
    return bool(long_enough and better)


def _robust_cost(params: FloatArray, xy: FloatArray) -> float:
    """Soft-L1 cost of the fit (what :func:`_solve` minimises)."""
    return _evaluate(params, xy)[3]


def _evaluate(
    params: FloatArray, xy: FloatArray
) -> tuple[tuple[FloatArray, ...], FloatArray, FloatArray, float]:
    """The points' :func:`_local` coordinates, distances, ``sqrt(1 + (d / f)^2)`` and cost."""
    local = _local(params, xy)
    dist = local[3] - params[4]
    root = np.sqrt(1.0 + (dist / _F_SCALE_M) ** 2)
    return local, dist, root, float(np.sum(2.0 * (root - 1.0)))


def _residual_scale(params: FloatArray, xy: FloatArray) -> float:
    return float(1.4826 * np.median(np.abs(_stadium_distance(params, xy))))


def fit_lane_details(xy: FloatArray, *, options: LaneOptions) -> LaneFit:
    """Fit the lane to horizontal positions in the levelled frame and say how.

    Parameters
    ----------
    xy
        ``(n, 2)`` horizontal positions in metres in the levelled frame (NaN rows are
        dropped); at most 30,000 (or ``options.max_samples``) evenly spaced rows are
        used.
    options
        ``shape``, and ``center`` / ``radius`` / ``straight_length`` when known (they
        are used as given, the centre in the levelled frame).

    Returns
    -------
    LaneFit
        The lane, the levelled-to-lane transform and fit facts.

    Raises
    ------
    InvalidDataError
        When ``xy`` is not ``(n, 2)``.
    EstimationError
        When there are too few points or they do not surround a centre.
    """
    xy = np.asarray(xy, dtype=np.float64)
    if xy.ndim != 2 or xy.shape[1] != 2:
        raise InvalidDataError(f"Expected xy of shape (n, 2), but got {xy.shape}.")
    xy = xy[np.isfinite(xy).all(axis=1)]
    if len(xy) < 10:
        raise EstimationError(
            f"Cannot fit a lane to {len(xy)} positions; expected at least 10.",
            hint="give lane.center and lane.radius in the configuration",
        )
    limit = min(options.max_samples, LANE_POINTS)
    if len(xy) > limit:
        xy = xy[np.linspace(0, len(xy) - 1, limit).astype(np.int64)]
    spread = np.sqrt(np.linalg.eigvalsh(np.cov(xy.T)))
    if spread[0] < _MIN_SPREAD_M:
        raise EstimationError(
            "Cannot fit a lane: the horizontal positions do not surround a centre "
            f"(spread {spread[0]:.3g} m across their main direction, expected a closed lane).",
            hint="check the units (--units mm|cm|m), or give lane.center and lane.radius "
            "in the configuration",
        )
    shape = options.shape
    if shape == "auto" and options.straight_length is not None:
        shape = "oval" if options.straight_length > 0 else "circle"
    fits: dict[str, FloatArray] = {}
    if shape in ("auto", "circle"):
        fits["circle"] = _fit_circle(xy, options)
    if shape in ("auto", "oval"):
        fits["oval"] = _fit_oval(xy, options, fits.get("circle"))
    scores = {name: _residual_scale(params, xy) for name, params in fits.items()}
    chosen = shape
    if shape == "auto":
        chosen = "oval" if _oval_wins(fits["oval"], fits["circle"], xy) else "circle"
    cx, cy, angle, straight, radius = fits[chosen]
    lane: Lane = CircleLane(float(radius)) if chosen == "circle" else OvalLane(straight, radius)
    if chosen == "circle":
        angle = 0.0
    turn = np.eye(3)
    turn[:2, :2] = _rot(-angle)
    alignment = Alignment(turn, -turn @ np.array([cx, cy, 0.0]))
    return LaneFit(
        lane=lane,
        alignment=alignment,
        center=(float(cx), float(cy)),
        angle=float(angle),
        residual_scale=scores[chosen],
        scores=scores,
        n_points=len(xy),
    )


def fit_lane(xy: FloatArray, *, options: LaneOptions) -> tuple[Lane, Alignment]:
    """Fit the lane to ``(n, 2)`` levelled horizontal positions.

    See :func:`fit_lane_details`; returns ``(lane, alignment)`` where ``alignment``
    maps the levelled frame to the lane frame (centre to the origin, straights of an
    oval along x, z unchanged).
    """
    fit = fit_lane_details(xy, options=options)
    return fit.lane, fit.alignment
