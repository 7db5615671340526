"""Filling gaps along the lane from the lane neighbours' motion.

Walking single file on a lane, a participant stays between the ones ahead and
behind, and repeats their speed changes with a delay. Both give ``s`` (the
position along the lane) across a gap of one participant from its neighbours'
``s``. All functions handle every gap of one participant at once.

* :func:`fill_neighbours`: the paper's eq. 6-8 (the participant's place between its
  lane neighbours, linear in time across the gap); with one boundary only (trial
  ends) the place is held.
* :func:`wave_delay`: the delay with which a participant repeats its leader's
  speed changes (stop-and-go waves run backwards through a single file).
* :func:`fill_transfer`: the leader's motion of :func:`wave_delay` frames before and
  the follower's of as many frames after, blended with the own Hermite bridge.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from crowdmocap.reconstruction._windows import WindowSums
from crowdmocap.reconstruction.gaps import gap_frames
from crowdmocap.reconstruction.lane_fill import _hermite, _limit, _slope_left, _slope_right, _sums

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

#: Smallest distance (m) between the neighbours ahead and behind for eq. 6-8.
MIN_SPACING = 0.2
#: With ``known``, neighbours are the participants with data on at least this
#: share of the frames to bridge (where any such participant exists).
KNOWN_SHARE = 0.2

__all__ = ["KNOWN_SHARE", "MIN_SPACING", "fill_neighbours", "fill_transfer", "wave_delay"]


def _neighbours(
    s_all: FloatArray,
    p: int,
    s_own: FloatArray,
    ref: IntArray,
    length: float,
    known: BoolArray | None = None,
    span: tuple[IntArray, IntArray] | None = None,
) -> tuple[IntArray, IntArray, FloatArray, FloatArray, BoolArray]:
    """Lane neighbours ahead and behind ``p`` at the frames ``ref`` (vectorised).

    Returns the participants ahead and behind, the offsets that carry their ``s``
    into ``p``'s lap (ahead within one lane length in front, behind within one
    behind), and whether any neighbour exists. With ``known`` (``(n, n_part)``
    frames whose ``s_all`` is measured or already well bridged) and ``span`` (first
    and last frame to bridge, per row of ``ref``), participants known on less than
    :data:`KNOWN_SHARE` of the span are passed over: two lane neighbours missing at
    once would otherwise each follow the other's rough first pass.
    """
    n_part = s_all.shape[1]
    others = np.array([j for j in range(n_part) if j != p], dtype=np.int64)
    if others.size == 0 or ref.size == 0:
        zeros = np.zeros(ref.size, dtype=np.int64)
        return zeros, zeros, np.zeros(ref.size), np.zeros(ref.size), np.zeros(ref.size, bool)
    values = s_all[ref][:, others]
    gap = np.mod(values - s_own[ref][:, None], length)
    finite = np.isfinite(gap)
    if known is not None and span is not None:
        n = known.shape[0]
        first = np.clip(span[0], 0, n - 1)
        last = np.clip(span[1], first, n - 1)
        counts = np.cumsum(known, axis=0, dtype=np.float64)
        cum: FloatArray = np.concatenate((np.zeros((1, n_part)), counts))[:, others]
        size = (last - first + 1).astype(np.float64)
        share = (cum[last + 1] - cum[first]) / size[:, None]
        seen = finite & (share >= KNOWN_SHARE)
        finite = np.where(seen.any(axis=1, keepdims=True), seen, finite)
    ok: BoolArray = np.asarray(finite.any(axis=1), dtype=bool)
    i_ahead = np.argmin(np.where(finite, gap, np.inf), axis=1)
    i_behind = np.argmax(np.where(finite, gap, -np.inf), axis=1)
    rows = np.arange(ref.size)
    ahead, behind = others[i_ahead], others[i_behind]
    k_ahead = s_own[ref] + gap[rows, i_ahead] - values[rows, i_ahead]
    k_behind = s_own[ref] + gap[rows, i_behind] - length - values[rows, i_behind]
    return ahead, behind, k_ahead, k_behind, ok


def fill_neighbours(
    s_all: FloatArray,
    p: int,
    s_own: FloatArray,
    a: IntArray,
    b: IntArray,
    *,
    length: float,
    sides: str = "both",
    known: BoolArray | None = None,
) -> tuple[IntArray, FloatArray, BoolArray]:
    """``s`` in the gaps ``(a, b)`` from the lane neighbours (paper eq. 6-8).

    Parameters
    ----------
    s_all
        ``(n, n_participants)`` continuous (unwrapped, gap-free) ``s`` of everyone,
        e.g. a first pass; columns that are NaN at a boundary are not neighbours.
    p
        The participant.
    s_own
        ``(n,)`` the participant's unwrapped ``s`` (boundary values).
    a, b
        Gap boundaries; the gap is ``a + 1 .. b - 1``. ``a < 0`` means "no data
        before" and ``b >= n`` "no data after" (trial start and end): the place
        between the neighbours is then held from the other boundary.
    length
        Lane length.
    sides
        ``"both"``, or ``"before"`` / ``"after"`` to use only that boundary (the
        place between the neighbours is held from it).
    known
        ``(n, n_participants)`` frames where ``s_all`` is measured (or bridged
        already): neighbours known on too little of the gap are passed over (see
        :data:`KNOWN_SHARE`). None: the nearest, whatever they are.

    Returns
    -------
    frames
        Frames inside the gaps.
    s_fill
        Values at those frames.
    ok
        False where the participant has no neighbour (``s_fill`` NaN).
    """
    n = s_all.shape[0]
    lo = np.maximum(a + 1, 0)
    hi = np.minimum(b - 1, n - 1)
    frames, which = gap_frames(lo - 1, hi + 1)
    use_a = (a >= 0) & (sides != "after")
    use_b = (b < n) & (sides != "before")
    ref = np.clip(np.where(use_a, a, b), 0, n - 1)
    ahead, behind, k_ahead, k_behind, ok = _neighbours(
        s_all, p, s_own, ref, length, known, (lo, hi)
    )
    ok &= use_a | use_b

    def ratio(frame: IntArray) -> tuple[FloatArray, BoolArray]:
        frame = np.clip(frame, 0, n - 1)
        lead = s_all[frame, ahead] + k_ahead
        follow = s_all[frame, behind] + k_behind
        den = lead - follow
        # The participant must stay between its neighbours (nobody overtakes in a
        # lane); otherwise eq. 6 is meaningless and the lane fill is kept.
        r = (s_own[frame] - follow) / np.where(den > MIN_SPACING, den, 1.0)
        return r, (den > MIN_SPACING) & (r > -0.25) & (r < 1.25)

    r_ref, ok_ref = ratio(ref)
    r_a, ok_a = ratio(a)
    r_b, ok_b = ratio(b)
    ok &= ok_ref & (ok_a | ~use_a) & (ok_b | ~use_b)
    r_a = np.where(use_a, r_a, r_ref)
    r_b = np.where(use_b, r_b, r_ref)
    u = (frames - a[which]) / np.maximum(b - a, 1)[which]
    r = r_a[which] + u * (r_b - r_a)[which]
    lead = s_all[frames, ahead[which]] + k_ahead[which]
    follow = s_all[frames, behind[which]] + k_behind[which]
    s_fill = np.where(ok[which], follow + r * (lead - follow), np.nan)
    return frames, s_fill, np.isfinite(s_fill)


def wave_delay(s_all: FloatArray, *, length: float, max_lag: int, smooth: int) -> int:
    """Delay (frames) with which a participant repeats its leader's speed changes.

    Walking single file, stop-and-go waves run backwards through the line: each
    participant slows down and speeds up about a reaction time after the one in
    front. The delay is the lag in ``0..max_lag`` that maximises the covariance of
    every participant's lane speed with its leader's speed that much earlier.

    Parameters
    ----------
    s_all
        ``(n, n_participants)`` gap-free unwrapped ``s`` (columns with NaN ignored).
    length
        Lane length.
    max_lag
        Largest delay tried, frames.
    smooth
        Width (frames) of the moving mean applied to the speeds (gait removed).

    Returns
    -------
    int
        The delay; 0 with fewer than two participants or too short a series.
    """
    n = s_all.shape[0]
    cols = np.flatnonzero(np.isfinite(s_all).all(axis=0))
    if cols.size < 2 or n < 2 * max_lag + 4:
        return 0
    s_ok = s_all[:, cols]
    speed = np.diff(s_ok, axis=0)
    width = max(1, min(int(smooth), speed.shape[0]))
    run = np.cumsum(np.vstack((np.zeros((1, cols.size)), speed)), axis=0)
    speed = (run[width:] - run[:-width]) / width
    direction = 1.0 if np.mean(s_ok[-1] - s_ok[0]) >= 0 else -1.0
    order = np.argsort(np.mod(direction * s_ok[n // 2], length))
    leader = np.roll(order, -1)
    m = speed.shape[0]
    if m < 2 * max_lag + 2:
        return 0
    every = max(1, width // 8)  # smoothed speeds: a sparse sample of frames suffices
    x = speed[max_lag:m:every, order]
    x = x - x.mean(axis=0)
    lags = np.arange(0, max_lag + 1, max(1, max_lag // 40))
    score = np.empty(lags.size)
    for i, lag in enumerate(lags.tolist()):
        y = speed[max_lag - lag : m - lag : every, leader]
        score[i] = float(np.mean(x * (y - y.mean(axis=0))))
    return int(lags[int(np.argmax(score))])


def fill_transfer(
    s_all: FloatArray,
    p: int,
    s_own: FloatArray,
    has_own: BoolArray,
    a: IntArray,
    b: IntArray,
    *,
    length: float,
    velocity_width: int,
    vmax: float,
    amax: float = np.inf,
    sides: str = "both",
    own_sums: WindowSums | None = None,
    all_sums: list[WindowSums] | None = None,
    delay: int | None = None,
    weight: float = 0.5,
    known: BoolArray | None = None,
) -> tuple[IntArray, FloatArray, BoolArray]:
    """``s`` in the gaps from the lane neighbours' motion, delayed, and the own bridge.

    Walking single file, a participant repeats its leader's speed changes
    ``delay`` frames later, and its follower repeats them ``delay`` frames later
    still (:func:`wave_delay`). So across a gap the participant follows the leader's
    ``s`` of ``delay`` frames before and the follower's of ``delay`` frames after,
    each plus an offset that moves linearly from its value at one boundary to its
    value at the other (held with one boundary only, at the trial ends); the mean of
    the two is blended (``weight``) with the participant's own smooth bridge (cubic
    Hermite between its boundary values and velocities, or with one boundary the
    boundary speed held).

    Parameters
    ----------
    s_all
        ``(n, n_participants)`` gap-free ``s`` of everyone (a first pass).
    p
        The participant.
    s_own, has_own
        The participant's unwrapped ``s`` and its frames with data.
    a, b
        Gap boundaries (as :func:`fill_neighbours`; ``a < 0``/``b >= n`` for ends).
    length
        Lane length.
    velocity_width
        One-sided velocity window, frames.
    vmax
        Largest speed, metres per frame.
    amax
        Largest mean acceleration over a gap (see
        :func:`~crowdmocap.reconstruction.lane_fill.fill_lane`).
    sides
        ``"both"``, ``"before"`` or ``"after"`` (which boundaries to use).
    own_sums
        Precomputed :class:`WindowSums` of ``s_own`` (with ``has_own``).
    all_sums
        Unused (kept for the former signature).
    delay
        Frames of the wave delay; None estimates it from ``s_all`` with
        :func:`wave_delay` (lags up to ``4 * velocity_width``).
    weight
        Share of the neighbours' prediction (the rest is the own bridge).
    known
        As for :func:`fill_neighbours`.

    Returns
    -------
    frames, s_fill, ok
        As :func:`fill_neighbours`.
    """
    del all_sums
    n, n_part = s_all.shape
    lo = np.maximum(a + 1, 0)
    hi = np.minimum(b - 1, n - 1)
    frames, which = gap_frames(lo - 1, hi + 1)
    s_fill = np.full(frames.size, np.nan)
    if n_part < 2 or frames.size == 0:
        return frames, s_fill, np.zeros(frames.size, dtype=bool)
    if delay is None:
        delay = wave_delay(s_all, length=length, max_lag=4 * velocity_width, smooth=velocity_width)
    use_a = (a >= 0) & (sides != "after")
    use_b = (b < n) & (sides != "before")
    a_c, b_c = np.clip(a, 0, n - 1), np.clip(b, 0, n - 1)
    h = np.maximum(b - a, 1).astype(np.float64)

    sums = own_sums if own_sums is not None else _sums(s_own, has_own)
    idx = np.flatnonzero(has_own)
    va = _slope_left(sums, a_c, velocity_width, idx)
    vb = _slope_right(sums, b_c, velocity_width, idx)
    pa, pb = s_own[a_c], s_own[b_c]
    both = use_a & use_b
    chord = np.where(both, (pb - pa) / h, 0.0)
    dv = amax * h / 2
    va_l = np.where(both, _limit(va, chord, vmax, dv), np.clip(np.nan_to_num(va), -vmax, vmax))
    vb_l = np.where(both, _limit(vb, chord, vmax, dv), np.clip(np.nan_to_num(vb), -vmax, vmax))
    u = (frames - a[which]) / h[which]
    smooth = _hermite(u, h[which], pa[which], pb[which], va_l[which], vb_l[which])
    from_a = pa[which] + va_l[which] * (frames - a[which])
    from_b = pb[which] + vb_l[which] * (frames - b[which])
    own = np.where(both[which], smooth, np.where(use_a[which], from_a, from_b))

    ref = np.clip(np.where(use_a, a, b), 0, n - 1)
    ahead, behind, _, _, ok = _neighbours(s_all, p, s_own, ref, length, known, (lo, hi))
    ok &= use_a | use_b
    direction = 1 if np.nanmean(s_all[-1] - s_all[0]) >= 0 else -1
    total = np.zeros(frames.size)
    count = np.zeros(frames.size)
    # The lane offsets between the two need no laps: only their changes matter. A
    # neighbour's shifted frame outside the trial (near its ends) is not known.
    for mate, shift in ((ahead, -direction * delay), (behind, direction * delay)):
        off_a = pa - s_all[np.clip(a_c + shift, 0, n - 1), mate]
        off_b = pb - s_all[np.clip(b_c + shift, 0, n - 1), mate]
        off_a, off_b = np.where(use_a, off_a, off_b), np.where(use_b, off_b, off_a)
        shifted = frames + shift
        moved = s_all[np.clip(shifted, 0, n - 1), mate[which]]
        guess = moved + off_a[which] + u * (off_b - off_a)[which]
        known = (shifted >= 0) & (shifted < n) & np.isfinite(guess)
        total += np.where(known, guess, 0.0)
        count += known
    neighbours = total / np.maximum(count, 1)
    share = np.where(count > 0, weight, 0.0)
    s_fill = np.where(ok[which], share * neighbours + (1 - share) * own, np.nan)
    return frames, s_fill, np.isfinite(s_fill)
