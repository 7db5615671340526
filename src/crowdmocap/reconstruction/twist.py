"""Torso twist: frames where the markers seen show a body turned far from ``alpha``.

The orientation ``alpha`` (eq. 4) is the lane direction, corrected over seconds by
the shoulders on an oval. A walker who turns the torso well away from it for a
moment (looking back, starting to walk, squeezing past) moves every marker's
offset: with ``H`` hidden, the centre the shoulders imply is then off by several
centimetres, and the marker check drops the shoulder that disagrees most. Where the
markers seen fit the skeleton turned by an angle far larger than the gait's yaw,
and fit it well, that angle is added to ``alpha`` (:func:`twist_corrected`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from crowdmocap.errors import ConfigError
from crowdmocap.reconstruction.orientation import _window_means

FloatArray = NDArray[np.float64]

__all__ = ["measured_twist", "twist_corrected"]


#: Misfit (m) over which a frame is fitted again with R and N exchanged.
SWAP_TRIAL_RESIDUAL_M = 0.01
#: Participant-markers fitted at once (see ``_procrustes``).
FIT_BLOCK_SAMPLES = 1 << 18


def measured_twist(
    positions: FloatArray,
    alpha: FloatArray,
    offsets: FloatArray,
    *,
    interchangeable: tuple[int, int] | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Turn about z that best maps the skeleton in the ``alpha`` frame onto the markers.

    A two-dimensional Procrustes fit per participant-frame over the markers seen:
    both sets are centred on their mean, the angle maximises their agreement. With
    ``interchangeable`` (two marker indices, R and N), a frame of three markers or more,
    one of them R or N, that fits worse than :data:`SWAP_TRIAL_RESIDUAL_M` is fitted
    again with the two markers' offsets exchanged, and keeps the better fit: the
    labeling may swap R and N, and a swapped pair 6-8 cm apart spoils the fit.

    Parameters
    ----------
    positions
        ``(n_frames, n_participants, n_markers, 3)`` metres, NaN where missing.
    alpha
        ``(n_frames, n_participants)`` orientation in radians.
    offsets
        ``(n_participants, n_markers, 3)`` skeleton offsets in the body frame.

    Returns
    -------
    angle
        ``(n_frames, n_participants)`` radians in ``[-pi, pi]`` (0 with fewer than
        two markers).
    leverage
        Sum of squared horizontal distances (m^2) of the skeleton's markers seen
        from their mean: how well the frame determines the angle.
    residual
        Root mean square horizontal distance (m) between the turned skeleton and the
        markers, NaN with fewer than two markers.
    """
    angle, leverage, residual = _procrustes(positions, alpha, offsets)
    if interchangeable is None:
        return angle, leverage, residual
    a, b = interchangeable
    # Only frames that fit poorly (over 1 cm) and show R or N among three markers or
    # more are tried the other way: two markers fit either name by their distance alone.
    shown = np.isfinite(positions[..., 0])
    seen = shown[..., [a, b]].any(axis=-1) & (shown.sum(axis=-1) >= 3)
    poor = seen & (residual > SWAP_TRIAL_RESIDUAL_M)
    frames = np.flatnonzero(poor.any(axis=1))
    if frames.size == 0:
        return angle, leverage, residual
    swapped = offsets.copy()
    swapped[..., [a, b], :] = offsets[..., [b, a], :]
    other = _procrustes(positions[frames], alpha[frames], swapped)
    better = poor[frames] & (other[2] < residual[frames])
    for mine, theirs in zip((angle, leverage, residual), other, strict=True):
        mine[frames] = np.where(better, theirs, mine[frames])
    return angle, leverage, residual


