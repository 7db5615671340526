"""Single-file walking along the lane, simulated or driven by real trajectories.

The simulated walk is a stochastic optimal-velocity model with a collision-free
speed function (Tordeux et al.'s collision-free speed model in one dimension):
participant ``i`` follows ``i + 1`` at distance ``gap`` and relaxes its speed with the
relaxation time ``relaxation`` towards ``V(gap) = clip((gap - l_i) / T_i, 0, v0_i)``,
plus white noise. With ``T / relaxation < 2`` the uniform flow is unstable at densities
where ``V`` is not saturated, so stop-and-go waves appear in dense crowds. The walk is
stepped at ``walk_rate_hz`` after a warm-up of 30 s and interpolated monotonically
(PCHIP) to the frame rate; a hard floor on the gap keeps the order and prevents overlap.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline, PchipInterpolator

from crowdmocap.errors import InputNotFoundError, InvalidDataError, InvalidFileError
from crowdmocap.geometry.lane import Lane, OvalLane
from crowdmocap.simulation.options import SceneOptions

__all__ = ["Walk", "equilibrium_speed", "read_petrack", "simulate_walk", "walk_from_trajectories"]

FloatArray = NDArray[np.float64]

WARMUP_S = 30.0


@dataclass(frozen=True)
class Walk:
    """Positions of the participants along the lane, frame by frame.

    Parameters
    ----------
    s
        ``(n_frames, n_participants)`` unwrapped arc length along the lane (metres,
        counter-clockwise positive).
    d
        ``(n_frames, n_participants)`` lateral offset from the centre line (outwards).
    speed
        ``(n_frames, n_participants)`` walking speed along the lane (m/s, >= 0).
    heights
        ``(n_participants,)`` body heights from the trajectory file, or None.
    info
        Facts for ``scene.json`` (model parameters drawn, the file mapping...).
    """

    s: FloatArray
    d: FloatArray
    speed: FloatArray
    heights: FloatArray | None = None
    info: dict[str, object] = field(default_factory=dict)


def equilibrium_speed(
    density: FloatArray, *, time_gap_s: float, min_spacing_m: float, desired_speed_mps: float
) -> FloatArray:
    """Speed of the uniform flow at a density (1/m) in the collision-free speed model."""
    gap = 1.0 / np.asarray(density, dtype=np.float64)
    return np.clip((gap - min_spacing_m) / time_gap_s, 0.0, desired_speed_mps)


def _lateral(
    n_steps: int, n: int, dt: float, width: float, rng: np.random.Generator
) -> FloatArray:
    """Ornstein-Uhlenbeck lateral offsets around a personal mean, kept inside the lane."""
    room = max(width / 2 - 0.22, 0.0)
    mean = rng.normal(0.0, 0.3 * room + 0.01, size=n)
    sigma, tau = 0.02 + 0.2 * room, 2.0
    out = np.empty((n_steps, n))
    x = mean + rng.normal(0.0, sigma, size=n)
    kicks = rng.normal(0.0, sigma * np.sqrt(2 * dt / tau), size=(n_steps, n))
    for k in range(n_steps):
        x = x + (mean - x) * dt / tau + kicks[k]
        out[k] = x
    return np.clip(out, -(room + 0.05), room + 0.05)


def _follow(
    n: int,
    length: float,
    options: SceneOptions,
    rng: np.random.Generator,
    *,
    n_warm: int,
    n_steps: int,
    desired_shift: float = 0.0,
) -> tuple[FloatArray, dict[str, object]]:
    """Step ``n`` people following each other single file on a closed lane.

    Returns the ``(n_steps, n)`` progress after the warm-up (participant ``i`` follows
    ``i + 1``) and the drawn parameters.
    """
    dt = 1.0 / options.walk_rate_hz
    v0 = np.clip(
        rng.normal(options.desired_speed_mps + desired_shift, options.desired_speed_sd_mps, n),
        0.5,
        2.2,
    )
    gap_time = np.clip(rng.normal(options.time_gap_s, 0.15 * options.time_gap_s, n), 0.3, 3.0)
    spacing = np.clip(rng.normal(options.min_spacing_m, 0.04, n), 0.25, 0.6)
    spacing = np.minimum(spacing, 0.9 * length / n)  # a full lane still fits everyone
    hard = 0.8 * spacing
    # Evenly spread start with a little jitter; participant i follows i + 1.
    spread = length / n
    progress = np.arange(n) * spread + rng.uniform(-0.15, 0.15, n) * spread
    progress.sort()
    gap0 = np.diff(np.append(progress, progress[0] + length))
    speed = np.clip((gap0 - spacing) / gap_time, 0.0, v0)
    total = n_warm + n_steps
    noise = rng.normal(0.0, options.speed_noise_mps * np.sqrt(dt), size=(total, n))
    kept = np.empty((n_steps, n))
    lead = np.roll(np.arange(n), -1)
    wrap = np.zeros(n)
    wrap[-1] = length
    for k in range(total):
        gap = progress[lead] + wrap - progress
        target = np.clip((gap - spacing) / gap_time, 0.0, v0)
        speed = speed + (target - speed) * (dt / options.relaxation_s) + noise[k]
        speed = np.clip(speed, 0.0, np.maximum(gap - hard, 0.0) / dt)
        speed = np.minimum(speed, 1.3 * v0)
        progress = progress + speed * dt
        if k >= n_warm:
            kept[k - n_warm] = progress
    drawn = {
        "desired_speed_mps": v0.round(4).tolist(),
        "time_gap_s": gap_time.round(4).tolist(),
        "min_spacing_m": spacing.round(4).tolist(),
    }
    return kept, drawn


def simulate_walk(
    options: SceneOptions, lane: Lane, n_frames: int, *, rng: np.random.Generator
) -> Walk:
    """Simulate single-file walking with stop-and-go along ``lane``.

    With ``options.overtaking`` the lane holds two files side by side (at ``-w/4`` and
    ``+w/4``), the outer one walking 0.25 m/s faster in free flow, so that people pass
    each other; within each file the order is kept.

    Parameters
    ----------
    options
        The scene (participants, speeds, model parameters, direction).
    lane
        The lane walked.
    n_frames
        Frames to produce at ``options.frame_rate``.
    rng
        Source of randomness.

    Returns
    -------
    Walk
        Positions in lane coordinates; without overtaking participant ``i`` follows
        ``i + 1`` (modulo ``n``).
    """
    n = options.n_participants
    length = lane.length
    dt = 1.0 / options.walk_rate_hz
    duration = n_frames / options.frame_rate
    n_warm = round(WARMUP_S / dt)
    n_steps = int(np.ceil(duration / dt)) + 2
    times = np.arange(n_steps) * dt
    frame_times = np.arange(n_frames) / options.frame_rate
    info: dict[str, object] = {
        "model": "collision-free speed model (single file), stochastic, relaxation",
        "warmup_s": WARMUP_S,
        "density_per_m": n / length,
    }
    if options.overtaking and n >= 2:
        n_outer = n // 2
        inner, drawn_in = _follow(
            n - n_outer, length, options, rng, n_warm=n_warm, n_steps=n_steps
        )
        outer, drawn_out = _follow(
            n_outer, length, options, rng, n_warm=n_warm, n_steps=n_steps, desired_shift=0.25
        )
        outer = outer + rng.uniform(0, length / n_outer)
        kept = np.concatenate((inner, outer), axis=1)
        quarter = options.lane_width_m / 4
        d_steps = np.concatenate(
            (
                _lateral(n_steps, n - n_outer, dt, options.lane_width_m / 2, rng) - quarter,
                _lateral(n_steps, n_outer, dt, options.lane_width_m / 2, rng) + quarter,
            ),
            axis=1,
        )
        order = np.argsort(np.mod(kept[0], length))
        kept, d_steps = kept[:, order], d_steps[:, order]
        info["files"] = {"inner": drawn_in, "outer": drawn_out}
        info["file_of_participant"] = np.where(order < n - n_outer, "inner", "outer").tolist()
    else:
        kept, drawn = _follow(n, length, options, rng, n_warm=n_warm, n_steps=n_steps)
        d_steps = _lateral(n_steps, n, dt, options.lane_width_m, rng)
        info.update(drawn)
    interp = PchipInterpolator(times, kept, axis=0)
    p = interp(frame_times)
    v = np.maximum(interp.derivative()(frame_times), 0.0)
    d = CubicSpline(times, d_steps, axis=0)(frame_times)
    s = options.direction * p
    start = rng.uniform(0, length)
    info["mean_speed_mps"] = float(v.mean()) if v.size else 0.0
    return Walk(s=s + start, d=d, speed=v, info=info)


# ----------------------------------------------------------------- real trajectories
def read_petrack(path: str | Path, *, frame_rate: float = 25.0) -> tuple[FloatArray, float]:
    """Read PeTrack text (``id frame x y z ...`` in metres).

    Parameters
    ----------
    path
        The file.
    frame_rate
        Frame rate to assume when the header has no ``# framerate:`` line.

    Returns
    -------
    rows, frame_rate
        ``(n_rows, 5)`` array ``id, frame, x, y, z`` and the frame rate in hertz.
    """
    path = Path(path)
    if not path.is_file():
        raise InputNotFoundError(
            "Expected a PeTrack trajectory file", path=str(path), hint="check the path"
        )
    rate = frame_rate
    rows: list[list[float]] = []
    with path.open(encoding="utf-8", errors="replace") as handle:
        for line in handle:
            text = line.strip()
            if not text:
                continue
            if text.startswith("#"):
                match = re.search(r"framerate:\s*([0-9.]+)", text)
                if match:
                    rate = float(match.group(1))
                continue
            parts = text.split()
            try:
                values = [float(x) for x in parts[:5]]
            except ValueError as exc:
                raise InvalidFileError(
                    f"Expected numeric columns 'id frame x y z', but got {text[:60]!r}",
                    path=str(path),
                ) from exc
            if len(values) < 4:
                raise InvalidFileError(
                    f"Expected at least 'id frame x y', but got {text[:60]!r}", path=str(path)
                )
            rows.append(values + [np.nan] * (5 - len(values)))
    if not rows:
        raise InvalidFileError("Expected trajectory rows, but found none", path=str(path))
    return np.asarray(rows, dtype=np.float64), rate


def _fit_data_lane(xy: FloatArray) -> tuple[FloatArray, FloatArray, OvalLane]:
    """Centre, principal axes and a fitted oval of real lane positions ``(n, 2)``."""
    centre = (xy.min(axis=0) + xy.max(axis=0)) / 2
    rel = xy - centre
    _, vecs = np.linalg.eigh(np.cov(rel.T))
    axes = vecs[:, ::-1]  # major axis first
    if np.linalg.det(axes) < 0:
        axes[:, 1] *= -1
    uv = rel @ axes
    u_max = np.percentile(np.abs(uv[:, 0]), 99.5)
    middle = np.abs(uv[:, 0]) < 0.25 * u_max
    radius = float(np.median(np.abs(uv[middle, 1]))) if middle.any() else float(u_max)
    straight = max(0.0, 2 * (u_max - radius))
    if straight < 0.2:
        straight = 0.0
    return centre, axes, OvalLane(straight, max(radius, 0.3))


def walk_from_trajectories(options: SceneOptions, lane: Lane, *, rng: np.random.Generator) -> Walk:
    """Drive the walk with real trajectories resampled to the frame rate.

    Each file position is mapped to lane coordinates of a lane fitted to the data
    (an oval, or a circle when the straights are short), the arc length is scaled to
    the scene's lane, the lateral offset is kept (within the lane) and the series are
    resampled with cubic splines. The walking direction is mirrored when it differs
    from ``options.direction``. The trial lasts the common span of all participants
    from ``options.trajectories_start_s`` into it, at most ``options.duration_s``.
    """
    if options.from_trajectories is None:
        raise InvalidDataError("Expected from_trajectories to name a file.")
    rows, rate = read_petrack(
        options.from_trajectories, frame_rate=options.trajectories_frame_rate
    )
    ids = np.unique(rows[:, 0])
    centre, axes, data_lane = _fit_data_lane(rows[:, 2:4])
    t_first = max(rows[rows[:, 0] == i, 1].min() for i in ids) / rate
    t_last = min(rows[rows[:, 0] == i, 1].max() for i in ids) / rate
    common = t_last - t_first
    t_first += options.trajectories_start_s
    span = min(t_last - t_first, options.duration_s)
    if span <= 1.0:
        raise InvalidDataError(
            f"Expected participants seen together for more than 1 s after "
            f"trajectories_start_s = {options.trajectories_start_s:g} s, but the common span "
            f"is {common:.2f} s",
            hint="use a file where all participants are present at once, or start earlier",
        )
    n_frames = int(np.floor(span * options.frame_rate))
    frame_times = t_first + np.arange(n_frames) / options.frame_rate
    scale = lane.length / data_lane.length
    s_all, d_all, heights = [], [], []
    for pid in ids:
        mine = rows[rows[:, 0] == pid]
        mine = mine[np.argsort(mine[:, 1])]
        t = mine[:, 1] / rate
        keep = np.concatenate(([True], np.diff(t) > 0))
        mine, t = mine[keep], t[keep]
        s, d = data_lane.to_lane((mine[:, 2:4] - centre) @ axes)
        s = np.unwrap(s, period=data_lane.length)
        s_all.append(CubicSpline(t, s)(frame_times))
        d_all.append(CubicSpline(t, d)(frame_times))
        z = mine[:, 4]
        heights.append(float(np.nanmedian(z)) if np.isfinite(z).any() else np.nan)
    s_arr = np.stack(s_all, axis=1) * scale
    d_arr = np.stack(d_all, axis=1)
    sign = 1.0 if np.nanmean(s_arr[-1] - s_arr[0]) >= 0 else -1.0
    progress = sign * s_arr
    order = np.argsort(progress[0])
    progress, d_arr = progress[:, order], d_arr[:, order]
    room = max(options.lane_width_m / 2 - 0.15, 0.0)
    d_arr = np.clip(d_arr, -room, room)
    speed = np.maximum(np.gradient(progress, axis=0) * options.frame_rate, 0.0)
    h = np.asarray(heights)[order]
    h_out = h if np.all((h > 1.3) & (h < 2.2)) else None
    start = rng.uniform(0, lane.length)
    info = {
        "from_trajectories": str(options.from_trajectories),
        "file_frame_rate": rate,
        "file_ids": [int(i) for i in ids[order]],
        "file_lane": data_lane.to_dict(),
        "file_centre": centre.tolist(),
        "arc_scale": scale,
        "file_direction": "counter-clockwise" if sign > 0 else "clockwise",
        "start_time_s": float(t_first),
    }
    return Walk(
        s=options.direction * progress + start, d=d_arr, speed=speed, heights=h_out, info=info
    )
