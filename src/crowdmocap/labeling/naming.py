"""Name each participant's markers H, L, R, N (paper section 3.2, "Labeling markers").

H is the highest marker; L and R are told apart by their lateral offset relative to the
walking direction (L on the left, whatever the direction and the lane shape); N is the
right-shoulder marker closer to the body's midline, R the outer one. Each participant
gets a small skeleton template (lateral offset and height of each role) estimated from
its own data, and fragments take roles so that one role is never held by two fragments
of a participant at once. Also here: splitting fragments whose samples jump from one
marker to another.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crowdmocap.data import Capture
from crowdmocap.labeling._tables import FloatArray, IntArray, SampleTable, circular_difference
from crowdmocap.labeling.assignment import ParticipantTracks
from crowdmocap.labeling.options import LabelingOptions

__all__ = ["Naming", "find_jumps", "name_markers", "split_jumps"]

#: Initial template (lateral offset to the left, height above the shoulders) per role
#: H, L, R, N.
INITIAL_TEMPLATE = np.array([[0.0, 0.2], [0.19, 0.0], [-0.2, 0.0], [-0.1, 0.02]])


def find_jumps(capture: Capture, options: LabelingOptions) -> IntArray:
    """Sample rows where a fragment's position jumps by more than ``jump_distance_m``.

    At 120 Hz a walker's marker moves about 1 cm per frame; a larger step means the
    point passed from one marker to another.
    """
    samples = capture.samples
    if samples.shape[0] < 2:
        return np.zeros(0, dtype=np.int64)
    step = np.linalg.norm(np.diff(samples, axis=0), axis=1)
    limit = options.jump_distance_m * max(1.0, 120.0 / capture.frame_rate)
    cut = np.flatnonzero(step > limit) + 1
    starts = capture.fragment_offset[:-1]
    return cut[~np.isin(cut, starts)].astype(np.int64)


def split_jumps(capture: Capture, options: LabelingOptions) -> tuple[Capture, IntArray]:
    """Split fragments where their samples jump (see :func:`find_jumps`).

    Returns
    -------
    capture, parent
        The split capture (same sample rows, same order) and the input fragment of each
        new fragment.
    """
    cuts = find_jumps(capture, options)
    if cuts.size == 0:
        return capture, np.arange(capture.n_fragments, dtype=np.int64)
    return capture.split_fragments(cuts)


@dataclass(frozen=True)
class Naming:
    """Marker role of every fragment.

    Parameters
    ----------
    marker
        ``(n_fragments,)`` role index (0 H, 1 L, 2 R, 3 N), -1 when not named.
    cost
        Mean squared misfit to the participant's template for the role taken (m^2).
    conflict
        ``(n_fragments,)`` True for fragments that could take no free role.
    misfit
        ``(n_fragments,)`` True for fragments that fit no role of their participant's
        body (farther than ``name_max_misfit_m`` from every role): ghosts.
    template
        ``(n_participants, 4, 3)`` lateral offset, relative height and forward offset
        of each role.
    direction
        ``(n_participants,)`` +1 walking counter-clockwise (increasing s), -1 otherwise.
    """

    marker: IntArray
    cost: FloatArray
    conflict: np.ndarray
    misfit: np.ndarray
    template: FloatArray
    direction: FloatArray


def _smooth_columns(values: FloatArray, weight: FloatArray, half: int) -> FloatArray:
    """Weighted moving average along axis 0 of ``(n_frames, n)`` arrays (window 2h+1)."""
    num = np.cumsum(np.vstack((np.zeros((1, values.shape[1])), values * weight)), axis=0)
    den = np.cumsum(np.vstack((np.zeros((1, values.shape[1])), weight)), axis=0)
    n = values.shape[0]
    lo = np.clip(np.arange(n) - half, 0, n)
    hi = np.clip(np.arange(n) + half + 1, 0, n)
    total = den[hi] - den[lo]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total > 0, (num[hi] - num[lo]) / np.maximum(total, 1e-12), np.nan)


def _window_sum(weight: FloatArray, half: int) -> FloatArray:
    cum = np.cumsum(np.vstack((np.zeros((1, weight.shape[1])), weight)), axis=0)
    n = weight.shape[0]
    lo = np.clip(np.arange(n) - half, 0, n)
    hi = np.clip(np.arange(n) + half + 1, 0, n)
    return cum[hi] - cum[lo]


def _adaptive_centre(values: FloatArray, weight: FloatArray, halves: list[int]) -> FloatArray:
    """Weighted moving mean over the shortest window (of ``halves``) holding enough weight.

    Enough: as much weight as two markers seen on half the frames of the shortest
    window. The longest window is the fallback.
    """
    need = 2.0 * (2 * halves[0] + 1) * 0.5
    out = _smooth_columns(values, weight, halves[-1])
    for half in reversed(halves[:-1]):
        mean = _smooth_columns(values, weight, half)
        enough = (_window_sum(weight, half) >= need) & np.isfinite(mean)
        out = np.where(enough, mean, out)
    return out


def _direction(ptracks: ParticipantTracks, frame_rate: float) -> FloatArray:
    """+1 for participants whose centre moves to increasing s (most of the time)."""
    s = ptracks.s
    step = max(1, round(0.5 * frame_rate))
    if s.shape[0] <= step:
        return np.ones(s.shape[1])
    ds = s[step:] - s[:-step]
    finite = np.isfinite(ds)
    forward = (finite & (ds > 0)).sum(axis=0)
    backward = (finite & (ds < 0)).sum(axis=0)
    return np.where(forward >= backward, 1.0, -1.0)


def name_markers(
    capture: Capture,
    table: SampleTable,
    participant: IntArray,
    ptracks: ParticipantTracks,
    options: LabelingOptions,
    *,
    n_iterations: int = 3,
    n_roles: int = 4,
    force: np.ndarray | None = None,
) -> Naming:
    """Name the markers of every participant.

    Parameters
    ----------
    capture
        The capture (lane frame).
    table
        Its sample table.
    participant
        ``(n_fragments,)`` participant of each fragment, -1 for none.
    ptracks
        Participant centre tracks.
    options
        Labeling options.
    n_iterations
        Rounds of (centre, roles, template) refinement.
    n_roles
        Number of marker roles (4: H, L, R, N).
    force
        ``(n_fragments,)`` True for fragments that take a role even when they fit none
        well (fragments placed by the user's overrides).
    """
    n_frag = capture.n_fragments
    n_p = ptracks.n_participants
    n_frames = capture.n_frames
    direction = _direction(ptracks, capture.frame_rate)
    marker = np.full(n_frag, -1, dtype=np.int64)
    cost_out = np.full(n_frag, np.inf)
    conflict = np.zeros(n_frag, dtype=bool)
    template = np.zeros((n_p, n_roles, 3))
    template[:, :, :2] = INITIAL_TEMPLATE[:n_roles]
    misfit = np.zeros(n_frag, dtype=bool)
    keep_anyway = np.zeros(n_frag, dtype=bool) if force is None else np.asarray(force, bool)
    assigned = np.flatnonzero(participant >= 0)
    if assigned.size == 0 or n_p == 0:
        return Naming(marker, cost_out, conflict, misfit, template, direction)
    sample_frag = table.fragment
    rows = np.flatnonzero(participant[sample_frag] >= 0)
    frag_of_row = sample_frag[rows]
    p_row = participant[frag_of_row]
    frame_row = table.frame[rows]
    sign = direction[p_row]
    z_row = table.z[rows]
    # Shoulder height of each participant: median height of its samples below the head.
    z_med = np.zeros(n_p)
    order = np.argsort(p_row, kind="stable")
    bounds = np.searchsorted(p_row[order], np.arange(n_p + 1))
    for p in range(n_p):
        zs = z_row[order[bounds[p] : bounds[p + 1]]]
        z_med[p] = np.median(zs) if zs.size else 0.0
    role_row = np.full(rows.size, -1)
    half = max(1, round(options.name_centre_window_s * capture.frame_rate))
    halves = [
        half,
        max(half, round(options.name_centre_long_window_s * capture.frame_rate)),
        max(half, round(4 * options.name_centre_long_window_s * capture.frame_rate)),
        max(half, n_frames),
    ]
    # Forward offset from the participant's centre along the lane.
    s_c = ptracks.s[frame_row, p_row]
    fwd_raw = sign * circular_difference(table.s_wrapped[rows], s_c, table.period)
    fwd_raw = np.where(np.isfinite(fwd_raw), fwd_raw, 0.0)
    est_f = fwd_raw.copy()
    d_row = table.d[rows]
    z_row = table.z[rows]
    # Initial centre across the lane: mean d of the markers seen, smoothed over time.
    est = d_row.copy()
    wgt = np.ones(rows.size)
    z_base = z_med[p_row]
    lengths = capture.fragment_length
    starts = capture.fragment_start
    stops = capture.fragment_stop
    key = frame_row * n_p + p_row
    w = np.maximum(np.bincount(frag_of_row, minlength=n_frag).astype(np.float64), 1)
    zr = z_row - z_base
    # Per-fragment moments of the height (does not change between rounds).
    m_z = np.bincount(frag_of_row, zr, minlength=n_frag) / w
    q_z = np.bincount(frag_of_row, zr * zr, minlength=n_frag) / w
    # Template medians are taken on a thinned set of rows (every ``thin``-th).
    thin = max(1, rows.size // 200000)
    # Frames seeing more markers locate the body centre better; a frame seeing one
    # marker says nothing about where the centre is relative to it (weight ~0).
    seen = np.bincount(key, minlength=n_frames * n_p).reshape(n_frames, n_p).astype(np.float64)
    seen = np.maximum(seen - 1.0, 0.0) + 1e-6
    for iteration in range(n_iterations):
        num = np.bincount(key, est * wgt, minlength=n_frames * n_p).reshape(n_frames, n_p)
        den = np.bincount(key, wgt, minlength=n_frames * n_p).astype(np.float64)
        den = den.reshape(n_frames, n_p)
        centre = _adaptive_centre(num / np.maximum(den, 1e-12), den * seen, halves)
        c_row = np.nan_to_num(centre.ravel()[key])
        lat = -sign * (d_row - c_row)
        num_f = np.bincount(key, est_f * wgt, minlength=n_frames * n_p).reshape(n_frames, n_p)
        centre_f = _adaptive_centre(num_f / np.maximum(den, 1e-12), den * seen, halves)
        fwd = fwd_raw - np.nan_to_num(centre_f.ravel()[key])
        pf = np.maximum(participant, 0)
        cost = np.zeros((n_frag, n_roles))
        for dim, x in enumerate((lat, None, fwd)):
            if x is None:
                m, q = m_z, q_z
            else:
                m = np.bincount(frag_of_row, x, minlength=n_frag) / w
                q = np.bincount(frag_of_row, x * x, minlength=n_frag) / w
            tt = template[pf, :, dim]
            cost += q[:, None] - 2 * tt * m[:, None] + tt**2
        cost = np.maximum(cost, 0.0)
        marker[:] = -1
        conflict[:] = False
        misfit[:] = False
        # Long fragments are rarely ghosts: they get a looser misfit limit.
        limit = np.where(
            lengths / capture.frame_rate >= options.name_long_fragment_s,
            (options.name_long_misfit_factor * options.name_max_misfit_m) ** 2,
            options.name_max_misfit_m**2,
        )
        if iteration < n_iterations - 1:
            # Refinement rounds: each fragment takes its best role.
            best = np.argmin(cost, axis=1)
            keep = np.zeros(n_frag, dtype=bool)
            keep[assigned] = True
            if iteration > 0:
                keep &= cost[np.arange(n_frag), best] < limit
            marker[keep] = best[keep]
        else:
            # Final round: one fragment per role at a time, longest (well fitting) first.
            occupied = np.zeros((n_p, n_roles, n_frames), dtype=bool)
            best_cost = cost[assigned].min(axis=1)
            fits = (best_cost < limit[assigned]) | keep_anyway[assigned]
            priority = np.where(fits, lengths[assigned], -1).astype(np.float64)
            priority[keep_anyway[assigned]] = np.inf  # the user's fragments first
            for f in assigned[np.argsort(-priority, kind="stable")].tolist():
                row = cost[f]
                if row.min() >= limit[f] and not keep_anyway[f]:
                    misfit[f] = True
                    continue
                p = int(participant[f])
                a, b = int(starts[f]), int(stops[f])
                for r in np.argsort(row).tolist():
                    if not occupied[p, r, a:b].any():
                        occupied[p, r, a:b] = True
                        marker[f] = r
                        cost_out[f] = row[r]
                        break
                else:
                    conflict[f] = True
        role_row = marker[frag_of_row]
        good = role_row >= 0
        # Template: median offsets of each role (enough samples only).
        for p in range(n_p):
            sel = order[bounds[p] : bounds[p + 1] : thin]
            sel = sel[good[sel]]
            roles_here = role_row[sel]
            for r in range(n_roles):
                rr = sel[roles_here == r]
                if rr.size >= 20:
                    template[p, r, 0] = np.median(lat[rr])
                    template[p, r, 1] = np.median(zr[rr])
                    template[p, r, 2] = np.median(fwd[rr])
        if n_roles == 4:
            # By definition R is the outer (more to the right) of the two right-shoulder
            # markers: a template that has them the other way round is relabelled.
            flipped = np.flatnonzero(template[:, 2, 0] > template[:, 3, 0])
            for p in flipped.tolist():
                template[p, [2, 3]] = template[p, [3, 2]]
                mine = participant == p
                rn = mine & ((marker == 2) | (marker == 3))
                marker[rn] = 5 - marker[rn]
            if flipped.size:
                role_row = marker[frag_of_row]
            # R and N collapsed onto one another (a local minimum): pull them apart
            # around their mean, N towards the neck.
            gap = template[:, 3, 0] - template[:, 2, 0]
            tight = gap < options.name_min_rn_separation_m
            mid = 0.5 * (template[tight, 3, 0] + template[tight, 2, 0])
            half_gap = 0.5 * options.name_rn_reset_separation_m
            template[tight, 2, 0] = mid - half_gap
            template[tight, 3, 0] = mid + half_gap
        flat = p_row * n_roles + np.maximum(role_row, 0)
        est = np.where(good, d_row + sign * template[:, :, 0].ravel()[flat], d_row)
        est_f = np.where(good, fwd_raw - template[:, :, 2].ravel()[flat], fwd_raw)
        wgt = good.astype(np.float64) + 1e-3
    return Naming(marker, cost_out, conflict, misfit, template, direction)
