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
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

__all__ = ["combine_centres", "subset_weights"]

#: Pooled frames with a pair of markers seen needed to trust the measured moments.
MIN_FULL_FRAMES = 50
#: The moments use at most this many (evenly spread) participant-frames.
MAX_MOMENT_FRAMES = 20000
#: Ridge added to the moment matrices (m^2): the measurement noise floor.
RIDGE = 1e-6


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
