"""Cameras, lines of sight, occlusion and image merging.

A marker is reconstructed at a frame when at least ``min_cameras`` cameras see it. A
camera sees it when the marker lies in its cone of view and within its range, and

- no wall crosses the segment camera-marker below the wall's top (the lane's inner and
  outer boundaries; only the first wall met is tested);
- no other participant's body crosses it: an elliptic vertical cylinder from the floor
  to just below the shoulder markers (half shoulder width across, ``depth`` front to
  back) and a head sphere, for the :data:`N_BODY_NEIGHBOURS` nearest people on each side
  along the lane, tested every :data:`BODY_STEP` frames;
- its image does not merge with the image of a marker of one of the
  :data:`N_NEIGHBOURS` nearest people on each side: two markers seen less than
  ``merge_angle_deg`` apart make one blob the camera cannot use. This calibrated
  stand-in for the correspondence failures of real systems is what makes the loss
  grow with density (cameras above head height see over the neighbours' bodies).

The tests are vectorised over frames x markers x cameras x neighbours in chunks of
frames; the neighbours are re-sorted along the lane at the start of each chunk.
"""

from __future__ import annotations

from typing import Final

import numpy as np
from numpy.typing import NDArray

from crowdmocap.geometry.lane import Lane
from crowdmocap.simulation.bodies import Bodies
from crowdmocap.simulation.options import SceneOptions

__all__ = ["N_NEIGHBOURS", "camera_visibility", "place_cameras"]

FloatArray = NDArray[np.float64]

#: Height of the point each camera aims at, above the lane centre.
AIM_HEIGHT_M: Final = 1.0

#: Participants whose markers are tested for image merging on each side along the lane.
N_NEIGHBOURS: Final = 4

#: Participants tested as occluding bodies on each side along the lane.
N_BODY_NEIGHBOURS: Final = 2

#: Bodies are tested every this many frames (and held in between).
BODY_STEP: Final = 4

_EPS = 1e-6
_CHUNK_ELEMENTS = 1_500_000


def place_cameras(options: SceneOptions, lane: Lane) -> FloatArray:
    """Return ``(n_cameras, 3)`` camera positions in the lane frame.

    Explicit ``options.camera_positions`` are returned as given; otherwise the cameras
    are spread evenly along a line ``camera_distance_m`` outside the outer wall, at
    ``camera_height_m``.
    """
    if options.camera_positions is not None:
        return np.asarray(options.camera_positions, dtype=np.float64)
    n = options.n_cameras
    s = (np.arange(n) + 0.5) * lane.length / n
    xy = lane.from_lane(s, np.full(n, options.lane_width_m / 2 + options.camera_distance_m))
    return np.column_stack((xy, np.full(n, options.camera_height_m)))


def _neighbours(n: int, k: int) -> NDArray[np.int64]:
    """``(n, m)`` indices of up to ``k`` participants on each side along the lane."""
    offsets = list(range(1, n)) if n - 1 <= 2 * k else [o for o in range(-k, k + 1) if o != 0]
    return (np.arange(n)[:, None] + np.asarray(offsets, dtype=np.int64)[None, :]) % n


def _first_hit(
    px: FloatArray, py: FloatArray, ux: FloatArray, uy: FloatArray, half: float, rho: float
) -> FloatArray:
    """Horizontal distance along unit ``(ux, uy)`` from ``(px, py)`` to a stadium boundary.

    The stadium is the set at distance ``rho`` from the segment ``[-half, half] x {0}``
    (a circle when ``half == 0``). Returns ``inf`` where the ray misses it.
    """
    best = np.full(np.broadcast(px, ux).shape, np.inf)
    for cx in (half, -half):
        qx = px - cx
        b = qx * ux + py * uy
        c = qx * qx + py * py - rho * rho
        disc = b * b - c
        root = np.sqrt(np.maximum(disc, 0.0))
        for t in (-b - root, -b + root):
            x = px + t * ux
            ok = (disc >= 0) & (t > _EPS) & ((x >= half) if cx > 0 else (x <= -half))
            best = np.where(ok & (t < best), t, best)
    if half > 0:
        with np.errstate(divide="ignore", invalid="ignore"):
            for y0 in (rho, -rho):
                t = (y0 - py) / uy
                x = px + t * ux
                ok = np.isfinite(t) & (t > _EPS) & (np.abs(x) <= half)
                best = np.where(ok & (t < best), t, best)
    return best


