"""Orientation of the participants: the angle ``alpha(t)`` of eq. 4.

``alpha`` is the angle about z of the body frame's x axis (the walking direction)
in the lane frame. The paper takes the direction of the lane at the participant's
position (section 3.3); the sign, i.e. whether the participant walks towards
increasing or decreasing ``s``, comes from the participant's motion along the lane.
For lanes where that is poor, ``"velocity"`` takes the direction of the horizontal
velocity (and the lane direction while the participant stands).

On an oval the fitted lane can be off the walked path by a degree or more near the
ends of the straights; the shoulders (``L``, ``R``) measure the heading, per
participant over a few seconds (:func:`shoulder_corrected`) and pooled over everyone
by place along the lane (:func:`place_corrected`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from crowdmocap.geometry.lane import Lane
from crowdmocap.reconstruction._windows import WindowSums

FloatArray = NDArray[np.float64]

__all__ = [
    "estimate_orientation",
    "place_corrected",
    "rotate_z",
    "rough_centre",
    "shoulder_corrected",
    "steady_walking_direction",
    "walk_filtered",
    "walk_turn_share",
    "walk_turned",
    "walking_sign",
]

#: :func:`walk_filtered`: lags (s) of the drifts, and the ridge (per participant-frame,
#: radians squared) that keeps the coefficients of nearly equal drifts apart.
WALK_FILTER_LAGS_S: tuple[float, ...] = (-0.5, -0.25, 0.0, 0.25, 0.5)
WALK_FILTER_RIDGE = 1e-3


def rotate_z(alpha: FloatArray, vectors: FloatArray) -> FloatArray:
    """Rotate ``(..., 3)`` vectors about z by ``alpha`` (radians, broadcast)."""
    vectors = np.asarray(vectors, dtype=np.float64)
    cos, sin = np.cos(alpha), np.sin(alpha)
    x = cos * vectors[..., 0] - sin * vectors[..., 1]
    y = sin * vectors[..., 0] + cos * vectors[..., 1]
    return np.stack((x, y, np.broadcast_to(vectors[..., 2], x.shape)), axis=-1)


def rough_centre(positions: FloatArray) -> FloatArray:
    """Mean of the measured markers of each participant-frame (NaN when none).

    Parameters
    ----------
    positions
        ``(n_frames, n_participants, n_markers, 3)`` metres, NaN where missing.

    Returns
    -------
    ``(n_frames, n_participants, 3)`` metres.
    """
    valid = ~np.isnan(positions[..., 0])
    count = valid.sum(axis=2)
    total = np.where(valid[..., None], positions, 0.0).sum(axis=2)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count[..., None] > 0, total / count[..., None], np.nan)


def walking_sign(lane: Lane, centre: FloatArray) -> NDArray[np.float64]:
    """Direction of walking along the lane, per participant: +1 (increasing s) or -1.

    Parameters
    ----------
    lane
        The lane.
    centre
        ``(n_frames, n_participants, 3)`` rough positions, NaN where unknown.

    Returns
    -------
    ``(n_participants,)`` array of +1.0 or -1.0 (+1 when the participant does not
    move along the lane or has no data).
    """
    s, _ = lane.to_lane(centre[..., :2])
    s_unwrapped = lane.unwrap(s, axis=0)
    sign = np.ones(centre.shape[1])
    for p in range(centre.shape[1]):
        values = s_unwrapped[:, p][np.isfinite(s_unwrapped[:, p])]
        if values.size >= 2:
            steps = np.diff(values)
            total = steps.sum()
            if abs(total) > 0.05:
                sign[p] = 1.0 if total > 0 else -1.0
    return sign


def estimate_orientation(
    lane: Lane,
    centre: FloatArray,
    *,
    sign: FloatArray | None = None,
    mode: str = "lane",
    frame_rate: float = 100.0,
    stop_speed: float = 0.1,
    window_s: float = 0.5,
) -> FloatArray:
    """Orientation ``alpha`` (radians) of each participant-frame.

    Parameters
    ----------
    lane
        The lane.
    centre
        ``(n_frames, n_participants, 3)`` positions (e.g. :func:`rough_centre`);
        NaN where unknown.
    sign
        ``(n_participants,)`` walking direction (:func:`walking_sign` when None).
    mode
        ``"lane"``: the lane direction at ``centre`` times ``sign`` (the paper).
        ``"velocity"``: the direction of the horizontal velocity, from a local linear
        fit over ``window_s``; the lane direction where slower than ``stop_speed``.
    frame_rate
        Frames per second (for ``"velocity"``).
    stop_speed
        Speed (m/s) below which ``"velocity"`` uses the lane direction.
    window_s
        Window of the velocity fit in seconds.

    Returns
    -------
    ``(n_frames, n_participants)`` radians, NaN where ``centre`` is NaN.
    """
    if sign is None:
        sign = walking_sign(lane, centre)
    s, _ = lane.to_lane(centre[..., :2])
    tangent = lane.tangent(s) * np.asarray(sign)[None, :, None]
    alpha = np.arctan2(tangent[..., 1], tangent[..., 0])
    if mode != "velocity":
        return alpha
    n_frames = centre.shape[0]
    half = max(1, round(window_s * frame_rate / 2))
    frames = np.arange(n_frames)
    for p in range(centre.shape[1]):
        xy = centre[:, p, :2]
        ok = np.isfinite(xy[:, 0])
        sums = WindowSums(ok.astype(float), np.where(ok[:, None], xy, 0.0))
        _, slope, _ = sums.fit(frames - half, frames + half, frames.astype(float), 2)
        speed = np.hypot(slope[:, 0], slope[:, 1]) * frame_rate
        moving = ok & (speed > stop_speed)
        alpha[moving, p] = np.arctan2(slope[moving, 1], slope[moving, 0])
    return alpha


def _shoulder_heading(positions: FloatArray, markers: tuple[str, ...]) -> FloatArray:
    """Heading the shoulders show: ``L - R`` turned by -90 degrees (radians).

    NaN where either is missing; ``markers`` must include ``L`` and ``R``.
    """
    across = positions[:, :, markers.index("L"), :2] - positions[:, :, markers.index("R"), :2]
    return np.asarray(np.arctan2(-across[..., 0], across[..., 1]))


def _less_own_turn(turn: FloatArray, seen: NDArray[np.bool_]) -> FloatArray:
    """``turn`` less each participant's median over its ``seen`` frames, wrapped.

    That median is the participant's own heading offset (shoulders not square), which
    the skeleton holds; participants never seen keep their turn.
    """
    have = seen.any(axis=0)
    own = np.zeros(turn.shape[1])
    own[have] = np.nanmedian(np.where(seen, turn, np.nan)[:, have], axis=0)
    return np.asarray(np.angle(np.exp(1j * (turn - own))))


def _window_means(
    weight: FloatArray, values: tuple[FloatArray, ...], half: int
) -> tuple[FloatArray, tuple[FloatArray, ...]]:
    """Total weight and weighted sums over frames ``t - half .. t + half`` (axis 0)."""
    n = weight.shape[0]
    lo = np.clip(np.arange(n) - half, 0, n)
    hi = np.clip(np.arange(n) + half + 1, 0, n)

    def windowed(series: FloatArray) -> FloatArray:
        cum = np.concatenate((np.zeros((1, *series.shape[1:])), np.cumsum(series, axis=0)))
        return np.asarray(cum[hi] - cum[lo])

    return windowed(weight), tuple(windowed(weight * v) for v in values)


def shoulder_corrected(
    alpha: FloatArray,
    positions: FloatArray,
    markers: tuple[str, ...],
    *,
    frame_rate: float,
    windows_s: tuple[float, ...] = (1.0, 4.0),
    min_frames_s: float = 0.2,
    max_turn: float = np.radians(30.0),
    deadband: float = np.radians(1.5),
) -> FloatArray:
    """Turn the lane orientation by the heading measured from the shoulder markers.

    Where both shoulders ``L`` and ``R`` are seen, the walking direction is the
    perpendicular of ``L - R``; its difference to ``alpha`` (the lane direction),
    averaged over a window (to leave out the shoulder yaw of the gait), turns ``alpha``
    in every frame of the window, also where a shoulder is missing. This corrects a
    lane that does not follow the walked path exactly (an oval found with slightly
    wrong straights, or people walking off the centre line).

    Parameters
    ----------
    alpha
        ``(n_frames, n_participants)`` lane orientation in radians.
    positions
        ``(n_frames, n_participants, n_markers, 3)`` metres, NaN where missing.
    markers
        Marker names; without both ``"L"`` and ``"R"`` ``alpha`` is returned unchanged.
    frame_rate
        Frames per second.
    windows_s
        Half-windows tried in turn (seconds): the first holding ``min_frames_s`` of
        shoulder measurements gives the correction; none, no correction.
    min_frames_s
        Shoulder measurements (seconds) a window needs.
    max_turn
        Larger mean differences (radians) are not trusted (a wrongly labeled
        shoulder) and give no correction.
    deadband
        Turns (radians) within this of the participant's median turn are not
        applied, larger ones are applied less this (soft threshold).

    Returns
    -------
    ``(n_frames, n_participants)`` radians.
    """
    if "L" not in markers or "R" not in markers:
        return alpha
    measured = _shoulder_heading(positions, markers)
    seen = np.isfinite(measured) & np.isfinite(alpha)
    diff = np.where(seen, measured - np.where(np.isfinite(alpha), alpha, 0.0), 0.0)
    weight = seen.astype(np.float64)
    turn = np.zeros(alpha.shape)
    done = np.zeros(alpha.shape, dtype=bool)
    for window in windows_s:
        count, (cos_sum, sin_sum) = _window_means(
            weight, (np.cos(diff), np.sin(diff)), max(1, round(window * frame_rate))
        )
        ok = ~done & (count >= min_frames_s * frame_rate)
        mean = np.arctan2(sin_sum, cos_sum)
        turn = np.where(ok & (np.abs(mean) <= max_turn), mean, turn)
        done |= ok
    # A participant's constant turn (their own heading offset, shoulders not square)
    # belongs to the skeleton: only the changes along the lane are corrected.
    counted = done & (turn != 0.0)
    have = counted.any(axis=0)
    base = np.zeros(alpha.shape[1:])
    base[have] = np.nanmedian(np.where(counted, turn, np.nan)[:, have], axis=0)
    local = turn - base
    # Turns within the noise of the average (the gait's yaw, seen in part) are left
    # out, so that a lane that fits the walked path is used as it is.
    local = np.sign(local) * np.maximum(np.abs(local) - deadband, 0.0)
    return np.asarray(alpha + np.where(done, local, 0.0))


def place_corrected(
    alpha: FloatArray,
    positions: FloatArray,
    markers: tuple[str, ...],
    lane: Lane,
    centre: FloatArray,
    *,
    window_m: float = 1.75,
    bin_m: float = 0.25,
    min_frames: int = 50,
    max_turn: float = np.radians(30.0),
) -> FloatArray:
    """Turn the orientation by the heading error everyone's shoulders show at each place.

    A lane fitted with slightly wrong straights or ends is off the walked path by the
    same angle for everybody at the same place along it. Where both shoulders are
    seen, the heading (perpendicular of ``L - R``) minus ``alpha`` minus the
    participant's median difference (their own heading offset, which the skeleton
    holds) is pooled over participants by lane position ``s`` in bins of ``bin_m``,
    averaged over ``window_m`` along the lane (which also averages out the gait's
    yaw), and added to ``alpha`` at every frame, also where the participant's own
    shoulders are not seen (a left shoulder seen alone for seconds).

    Parameters
    ----------
    alpha
        ``(n_frames, n_participants)`` orientation in radians.
    positions
        ``(n_frames, n_participants, n_markers, 3)`` metres, NaN where missing.
    markers
        Marker names; without both ``"L"`` and ``"R"`` ``alpha`` is returned unchanged.
    lane
        The lane.
    centre
        ``(n_frames, n_participants, 3)`` rough positions (for ``s``), NaN where unknown.
    window_m
        Length along the lane (m) of the pooled average.
    bin_m
        Bin length (m) of the lane positions.
    min_frames
        Shoulder measurements a window needs; fewer give no turn there.
    max_turn
        Differences from the participant's median larger than this (radians, a
        wrongly labeled shoulder) are left out.

    Returns
    -------
    ``(n_frames, n_participants)`` radians.
    """
    if "L" not in markers or "R" not in markers:
        return alpha
    measured = _shoulder_heading(positions, markers)
    s, _ = lane.to_lane(centre[..., :2])
    seen = np.isfinite(measured) & np.isfinite(alpha) & np.isfinite(s)
    if not seen.any():
        return alpha
    diff = np.angle(np.exp(1j * (measured - np.where(seen, alpha, 0.0))))
    diff = _less_own_turn(diff, seen)
    seen &= np.abs(diff) <= max_turn
    n_bins = max(4, round(lane.length / bin_m))
    position = np.where(np.isfinite(s), s, 0.0) / lane.length * n_bins
    bins = np.clip(position.astype(np.int64), 0, n_bins - 1)
    count = np.bincount(bins[seen], minlength=n_bins).astype(np.float64)
    total = np.bincount(bins[seen], weights=diff[seen], minlength=n_bins)
    half = min(max(0, int(window_m / (2 * bin_m))), (n_bins - 1) // 2)
    shifts = range(-half, half + 1)
    count = np.sum([np.roll(count, k) for k in shifts], axis=0)
    total = np.sum([np.roll(total, k) for k in shifts], axis=0)
    turn = np.where(count >= min_frames, total / np.maximum(count, 1.0), 0.0)
    # Linear between bin centres, around the lane.
    x = position - 0.5
    lo = np.floor(x).astype(np.int64)
    frac = x - lo
    local = (1.0 - frac) * turn[lo % n_bins] + frac * turn[(lo + 1) % n_bins]
    return np.asarray(alpha + np.where(np.isfinite(s), local, 0.0))


def steady_walking_direction(
    positions: FloatArray,
    centre: FloatArray,
    *,
    frame_rate: float,
    half_s: float = 0.25,
    stop_speed: float = 0.1,
) -> FloatArray:
    """Walking direction where the same markers are seen for ``half_s`` either side.

    The mean of the markers seen moves with the body only while the same markers are
    seen; over such frames the direction of its displacement across the window is
    the walking direction, cheaply and without a skeleton.

    Parameters
    ----------
    positions
        ``(n_frames, n_participants, n_markers, 3)`` metres, NaN where missing.
    centre
        ``(n_frames, n_participants, 3)`` mean of the markers seen (:func:`rough_centre`).
    frame_rate
        Frames per second.
    half_s
        Half-window in seconds.
    stop_speed
        Slower displacements (m/s) give no direction.

    Returns
    -------
    ``(n_frames, n_participants)`` radians, NaN where the window is not steady.
    """
    n = positions.shape[0]
    half = max(1, round(half_s * frame_rate))
    out = np.full(positions.shape[:2], np.nan)
    if n <= 2 * half:
        return out
    seen = np.isfinite(positions[..., 0])
    code = (seen * (1 << np.arange(seen.shape[2]))).sum(axis=2)
    run = np.cumsum(
        np.concatenate((np.ones((1, code.shape[1]), bool), code[1:] != code[:-1])), axis=0
    )
    mid = slice(half, n - half)
    steady = (run[2 * half :] == run[: n - 2 * half]) & (code[mid] > 0)
    step = centre[2 * half :, :, :2] - centre[: n - 2 * half, :, :2]
    fast = np.hypot(step[..., 0], step[..., 1]) * frame_rate / (2 * half) > stop_speed
    angle = np.arctan2(step[..., 1], step[..., 0])
    out[mid] = np.where(steady & fast, angle, np.nan)
    return out


def walk_turn_share(
    alpha: FloatArray,
    alpha_walk: FloatArray,
    positions: FloatArray,
    markers: tuple[str, ...],
    *,
    max_drift: float = np.radians(60.0),
) -> tuple[float, int]:
    """Share of the walking direction's turn from the lane that the torsos follow.

    A walker drifting across the lane walks in a direction ``alpha_walk`` turned from
    the lane's ``alpha`` by ``drift``. Where both shoulders (``L``, ``R``) are seen,
    the heading they show (the perpendicular of ``L - R``) is turned from ``alpha``
    by ``turn``. The least-squares slope of ``turn`` on ``drift`` over every
    participant-frame (each participant's median turn removed: their own heading
    offset, which the skeleton holds) is the share the torsos follow: near 0 for
    torsos that face along the lane whatever the drift, near 1 for torsos that face
    where their owner walks.

    Parameters
    ----------
    alpha
        ``(n_frames, n_participants)`` lane orientation in radians.
    alpha_walk
        ``(n_frames, n_participants)`` walking direction in radians (NaN unknown).
    positions
        ``(n_frames, n_participants, n_markers, 3)`` metres, NaN where missing.
    markers
        Marker names; without both ``"L"`` and ``"R"`` the share is 0.
    max_drift
        Drifts larger than this (radians) are left out (see :func:`walk_turned`).

    Returns
    -------
    share
        Clipped to 0..1 (0 when nothing measures it).
    n_frames
        Participant-frames that measured it.
    """
    if "L" not in markers or "R" not in markers:
        return 0.0, 0
    drift = _drift(alpha, alpha_walk, max_drift)
    turn = np.angle(np.exp(1j * (_shoulder_heading(positions, markers) - alpha)))
    seen = np.isfinite(turn) & (drift != 0.0)
    if not seen.any():
        return 0.0, 0
    turn = _less_own_turn(turn, seen)
    x, y = drift[seen], turn[seen]
    return float(np.clip(np.dot(x, y) / np.dot(x, x), 0.0, 1.0)), int(x.size)


def _drift(alpha: FloatArray, alpha_walk: FloatArray, max_drift: float) -> FloatArray:
    """Turn of the walking direction from ``alpha``, as far as a torso may follow it.

    Up to ``max_drift`` the turn itself; beyond, ``max_drift`` (with the turn's sign)
    fading to nothing at 1.5 times ``max_drift`` (a step back, a lone marker's implied
    centre turning with its torso); 0 where unknown. Continuous: a walker in a jam
    shuffling sideways at 55-75 degrees from the lane turned the orientation on and
    off by 50 degrees between two frames while cut off at ``max_drift``, and the marker
    check then dropped the walker's own markers as a jump.
    """
    drift = np.angle(np.exp(1j * (alpha_walk - alpha)))
    fade = np.clip((1.5 * max_drift - np.abs(drift)) / (0.5 * max_drift), 0.0, 1.0)
    held = np.clip(drift, -max_drift, max_drift) * fade
    return np.where(np.isfinite(held), held, 0.0)


def walk_turned(
    alpha: FloatArray,
    alpha_walk: FloatArray,
    positions: FloatArray,
    markers: tuple[str, ...],
    *,
    share: float | None = None,
    min_share: float = 0.2,
    max_drift: float = np.radians(60.0),
) -> tuple[FloatArray, float]:
    """Turn the lane orientation by the share of the walking direction's turn the torsos follow.

    ``alpha`` is turned by ``share * drift`` in every frame (``drift``: the turn of
    ``alpha_walk`` from ``alpha``, see :func:`walk_turn_share`), above all where a
    single marker is seen and nothing else measures the heading.

    Parameters
    ----------
    alpha
        ``(n_frames, n_participants)`` lane orientation in radians.
    alpha_walk
        ``(n_frames, n_participants)`` walking direction in radians (NaN unknown).
    positions
        ``(n_frames, n_participants, n_markers, 3)`` metres, NaN where missing.
    markers
        Marker names.
    share
        The share to use; None measures it (:func:`walk_turn_share`).
    min_share
        A measured share below this is the noise of the shoulders and of the walking
        direction, not a turn the torsos follow: ``alpha`` is returned unchanged.
    max_drift
        Drifts larger than this (radians) are not where a torso faces (a step back,
        the implied centre of a lone marker turning with its torso) and turn nothing.

    Returns
    -------
    alpha
        ``(n_frames, n_participants)`` radians.
    share
        The share applied (0 when none).
    """
    if share is None:
        share, _ = walk_turn_share(alpha, alpha_walk, positions, markers, max_drift=max_drift)
        if share < min_share:
            return alpha, 0.0
    return np.asarray(alpha + share * _drift(alpha, alpha_walk, max_drift)), float(share)


def walk_filtered(
    alpha: FloatArray,
    alpha_walks: tuple[FloatArray, ...],
    positions: FloatArray,
    markers: tuple[str, ...],
    *,
    frame_rate: float,
    lags_s: tuple[float, ...] = WALK_FILTER_LAGS_S,
    ridge: float = WALK_FILTER_RIDGE,
    max_drift: float = np.radians(60.0),
) -> tuple[FloatArray, FloatArray]:
    """Turn the lane orientation by the filter of the walk's drifts that the shoulders show.

    :func:`walk_turned` turns ``alpha`` by one share of one walking direction's drift.
    A torso neither turns at once with the walk nor with a drift measured over one
    window: how far it follows, and with what delay, is the trial's own (the walking
    direction of a slow walker swings with each step's sway, which a torso does not
    follow). Here the drifts of several walking directions (``alpha_walks``, e.g.
    velocities fitted over different windows), each taken at every lag of
    ``lags_s``, are combined linearly; the coefficients are the least-squares fit
    (with ``ridge`` per frame) of the heading the shoulders show, less each
    participant's median, wherever both ``L`` and ``R`` are seen. Every frame is then
    turned by the filtered drift, above all where a single marker is seen.

    Parameters
    ----------
    alpha
        ``(n_frames, n_participants)`` lane orientation in radians.
    alpha_walks
        Walking directions, each ``(n_frames, n_participants)`` radians (NaN unknown).
    positions
        ``(n_frames, n_participants, n_markers, 3)`` metres, NaN where missing.
    markers
        Marker names; without both ``"L"`` and ``"R"`` nothing is turned.
    frame_rate
        Frames per second (for ``lags_s``).
    lags_s
        Delays (s) at which each drift is taken; positive: earlier drift.
    ridge
        Ridge added per shoulder frame to the normal equations (radians squared).
    max_drift
        See :func:`walk_turned`.

    Returns
    -------
    alpha
        ``(n_frames, n_participants)`` radians (the input itself when nothing measures
        the filter).
    coefficients
        ``(len(alpha_walks), len(lags_s))``; their sum is the share of a steady
        drift that the torsos follow.
    """
    shape = (len(alpha_walks), len(lags_s))
    if "L" not in markers or "R" not in markers or not alpha_walks:
        return alpha, np.zeros(shape)
    drifts = [_drift(alpha, walk, max_drift) for walk in alpha_walks]
    lags = [round(lag * frame_rate) for lag in lags_s]
    turn = np.angle(np.exp(1j * (_shoulder_heading(positions, markers) - alpha)))
    seen = np.isfinite(turn)
    if not seen.any():
        return alpha, np.zeros(shape)
    turn = _less_own_turn(turn, seen)
    k = shape[0] * shape[1]
    normal = np.zeros((k, k))
    target = np.zeros(k)
    # One participant at a time: the lagged drifts of one walker are small.
    for p in np.flatnonzero(seen.any(axis=0)).tolist():
        x = _lagged(drifts, p, lags)[seen[:, p]]
        normal += x.T @ x
        target += x.T @ turn[seen[:, p], p]
    normal += ridge * int(seen.sum()) * np.eye(k)
    coefficients = np.asarray(np.linalg.solve(normal, target), dtype=np.float64)
    out = np.array(alpha, dtype=np.float64, copy=True)
    for p in range(alpha.shape[1]):
        out[:, p] += _lagged(drifts, p, lags) @ coefficients
    return out, coefficients.reshape(shape)


def _lagged(drifts: list[FloatArray], p: int, lags: list[int]) -> FloatArray:
    """Participant ``p``'s drifts, each delayed by every lag (frames).

    ``(n_frames, len(drifts) * len(lags))``; 0 beyond the trial's ends.
    """
    n = drifts[0].shape[0]
    columns = np.zeros((n, len(drifts) * len(lags)))
    for i, drift in enumerate(drifts):
        for j, lag in enumerate(lags):
            column = columns[:, i * len(lags) + j]
            if lag >= 0:
                column[lag:] = drift[: n - lag, p]
            else:
                column[:lag] = drift[-lag:, p]
    return columns