def _procrustes(
    positions: FloatArray, alpha: FloatArray, offsets: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """:func:`measured_twist` with the markers' names as given, in blocks of frames.

    Every frame is fitted on its own: blocks of about :data:`FIT_BLOCK_SAMPLES`
    participant-markers keep the fit's dozen temporaries small on long trials.
    """
    n = positions.shape[0]
    step = max(1, FIT_BLOCK_SAMPLES // max(1, int(np.prod(positions.shape[1:3]))))
    if n <= step:
        return _procrustes_block(positions, alpha, offsets)
    blocks = [
        _procrustes_block(positions[a : a + step], alpha[a : a + step], offsets)
        for a in range(0, n, step)
    ]
    angle, leverage, residual = (np.concatenate(parts) for parts in zip(*blocks, strict=True))
    return angle, leverage, residual


def _procrustes_block(
    positions: FloatArray, alpha: FloatArray, offsets: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """:func:`_procrustes` on one block of frames."""
    known = np.asarray(np.isfinite(offsets[..., :2]).all(axis=-1), dtype=bool)
    oriented = np.isfinite(alpha)
    seen = np.isfinite(positions[..., :2]).all(axis=-1) & oriented[..., None] & known[None]
    count = seen.sum(axis=2)
    many = np.maximum(count, 1)[..., None]
    turn = np.where(oriented, alpha, 0.0)[..., None]
    cos, sin = np.cos(turn), np.sin(turn)
    ox, oy = offsets[None, ..., 0], offsets[None, ..., 1]
    # The skeleton turned by alpha (a) and the markers (b), each centred on the mean of
    # the markers seen; 0 where a marker is not seen. One array per axis.
    centred = []
    for x in (cos * ox - sin * oy, sin * ox + cos * oy, positions[..., 0], positions[..., 1]):
        x = np.where(seen, x, 0.0)
        x -= x.sum(axis=2, keepdims=True) / many
        x[~seen] = 0.0
        centred.append(x)
    ax, ay, bx, by = centred
    cross = (ax * by - ay * bx).sum(axis=2)
    dot = (ax * bx + ay * by).sum(axis=2)
    two = count >= 2
    angle = np.where(two, np.arctan2(cross, dot), 0.0)
    leverage = np.where(two, (ax * ax + ay * ay).sum(axis=2), 0.0)
    # |b - R a|^2 summed over the markers, R the turn by ``angle``.
    miss = leverage + (bx * bx + by * by).sum(axis=2)
    miss -= 2.0 * (np.cos(angle) * dot + np.sin(angle) * cross)
    rms = np.sqrt(np.maximum(miss, 0.0) / np.maximum(count, 1))
    residual = np.where(two, rms, np.nan)
    return angle, leverage, residual


def twist_corrected(
    alpha: FloatArray,
    positions: FloatArray,
    offsets: FloatArray,
    *,
    frame_rate: float,
    threshold: float = np.radians(12.0),
    window_s: float = 0.1,
    hold_s: float = 1.0,
    min_leverage: float = 0.02,
    max_residual: float = 0.02,
    max_twist: float = np.radians(60.0),
    interchangeable: tuple[int, int] | None = None,
) -> tuple[FloatArray, int]:
    """Add the torso twist to ``alpha`` where it is large and the markers fit it well.

    The per-frame twist of :func:`measured_twist` (frames whose markers span at least
    ``min_leverage``, fit the turned skeleton within ``max_residual`` and turn it by at
    most ``max_twist``) is averaged over ``window_s`` either side, weighted by
    leverage, and carried to frames that do not measure it (a shoulder seen alone):
    interpolated across gaps of up to twice ``hold_s``, held otherwise, fading to
    nothing between half ``hold_s`` and ``hold_s`` beyond the frames the average
    reaches. Twists under ``threshold`` (the gait's yaw and the shoulders' noise)
    change nothing; from ``threshold`` to twice it the share added grows from none to
    all, so that ``alpha`` does not jump.

    Parameters
    ----------
    alpha
        ``(n_frames, n_participants)`` orientation in radians.
    positions
        ``(n_frames, n_participants, n_markers, 3)`` metres, NaN where missing.
    offsets
        ``(n_participants, n_markers, 3)`` skeleton offsets in the body frame.
    frame_rate
        Frames per second.
    threshold
        Smallest twist (radians) that is corrected; finite and above 0.
    window_s
        Half-window (seconds) of the average.
    hold_s
        Farthest (seconds) a measured twist is carried to frames without one (beyond
        the ``window_s`` of the average).
    min_leverage
        Least spread (m^2, :func:`measured_twist`) of a frame that measures the twist.
    max_residual
        Largest misfit (m) of a frame that measures the twist.
    max_twist
        Largest twist (radians) a frame may measure: more is a shoulder named on the
        wrong side (``L`` for ``R``, which two markers alone fit as well as a turn),
        not a torso turned while walking. Under pi.
    interchangeable
        Two marker indices (R and N) whose names the labeling may swap; see
        :func:`measured_twist`.

    Returns
    -------
    alpha
        ``(n_frames, n_participants)`` radians.
    n_frames
        Participant-frames whose orientation changed.
    """
    if not 0.0 < threshold < np.inf:
        raise ConfigError(
            f"Expected threshold > 0 and finite, but got {threshold!r}.",
            hint="pass a twist in radians, e.g. numpy.radians(12.0)",
        )
    angle, leverage, residual = measured_twist(
        positions, alpha, offsets, interchangeable=interchangeable
    )
    fits = (leverage >= min_leverage) & (residual <= max_residual) & (np.abs(angle) <= max_twist)
    weight = np.where(fits, leverage, 0.0)
    total, (cos_sum, sin_sum) = _window_means(
        weight, (np.cos(angle), np.sin(angle)), max(1, round(window_s * frame_rate))
    )
    mean = _carried(np.arctan2(sin_sum, cos_sum), total > 0, round(hold_s * frame_rate))
    share = np.clip((np.abs(mean) - threshold) / threshold, 0.0, 1.0)
    share = np.where(np.isfinite(alpha), share, 0.0)
    return np.asarray(alpha + share * mean), int((share > 0).sum())


def _carried(angle: FloatArray, measured: NDArray[np.bool_], hold: int) -> FloatArray:
    """Carry ``angle`` along axis 0 from the ``measured`` frames to the others.

    Between two measured frames at most ``2 * hold`` apart it is interpolated
    linearly, elsewhere the nearest measured value is taken; it then fades linearly
    to 0 over the last half of ``hold`` frames from the nearest measured frame (0
    beyond), so that nothing jumps. The angles lie within ``+-max_twist`` of
    :func:`twist_corrected` (under pi): they are interpolated without wrapping.
    """
    n = angle.shape[0]
    frames = np.arange(n)[:, None]
    cols = np.arange(angle.shape[1])[None, :]
    before = np.maximum.accumulate(np.where(measured, frames, -1), axis=0)
    after = np.minimum.accumulate(np.where(measured, frames, n)[::-1], axis=0)[::-1]
    has_before, has_after = before >= 0, after < n
    at_before = np.where(has_before, angle[np.clip(before, 0, n - 1), cols], 0.0)
    at_after = np.where(has_after, angle[np.clip(after, 0, n - 1), cols], 0.0)
    to_before = np.where(has_before, frames - before, np.inf)
    to_after = np.where(has_after, after - frames, np.inf)
    gap = after - before
    between = has_before & has_after & (gap <= 2 * hold)
    share = np.where(gap > 0, (frames - before) / np.maximum(gap, 1), 0.0)
    value = np.where(
        between,
        at_before + share * (at_after - at_before),
        np.where(to_before <= to_after, at_before, at_after),
    )
    distance = np.minimum(to_before, to_after)
    fade = np.clip((hold - distance) / max(hold / 2, 1.0), 0.0, 1.0)
    return np.asarray(value * np.where(distance == 0, 1.0, fade))