def _wall_blocked(
    markers: FloatArray, cameras: FloatArray, options: SceneOptions
) -> NDArray[np.bool_]:
    """``(..., C)`` True where a wall hides the marker from the camera."""
    if options.lane == "circle":
        half, radius = 0.0, options.radius_m
    else:
        half, radius = options.straight_length_m / 2, options.end_radius_m
    w = options.lane_width_m / 2
    delta = cameras - markers[..., None, :]  # (..., C, 3)
    horiz = np.hypot(delta[..., 0], delta[..., 1])
    ux = delta[..., 0] / np.maximum(horiz, _EPS)
    uy = delta[..., 1] / np.maximum(horiz, _EPS)
    px = markers[..., None, 0]
    py = markers[..., None, 1]
    t_in = _first_hit(px, py, ux, uy, half, radius - w)
    t_out = _first_hit(px, py, ux, uy, half, radius + w)
    t = np.minimum(t_in, t_out)
    height = np.where(t_in < t_out, options.inner_wall_height_m, options.outer_wall_height_m)
    z = markers[..., None, 2] + delta[..., 2] * np.minimum(t / np.maximum(horiz, _EPS), 1.0)
    return (t < horiz) & (z < height)


def _body_blocked(
    m: FloatArray,
    delta: FloatArray,
    centre: FloatArray,
    forward: FloatArray,
    half_width: FloatArray,
    depth: FloatArray,
    top: FloatArray,
    head: FloatArray,
    head_radius: FloatArray,
) -> NDArray[np.bool_]:
    """True where a ray ``m + t delta`` (t in (0, 1]) meets a torso or a head.

    Shapes broadcast to ``(F, n, 4, C, K)``: ``m`` ``(F, n, 4, 1, 1, 3)``, ``delta``
    ``(F, n, 4, C, 1, 3)``, occluder arrays ``(F, n, 1, 1, K[, 2 or 3])``.
    """
    # Torso: elliptic cylinder in the occluder's body frame.
    q = m[..., :2] - centre
    lft = np.stack((-forward[..., 1], forward[..., 0]), axis=-1)
    x = (q * forward).sum(-1) / depth
    y = (q * lft).sum(-1) / half_width
    dx = (delta[..., :2] * forward).sum(-1) / depth
    dy = (delta[..., :2] * lft).sum(-1) / half_width
    a = dx * dx + dy * dy
    b = x * dx + y * dy
    c = x * x + y * y - 1.0
    disc = b * b - a * c
    root = np.sqrt(np.maximum(disc, 0.0))
    a_safe = np.maximum(a, _EPS)
    t1 = (-b - root) / a_safe
    t2 = (-b + root) / a_safe
    lo = np.maximum(t1, _EPS)
    hi = np.minimum(t2, 1.0)
    z_lo = m[..., 2] + delta[..., 2] * lo
    z_hi = m[..., 2] + delta[..., 2] * hi
    torso = (disc > 0) & (lo < hi) & (np.minimum(z_lo, z_hi) <= top)
    # Head: sphere.
    qh = m - head
    bh = (qh * delta).sum(-1)
    ah = (delta * delta).sum(-1)
    ch = (qh * qh).sum(-1) - head_radius**2
    disc_h = bh * bh - ah * ch
    root_h = np.sqrt(np.maximum(disc_h, 0.0))
    th1 = (-bh - root_h) / ah
    th2 = (-bh + root_h) / ah
    headed = (disc_h > 0) & (th2 > _EPS) & (th1 < 1.0)
    return np.asarray((torso | headed).any(axis=-1))


def _merged(
    m: FloatArray,
    delta: FloatArray,
    dist: FloatArray,
    neighbours: NDArray[np.int64],
    merge_cos: float,
) -> NDArray[np.bool_]:
    """``(F, n, 4, C)`` True where another marker's image overlaps this one in a camera.

    Two markers closer than the merge angle, seen from a camera, make one blob that the
    camera cannot resolve: neither is used by that camera. Tested against the
    neighbours' markers (a participant's own markers are far enough apart in practice).
    """
    unit = (-delta / np.maximum(dist, _EPS)[..., None]).astype(np.float32)
    ux, uy, uz = (np.ascontiguousarray(unit[..., i]) for i in range(3))  # (F, n, 4, C)
    merged = np.zeros(ux.shape, dtype=bool)
    for k in range(neighbours.shape[1]):
        nb = neighbours[:, k]
        ox, oy, oz = ux[:, nb], uy[:, nb], uz[:, nb]
        for j in range(4):
            cos = ux * ox[:, :, j : j + 1] + uy * oy[:, :, j : j + 1] + uz * oz[:, :, j : j + 1]
            merged |= cos >= merge_cos
    return merged


