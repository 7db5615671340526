"""Labeled ring trials with known truth, for the estimation tests and tuning.

People walk single file on a circle at about 1 m/s; their speeds follow a slow wave
that travels along the ring (neighbours' speeds are correlated, as in a jam wave).
Each carries a rigid four-marker skeleton (H on the head, L and R on the shoulders,
N 7 cm inside R and 3 cm forward) of their own size, moved by the gait: lateral sway,
vertical bob, shoulder yaw; the head has its own sway. The truth is the mean of the
four noise-free markers. Markers are hidden by the paper's two-state Markov model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from crowdmocap.data import MarkerSet
from crowdmocap.geometry.lane import CircleLane, Lane

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class RingTrial:
    """A simulated trial: full and degraded markers, and the truth."""

    lane: Lane
    full: MarkerSet
    markers: MarkerSet
    truth: FloatArray  # (n_frames, n_participants, 3)


def markov_visibility(
    rng: np.random.Generator, n_frames: int, n_series: int, a: float, tau: float, dt: float
) -> NDArray[np.bool_]:
    """Visibility ``(n_frames, n_series)`` from the paper's two-state Markov model."""
    if a <= 0:
        return np.ones((n_frames, n_series), dtype=bool)
    p_on = min(dt / tau, 1.0)  # 0 -> 1
    p_off = min(a * dt / ((1 - a) * tau), 1.0)  # 1 -> 0
    out = np.empty((n_frames, n_series), dtype=bool)
    state = rng.random(n_series) < 1 - a
    draws = rng.random((n_frames, n_series))
    for f in range(n_frames):  # test helper: a short loop over frames is fine here
        out[f] = state
        flip = np.where(state, draws[f] < p_off, draws[f] < p_on)
        state = state ^ flip
    return out


def make_ring_trial(
    rng: np.random.Generator,
    *,
    n_people: int = 12,
    seconds: float = 60.0,
    frame_rate: float = 100.0,
    radius: float = 2.0,
    speed: float = 1.0,
    speed_wave: float = 0.2,
    wave_period_s: float = 12.0,
    direction: float = 1.0,
    noise: float = 0.001,
    a: float = 0.0,
    tau: float = 1.0,
    gait: bool = True,
    stop: tuple[int, float, float] | None = None,
    lane: Lane | None = None,
) -> RingTrial:
    """Simulate a labeled ring trial.

    ``stop = (person, start_s, duration_s)`` makes one person (and, through the
    wave, nobody else) stand still for a while. ``lane`` replaces the circle of
    ``radius`` (e.g. an oval).
    """
    lane = lane if lane is not None else CircleLane(radius)
    n_frames = round(seconds * frame_rate)
    dt = 1.0 / frame_rate
    t = np.arange(n_frames) * dt
    length = lane.length
    s0 = np.arange(n_people) * length / n_people + rng.uniform(-0.1, 0.1, n_people)
    phase = 2 * np.pi * np.arange(n_people) / n_people + rng.uniform(0, 2 * np.pi)
    v = speed * (1 + speed_wave * np.sin(2 * np.pi * t[:, None] / wave_period_s - phase))
    v = v * rng.uniform(0.995, 1.005, n_people)  # single file: nobody overtakes
    if stop is not None:
        who, start, duration = stop
        ramp = np.clip(np.minimum(t - start, start + duration - t) / 0.5, 0, 1)
        v[:, who] *= 1 - ramp
    s = s0 + direction * np.concatenate((np.zeros((1, n_people)), np.cumsum(v[:-1] * dt, 0)))
    tangent = lane.tangent(s) * direction
    heading = np.arctan2(tangent[..., 1], tangent[..., 0])
    f_step = rng.uniform(1.8, 2.0, n_people)
    g = 1.0 if gait else 0.0
    ph = rng.uniform(0, 2 * np.pi, (3, n_people))
    sway = g * 0.02 * np.sin(np.pi * f_step * t[:, None] + ph[0])
    bob = g * 0.02 * np.sin(2 * np.pi * f_step * t[:, None] + ph[1])
    yaw = g * np.radians(5) * np.sin(np.pi * f_step * t[:, None] + ph[0] + 0.5)
    head_sway = g * 0.01 * np.sin(np.pi * f_step * t[:, None] + ph[2])
    d = rng.uniform(-0.05, 0.05, n_people) + sway
    centre_xy = lane.from_lane(s, d)
    scale = rng.uniform(0.9, 1.1, n_people)
    shoulder = 1.45 * scale
    body = np.zeros((n_people, 4, 3))
    body[:, 0] = np.stack((0.02 + 0 * scale, 0 * scale, 1.7 * scale), axis=-1)
    body[:, 1] = np.stack((0 * scale, 0.2 * scale, shoulder), axis=-1)
    body[:, 2] = np.stack((0 * scale, -0.2 * scale, shoulder), axis=-1)
    body[:, 3] = np.stack((0.03 + 0 * scale, -0.2 * scale + 0.07, shoulder), axis=-1)
    body -= body.mean(axis=1, keepdims=True)
    centre_z = body[:, :, 2].mean(axis=1) * 0 + 1.5 * scale  # height of the markers' mean
    angle = heading[:, :, None] + np.concatenate(
        (np.zeros((n_frames, n_people, 1)), np.repeat(yaw[:, :, None], 3, axis=2)), axis=2
    )
    cos, sin = np.cos(angle), np.sin(angle)
    bx, by, bz = body[None, ..., 0], body[None, ..., 1], body[None, ..., 2]
    pos = np.empty((n_frames, n_people, 4, 3))
    pos[..., 0] = centre_xy[..., None, 0] + cos * bx - sin * by
    pos[..., 1] = centre_xy[..., None, 1] + sin * bx + cos * by
    pos[..., 2] = centre_z[None, :, None] + bob[..., None] + bz
    # The head sways on its own, across the walking direction.
    pos[:, :, 0, 0] += -np.sin(heading) * head_sway
    pos[:, :, 0, 1] += np.cos(heading) * head_sway
    truth = pos.mean(axis=2)
    noisy = pos + rng.normal(0, noise, pos.shape)
    visible = markov_visibility(rng, n_frames, n_people * 4, a, tau, dt).reshape(
        n_frames, n_people, 4
    )
    hidden = np.where(visible[..., None], noisy, np.nan)
    ids = tuple(f"P{p + 1:02d}" for p in range(n_people))
    names = ("H", "L", "R", "N")
    return RingTrial(
        lane,
        MarkerSet(frame_rate, ids, names, noisy),
        MarkerSet(frame_rate, ids, names, hidden),
        truth,
    )


def horizontal_error(truth: FloatArray, estimate: FloatArray) -> FloatArray:
    """Horizontal distance between truth and estimate, per participant-frame."""
    return np.hypot(*(estimate[..., :2] - truth[..., :2]).transpose(2, 0, 1))
