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

import numpy as np
from numpy.typing import NDArray

from crowdmocap.reconstruction._windows import WindowSums

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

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


def _weights_from_moments(moments: FloatArray) -> FloatArray:
    n_mark = moments.shape[0]
    table = np.zeros((2**n_mark, n_mark))
    for code in range(1, 2**n_mark):
        members = np.array([i for i in range(n_mark) if code >> i & 1])
        if members.size == n_mark:
            table[code, members] = 1.0 / n_mark
            continue
        sub = moments[np.ix_(members, members)] + RIDGE * np.eye(members.size)
        w = np.linalg.solve(sub, np.ones(members.size))
        if not np.all(np.isfinite(w)) or w.sum() <= 0:
            w = np.ones(members.size)
        table[code, members] = w / w.sum()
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
    filled = np.where(visible[..., None], centres, 0.0)
    out = np.empty((*visible.shape[:-1], 3))
    wh = horizontal[code]  # (n, P, M)
    out[..., 0] = (wh * filled[..., 0]).sum(axis=-1)
    out[..., 1] = (wh * filled[..., 1]).sum(axis=-1)
    out[..., 2] = (vertical[code] * filled[..., 2]).sum(axis=-1)
    out[code == 0] = np.nan
    return out


def _subset_centre(centres: FloatArray, weights: FloatArray) -> FloatArray:
    """Horizontal combination ``(n, 2)`` of ``(n, n_markers, 3)`` implied centres."""
    filled = np.nan_to_num(centres[..., :2])
    return np.asarray((weights[None, :, None] * filled).sum(axis=1))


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
    n, n_part, n_mark = visible.shape
    code = (visible * (2 ** np.arange(n_mark))).sum(axis=-1)
    full = 2**n_mark - 1
    out = np.array(centre, dtype=np.float64, copy=True)
    frames = np.arange(n)
    for p in range(n_part):
        codes = code[:, p]
        for subset in np.unique(codes[(codes > 0) & (codes < full)]):
            anchor = ((codes & subset) == subset) & (codes != subset)
            if not anchor.any():
                continue
            target = np.flatnonzero(codes == subset)
            at = np.flatnonzero(anchor)
            error = np.zeros((n, 2))
            error[at] = _subset_centre(centres[at, p], horizontal[subset]) - centre[at, p, :2]
            sums = WindowSums(anchor.astype(np.float64), error)
            held = np.zeros((n, 2))
            held[at] = sums.fit(at - hold, at + hold, at.astype(np.float64), 2)[0]
            base, _, count = sums.fit(
                target - baseline, target + baseline, target.astype(np.float64), 1
            )
            left = np.maximum.accumulate(np.where(anchor, frames, -1))[target]
            right = np.minimum.accumulate(np.where(anchor, frames, n)[::-1])[::-1][target]
            has_left, has_right = left >= 0, right < n
            to_left = np.where(has_left, target - left, np.inf)
            to_right = np.where(has_right, right - target, np.inf)
            value_left = held[np.clip(left, 0, n - 1)]
            value_right = held[np.clip(right, 0, n - 1)]
            both = has_left & has_right
            span = np.where(both, to_left + to_right, 1.0)
            share = np.where(both, to_left, 0.0) / span
            interp = np.where(
                both[:, None],
                value_left + share[:, None] * (value_right - value_left),
                np.where(has_left[:, None], value_left, value_right),
            )
            weight = np.exp(-np.minimum(to_left, to_right) / decay)
            near = count > 0
            base = np.where(near[:, None], base, 0.0)
            error_hat = base + weight[:, None] * (interp - base)
            along = np.stack((np.cos(alpha[target, p]), np.sin(alpha[target, p])), axis=-1)
            along = np.nan_to_num(along)
            shift = np.clip((error_hat * along).sum(axis=-1), -MAX_ANCHOR_SHIFT, MAX_ANCHOR_SHIFT)
            out[target, p, :2] -= np.where(near, shift, 0.0)[:, None] * along
    return out