def camera_visibility(
    markers: FloatArray,
    centre: FloatArray,
    forward: FloatArray,
    bodies: Bodies,
    cameras: FloatArray,
    options: SceneOptions,
    *,
    order_key: FloatArray | None = None,
) -> tuple[NDArray[np.bool_], NDArray[np.int8]]:
    """Which markers are reconstructed at each frame.

    Parameters
    ----------
    markers
        ``(n_frames, n, 4, 3)`` true markers in the lane frame.
    centre
        ``(n_frames, n, 3)`` torso axis position (x, y) and vertical bob (z).
    forward
        ``(n_frames, n, 2)`` torso facing direction.
    bodies
        Participants' sizes.
    cameras
        ``(C, 3)`` camera positions in the lane frame, aimed at the lane centre.
    options
        Scene options (walls, field of view, ``min_cameras``).
    order_key
        ``(n_frames, n)`` position along the lane (``s`` modulo the lane length), used to
        find each participant's neighbours at the start of every chunk of frames; None
        takes participant ``i``'s neighbours to be ``i +- 1, 2...`` (single file).

    Returns
    -------
    visible
        ``(n_frames, n, 4)`` True where at least ``min_cameras`` cameras see the marker.
    n_cameras
        ``(n_frames, n, 4)`` number of cameras that see it.
    """
    n_frames, n = markers.shape[:2]
    n_cam = cameras.shape[0]
    axis = np.column_stack((-cameras[:, :2], AIM_HEIGHT_M - cameras[:, 2]))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    cos_half = np.cos(np.radians(options.camera_fov_deg / 2))
    merge_ranks = _neighbours(n, N_NEIGHBOURS)
    body_ranks = _neighbours(n, N_BODY_NEIGHBOURS)
    neighbours, body_nb = merge_ranks, body_ranks
    head_centre = markers[:, :, 0, :].copy()
    head_centre[..., 2] -= bodies.head_radius
    top = bodies.shoulder_height - 0.03
    merge_cos = float(np.cos(np.radians(options.merge_angle_deg)))
    count = np.zeros((n_frames, n, 4), dtype=np.int8)
    step = BODY_STEP
    per_frame = n * 4 * n_cam * max(neighbours.shape[1], 1)
    chunk = max(step, (_CHUNK_ELEMENTS // per_frame) // step * step)
    for f0 in range(0, n_frames, chunk):
        f1 = min(n_frames, f0 + chunk)
        if order_key is not None:
            perm = np.argsort(order_key[f0])
            neighbours = np.empty_like(merge_ranks)
            neighbours[perm] = perm[merge_ranks]
            body_nb = np.empty_like(body_ranks)
            body_nb[perm] = perm[body_ranks]
        m = markers[f0:f1]  # (F, n, 4, 3)
        delta = cameras[None, None, None] - m[..., None, :]  # (F, n, 4, C, 3)
        dist = np.linalg.norm(delta, axis=-1)
        in_view = (-(delta * axis).sum(-1) / np.maximum(dist, _EPS)) >= cos_half
        in_view &= dist <= options.camera_range_m
        seen = in_view
        # A wall can hide a marker only if it is lower than the wall or the camera.
        low = (m[..., 2] < max(options.inner_wall_height_m, options.outer_wall_height_m)) | (
            m[..., 2] > cameras[:, 2].min()
        )
        if low.any():
            walled = np.zeros(seen.shape, dtype=bool)
            walled[low] = _wall_blocked(m[low], cameras, options)
            seen &= ~walled
        if body_nb.shape[1]:
            nb = body_nb
            sub = np.arange(f0, f1, step)
            cen = centre[sub][:, nb]  # (F', n, K, 3)
            blocked = _body_blocked(
                m[sub - f0][:, :, :, None, None, :].astype(np.float32),
                delta[sub - f0][:, :, :, :, None, :].astype(np.float32),
                cen[:, :, None, None, :, :2].astype(np.float32),
                forward[sub][:, nb][:, :, None, None, :, :].astype(np.float32),
                (bodies.shoulder_width / 2)[nb][None, :, None, None, :].astype(np.float32),
                bodies.depth[nb][None, :, None, None, :].astype(np.float32),
                (top[nb][None] + cen[..., 2])[:, :, None, None, :].astype(np.float32),
                head_centre[sub][:, nb][:, :, None, None, :, :].astype(np.float32),
                bodies.head_radius[nb][None, :, None, None, :].astype(np.float32),
            )
            # Bodies move little in 1/30 s: hold the test between sub-sampled frames.
            seen &= ~np.repeat(blocked, step, axis=0)[: f1 - f0]
        if merge_cos < 1.0 and neighbours.shape[1]:
            seen &= ~_merged(m, delta, dist, neighbours, merge_cos)
        count[f0:f1] = seen.sum(axis=-1).astype(np.int8)
    return count >= options.min_cameras, count
