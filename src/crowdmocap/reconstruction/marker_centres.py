"""Marker-implied centres and their best combination at every frame.

With the skeleton ``L_i`` and the orientation ``alpha`` known, each measured marker
implies a centre ``c_i = Z_i - R_z(alpha) L_i`` (eq. 4 solved for ``X``). When all
markers are measured their plain mean is exactly the mean of the markers (the
skeleton is centred), which is the reference of the paper. When only some are, the
implied centres carry the gait (shoulder yaw, head sway) as correlated errors
``e_i = c_i - mean``; the combination of a subset ``S`` that minimises the error
variance is ``w = C_S^-1 1 / (1' C_S^-1 1)`` with ``C`` the second moments of ``e``,
measured on the trial itself (pooled over participants, from the pairs of markers
seen together). Horizontal and vertical errors get their own weights.

The weights remove what the errors share on average, not the error of a given
frame: a lone left shoulder, for instance, is off along the walking direction by the
gait's shoulder yaw (about ``0.2 m * yaw``, 15-25 mm), which oscillates over a
stride. That error is measured wherever the same markers are seen together with
others, and :func:`anchor_centres` carries it into the nearby frames where they are
seen alone.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from crowdmocap.reconstruction._windows import WindowSums

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]

__all__ = ["anchor_centres", "combine_centres", "subset_weights"]

#: Pooled frames with a pair of markers seen needed to trust the measured moments.
MIN_FULL_FRAMES = 50
#: The moments use at most this many (evenly spread) participant-frames.
MAX_MOMENT_FRAMES = 20000
#: Ridge added to the moment matrices (m^2): the measurement noise floor.
RIDGE = 1e-6
#: Largest correction (m) of :func:`anchor_centres`: a shoulder 0.25 m from the
#: centre turned by 15 degrees is off by 0.065 m; more means a wrong anchor.
MAX_ANCHOR_SHIFT = 0.08


#: Range of the least-variance weights accepted as they are. Two markers whose errors
#: are correlated (R and N, a few centimetres apart) legitimately extrapolate a little
#: (-0.64 / 1.64 measured on a labeled trial); far beyond is the moments' noise.
WEIGHT_RANGE = (-1.0, 2.0)


def _min_variance(moments: FloatArray) -> FloatArray:
    """Weights summing to 1 of least variance ``w' C w``, within :data:`WEIGHT_RANGE`.

    The optimum ``C^-1 1`` is kept when its weights lie in :data:`WEIGHT_RANGE`. It can
    extrapolate far when the measured moments make two markers' errors look strongly
    correlated (-2.5 on the head and +1.6 / +2.0 on the right shoulder markers, seen
    where a few right-shoulder runs had their names swapped), which turns millimetres
    of noise into centimetres. Then the best weights with none negative are taken
    (every support is tried: at most four markers), or equal weights where the moments
    are not positive definite (pooled pair differences need not form a covariance).
    """
    n = moments.shape[0]
    equal = np.full(n, 1.0 / n)
    free = np.linalg.solve(moments, np.ones(n))
    if np.all(np.isfinite(free)) and free.sum() > 0:
        free = free / free.sum()
        if np.all((free >= WEIGHT_RANGE[0]) & (free <= WEIGHT_RANGE[1])):
            return free
    try:
        np.linalg.cholesky(moments)
    except np.linalg.LinAlgError:
        return equal
    best, best_var = equal, float(equal @ moments @ equal)
    for code in range(1, 2**n):
        support = np.array([i for i in range(n) if code >> i & 1])
        sub = moments[np.ix_(support, support)]
        w = np.linalg.solve(sub, np.ones(support.size))
        if np.any(w <= 0):
            continue
        w /= w.sum()
        var = float(w @ sub @ w)
        if var < best_var:
            best = np.zeros(n)
            best[support] = w
            best_var = var
    return best


def _weights_from_moments(moments: FloatArray) -> FloatArray:
    n_mark = moments.shape[0]
    table = np.zeros((2**n_mark, n_mark))
    for code in range(1, 2**n_mark):
        members = np.array([i for i in range(n_mark) if code >> i & 1])
        if members.size == n_mark:
            table[code, members] = 1.0 / n_mark
            continue
        sub = moments[np.ix_(members, members)] + RIDGE * np.eye(members.size)
        table[code, members] = _min_variance(sub)
    return table


def subset_weights(centres: FloatArray, visible: BoolArray) -> tuple[FloatArray, FloatArray]:
    """Combination weights of every subset of markers, horizontal and vertical.

    The second moments ``C_ij = E[e_i e_j]`` of the errors ``e_i = c_i - mean`` come
    from the pairs of markers seen together, so that they need no frame with all
    markers: with ``D_ij = E|c_i - c_j|^2`` and ``sum_i e_i = 0`` (the skeleton is
    centred), ``C = -1/2 H D H`` with ``H`` the centring matrix (as in classical
    multidimensional scaling). Pairs are pooled over participants.

    Parameters
    ----------
    centres
        ``(n_frames, n_participants, n_markers, 3)`` implied centres, NaN where the
        marker is not measured.
    visible
        ``(n_frames, n_participants, n_markers)``.

    Returns
    -------
    horizontal, vertical
        ``(2**n_markers, n_markers)`` weights indexed by the subset code
        ``sum_i 2**i`` of the measured markers; equal weights for the full set and
        wherever the trial has too few pairs to measure the moments.
    """
    n_mark = visible.shape[-1]
    equal = _weights_from_moments(np.eye(n_mark))
    # Evenly spread frames are enough for the moments (and cheap on long trials).
    stride = max(1, visible[..., 0].size // (4 * MAX_MOMENT_FRAMES))
    centres, visible = centres[::stride], visible[::stride]
    d_h = np.zeros((n_mark, n_mark))
    d_v = np.zeros((n_mark, n_mark))
    for i in range(n_mark):
        for j in range(i + 1, n_mark):
            both = visible[..., i] & visible[..., j]
            if both.sum() < MIN_FULL_FRAMES:
                return equal, equal
            diff = centres[..., i, :][both] - centres[..., j, :][both]
            d_h[i, j] = d_h[j, i] = float(np.mean(diff[:, 0] ** 2 + diff[:, 1] ** 2))
            d_v[i, j] = d_v[j, i] = float(np.mean(diff[:, 2] ** 2))
    centring = np.eye(n_mark) - 1.0 / n_mark
    horizontal = -0.5 * centring @ d_h @ centring
    vertical = -0.5 * centring @ d_v @ centring
    return _weights_from_moments(horizontal), _weights_from_moments(vertical)


def combine_centres(
    centres: FloatArray, visible: BoolArray, horizontal: FloatArray, vertical: FloatArray
) -> FloatArray:
    """Combine the implied centres of every participant-frame with subset weights.

    Returns
    -------
    ``(n_frames, n_participants, 3)``, NaN where no marker is measured.
    """
    n_mark = visible.shape[-1]
    code = (visible * (2 ** np.arange(n_mark))).sum(axis=-1)
    out = np.empty((*visible.shape[:-1], 3))
    wh = horizontal[code]  # (n, P, M)
    # One axis at a time: no (n, P, M, 3) copy of the centres.
    for axis, weights in ((0, wh), (1, wh), (2, vertical[code])):
        out[..., axis] = (weights * np.where(visible, centres[..., axis], 0.0)).sum(axis=-1)
    out[code == 0] = np.nan
    return out


class _AnchorSums(WindowSums):
    """:class:`WindowSums` of samples held at a few frames only (the anchors).

    The cumulative sums run over the anchors alone: the frames between them add
    exact zeros, so every windowed sum, and so every fit, is bit for bit the one of
    the full-length :class:`WindowSums` with weight 1 at the anchors and 0 elsewhere,
    at a cost that grows with the anchors rather than the trial. Several series
    (segments) are stacked end to end so that all their fits take one call.

    Parameters
    ----------
    segments
        For each series, ``(m,)`` increasing anchor frames and the ``(m, k)``
        samples there.
    """

    def __init__(self, segments: Sequence[tuple[IntArray, FloatArray]]) -> None:
        parts: list[list[FloatArray]] = [[], [], [], [], []]
        self.starts: list[int] = []
        start = 0
        for at, value in segments:
            frames = at.astype(np.float64)
            zero = np.zeros(1)
            zeros = np.zeros((1, value.shape[1]))
            parts[0].append(np.arange(at.size + 1, dtype=np.float64))
            parts[1].append(np.concatenate((zero, np.cumsum(frames))))
            parts[2].append(np.concatenate((zero, np.cumsum(frames * frames))))
            parts[3].append(np.concatenate((zeros, np.cumsum(value, axis=0))))
            parts[4].append(np.concatenate((zeros, np.cumsum(value * frames[:, None], axis=0))))
            self.starts.append(start)
            start += at.size + 1
        self.w0, self.w1, self.w2, self.y0, self.y1 = (np.concatenate(x) for x in parts)
        # Positions are final: the clipping of :meth:`WindowSums.fit` must not move them.
        self.n = start - 1

    def windows(
        self, segment: int, at: IntArray, lo: IntArray, hi: IntArray
    ) -> tuple[IntArray, IntArray]:
        """Positions of the frames ``lo..hi`` of a segment, for :meth:`fit`."""
        first = np.searchsorted(at, lo)
        stop = np.maximum(np.searchsorted(at, np.asarray(hi) + 1), first)
        start = self.starts[segment]
        return start + first, start + stop - 1


def anchor_centres(
    centres: FloatArray,
    visible: BoolArray,
    centre: FloatArray,
    horizontal: FloatArray,
    alpha: FloatArray,
    *,
    decay: float,
    baseline: int,
    hold: int = 8,
) -> FloatArray:
    """Correct the frames seen with some markers only by their error measured nearby.

    For a subset ``S`` of markers, the error ``r = c_S - c`` of its combination
    ``c_S`` against the centre ``c`` of all the markers seen is known wherever ``S``
    is seen *with* other markers (the anchors). Where only ``S`` is seen, ``r`` is
    interpolated in time between the anchors on either side (each the value of a
    line fitted to the anchors within ``hold`` frames) and relaxes, with the
    distance to the nearest anchor, towards its mean ``b`` over the anchors within
    ``baseline`` frames:
    ``r_hat = b + exp(-distance / decay) (r_interp - b)``. Only the component along
    the walking direction ``alpha`` is corrected: the gait's shoulder yaw moves a
    shoulder's implied centre along it, while the lateral and vertical sway are
    part of the centre and measured by every marker. Corrections are bounded by
    :data:`MAX_ANCHOR_SHIFT`.

    Parameters
    ----------
    centres
        ``(n_frames, n_participants, n_markers, 3)`` implied centres, NaN where the
        marker is not measured.
    visible
        ``(n_frames, n_participants, n_markers)``.
    centre
        ``(n_frames, n_participants, 3)`` combination of the measured markers
        (:func:`combine_centres`).
    horizontal
        ``(2**n_markers, n_markers)`` horizontal subset weights (:func:`subset_weights`).
    alpha
        ``(n_frames, n_participants)`` walking direction in radians.
    decay
        Frames over which the interpolated error relaxes to its local mean (> 0).
    baseline
        Half-window in frames of that local mean (> 0).
    hold
        Half-window in frames of the line fitted to the anchors at either side.

    Returns
    -------
    ``(n_frames, n_participants, 3)``: ``centre`` with the frames that hold fewer than
    all markers corrected; frames without an anchor within ``baseline`` frames, and
    frames with all or no markers, are unchanged.
    """
    _, n_part, n_mark = visible.shape
    code = (visible * (2 ** np.arange(n_mark))).sum(axis=-1)
    out = np.array(centre, dtype=np.float64, copy=True)
    # Participants a few at a time: every participant's correction is its own, and the
    # stacked temporaries stay the size of a few participants' frames.
    for first in range(0, n_part, ANCHOR_BATCH):
        _anchor_batch(
            out, code, centres, centre, horizontal, alpha,
            range(first, min(first + ANCHOR_BATCH, n_part)),
            decay=decay, baseline=baseline, hold=hold,
        )  # fmt: skip
    return out


#: Participants corrected together by :func:`anchor_centres`.
ANCHOR_BATCH = 4


def _anchor_batch(
    out: FloatArray,
    code: IntArray,
    centres: FloatArray,
    centre: FloatArray,
    horizontal: FloatArray,
    alpha: FloatArray,
    parts: range,
    *,
    decay: float,
    baseline: int,
    hold: int,
) -> None:
    """:func:`anchor_centres` for the participants ``parts``, written into ``out``."""
    n, _, n_mark = centres.shape[:3]
    full = 2**n_mark - 1
    # Per participant and subset: the anchors' errors, the targets' windows and their
    # nearest anchors. All windowed fits and the corrections then go at once.
    segments: list[tuple[IntArray, FloatArray]] = []
    rows: list[tuple[int, int, IntArray, IntArray, IntArray, IntArray, BoolArray]] = []
    for p in parts:
        codes = code[:, p]
        subsets = np.unique(codes[(codes > 0) & (codes < full)])
        if subsets.size == 0:
            continue
        filled = np.nan_to_num(np.moveaxis(centres[:, p, :, :2], 1, 0))  # (n_markers, n, 2)
        centre_p = centre[:, p, :2]
        for subset in subsets:
            anchor = ((codes & subset) == subset) & (codes != subset)
            at = np.flatnonzero(anchor)
            if at.size == 0:
                continue
            target = np.flatnonzero(codes == subset)
            weights = horizontal[subset]
            # The sum over the markers in order, as ``.sum(axis=1)`` of their products.
            error = weights[0] * filled[0, at]
            for i in range(1, n_mark):
                error += weights[i] * filled[i, at]
            error -= centre_p[at]
            segments.append((at, error))
            # Nearest anchor at either side of each target (targets are never anchors).
            after = np.searchsorted(at, target)
            left = np.where(after > 0, at[np.maximum(after - 1, 0)], -1)
            right = np.where(after < at.size, at[np.minimum(after, at.size - 1)], n)
            # The line held at an anchor is only needed at the anchors next to targets
            # (and 0 where a target has none: a frame that is no anchor).
            ends = np.unique(np.concatenate((np.clip(left, 0, n - 1), np.clip(right, 0, n - 1))))
            rows.append((p, len(segments) - 1, target, left, right, ends, anchor[ends]))
    if not rows:
        return
    sums = _AnchorSums(segments)
    base_lo, base_hi, hold_lo, hold_hi, hold_at = [], [], [], [], []
    for _, k, target, _, _, ends, is_anchor in rows:
        at = segments[k][0]
        lo, hi = sums.windows(k, at, target - baseline, target + baseline)
        base_lo.append(lo)
        base_hi.append(hi)
        e = ends[is_anchor]
        lo, hi = sums.windows(k, at, e - hold, e + hold)
        hold_lo.append(lo)
        hold_hi.append(hi)
        hold_at.append(e)
    target = np.concatenate([r[2] for r in rows])
    part = np.concatenate([np.full(r[2].size, r[0]) for r in rows])
    left = np.concatenate([r[3] for r in rows])
    right = np.concatenate([r[4] for r in rows])
    base, _, count = sums.fit(
        np.concatenate(base_lo), np.concatenate(base_hi), target.astype(np.float64), 1
    )
    is_anchor = np.concatenate([r[6] for r in rows])
    e = np.concatenate(hold_at)
    held_at = np.zeros((is_anchor.size, 2))
    held_at[is_anchor] = sums.fit(
        np.concatenate(hold_lo), np.concatenate(hold_hi), e.astype(np.float64), 2
    )[0]
    # Row of each target's left and right anchor in ``held_at``.
    first_end = np.cumsum([0] + [r[5].size for r in rows[:-1]])
    value_left, value_right = [], []
    for (_, _, _, lft, rgt, ends, _), first in zip(rows, first_end, strict=True):
        value_left.append(first + np.searchsorted(ends, np.clip(lft, 0, n - 1)))
        value_right.append(first + np.searchsorted(ends, np.clip(rgt, 0, n - 1)))
    held_left = held_at[np.concatenate(value_left)]
    held_right = held_at[np.concatenate(value_right)]
    has_left, has_right = left >= 0, right < n
    to_left = np.where(has_left, target - left, np.inf)
    to_right = np.where(has_right, right - target, np.inf)
    both = has_left & has_right
    span = np.where(both, to_left + to_right, 1.0)
    share = np.where(both, to_left, 0.0) / span
    interp = np.where(
        both[:, None],
        held_left + share[:, None] * (held_right - held_left),
        np.where(has_left[:, None], held_left, held_right),
    )
    weight = np.exp(-np.minimum(to_left, to_right) / decay)
    near = count > 0
    base = np.where(near[:, None], base, 0.0)
    error_hat = base + weight[:, None] * (interp - base)
    along = np.stack((np.cos(alpha[target, part]), np.sin(alpha[target, part])), axis=-1)
    along = np.nan_to_num(along)
    shift = np.clip((error_hat * along).sum(axis=-1), -MAX_ANCHOR_SHIFT, MAX_ANCHOR_SHIFT)
    out[target, part, :2] -= np.where(near, shift, 0.0)[:, None] * along
