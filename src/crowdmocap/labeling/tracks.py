"""Centre tracks of groups and the crowd's velocity field along the lane."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from crowdmocap.data import Capture
from crowdmocap.labeling._tables import (
    FloatArray,
    IntArray,
    SampleTable,
    circular_difference,
    unwrap_segments,
)

__all__ = ["FlowField", "GroupTracks", "build_flow_field", "build_group_tracks"]


@dataclass(frozen=True)
class GroupTracks:
    """Per-frame centre of each group, stored compactly (one block per group).

    Parameters
    ----------
    start, stop
        ``(n_groups,)`` first frame and frame after the last.
    offset
        ``(n_groups + 1,)`` offsets of each group's block.
    s
        Centre along the lane (unwrapped within the group), NaN on empty frames.
    d
        Centre across the lane.
    count
        Number of markers seen on each frame.
    n_samples
        ``(n_groups,)`` samples of each group.
    period
        Lane length.
    """

    start: IntArray
    stop: IntArray
    offset: IntArray
    s: FloatArray
    d: FloatArray
    count: IntArray
    n_samples: IntArray
    period: float

    @property
    def n_groups(self) -> int:
        """Number of groups."""
        return int(self.start.size)

    def block(self, g: int) -> slice:
        """Rows of group ``g``."""
        return slice(int(self.offset[g]), int(self.offset[g + 1]))

    def s_at(self, g: IntArray, frame: IntArray) -> FloatArray:
        """Centre of groups ``g`` at ``frame`` (clipped into each group's span)."""
        f = np.clip(frame, self.start[g], self.stop[g] - 1)
        return self.s[self.offset[g] + f - self.start[g]]

    def end_velocity(self, g: IntArray, frame_rate: float, *, at_end: bool) -> FloatArray:
        """Velocity along the lane over (at most) the last or first 0.5 s of each group."""
        span = np.maximum(1, np.minimum(self.stop[g] - self.start[g] - 1, round(0.5 * frame_rate)))
        if at_end:
            f1 = self.stop[g] - 1
            f0 = f1 - span
        else:
            f0 = self.start[g]
            f1 = f0 + span
        v = (self.s_at(g, f1) - self.s_at(g, f0)) * frame_rate / np.maximum(f1 - f0, 1)
        short = self.stop[g] - self.start[g] < 2
        return np.where(short, np.nan, v)


def build_group_tracks(
    capture: Capture,
    table: SampleTable,
    group: IntArray,
    n_groups: int,
    *,
    chunk_samples: int = 1 << 18,
) -> GroupTracks:
    """Compute the centre track of each group from its markers."""
    frag_group = group
    start = np.full(n_groups, np.iinfo(np.int64).max, dtype=np.int64)
    stop = np.zeros(n_groups, dtype=np.int64)
    grouped = frag_group >= 0
    np.minimum.at(start, frag_group[grouped], capture.fragment_start[grouped])
    np.maximum.at(stop, frag_group[grouped], capture.fragment_stop[grouped])
    offset = np.concatenate(([0], np.cumsum(stop - start))).astype(np.int64)
    n = int(offset[-1])
    period = table.period
    cos_sum = np.zeros(n)
    sin_sum = np.zeros(n)
    d_sum = np.zeros(n)
    count = np.zeros(n, dtype=np.int64)
    n_samples = np.zeros(n_groups, dtype=np.int64)
    # Samples in chunks: the per-sample temporaries stay small whatever the trial's
    # length. ``np.add.at`` adds in row order into one accumulator, so the sums are the
    # same, bit for bit, as one ``np.bincount`` over all samples.
    for c0 in range(0, table.fragment.size, chunk_samples):
        sample_group = frag_group[table.fragment[c0 : c0 + chunk_samples]]
        local = np.flatnonzero(sample_group >= 0)
        g = sample_group[local]
        rows = local + c0
        key = offset[g] + table.frame[rows] - start[g]
        angle = 2 * np.pi * table.s_wrapped[rows] / period
        np.add.at(cos_sum, key, np.cos(angle))
        np.add.at(sin_sum, key, np.sin(angle))
        np.add.at(d_sum, key, table.d[rows])
        np.add.at(count, key, 1)
        np.add.at(n_samples, g, 1)
    s_wrapped = np.mod(np.arctan2(sin_sum, cos_sum), 2 * np.pi) * period / (2 * np.pi)
    s_wrapped[count == 0] = np.nan
    d = d_sum / np.maximum(count, 1)
    empty = count == 0
    if empty.any():  # fill frames with no marker by the previous one
        idx = np.where(empty, 0, np.arange(n))
        np.maximum.accumulate(idx, out=idx)
        s_wrapped = s_wrapped[idx]
        d = d[idx]
    s = unwrap_segments(s_wrapped, offset[:-1], table.period) if n else s_wrapped
    return GroupTracks(start, stop, offset, s, d, count, n_samples, table.period)


@dataclass(frozen=True)
class FlowField:
    """Mean velocity of the crowd along the lane, on a grid of time and position.

    Parameters
    ----------
    velocity
        ``(n_time_bins, n_s_bins)`` metres per second.
    time_bin_s
        Duration of a time bin.
    s_bin_m
        Length of a lane bin.
    period
        Lane length.
    """

    velocity: FloatArray
    time_bin_s: float
    s_bin_m: float
    period: float

    def at(self, t: FloatArray, s: FloatArray) -> FloatArray:
        """Velocity at times ``t`` (s) and positions ``s`` (nearest bin)."""
        ti = np.clip((np.asarray(t) / self.time_bin_s).astype(np.int64), 0, len(self.velocity) - 1)
        si = np.mod(np.floor(np.asarray(s) / self.s_bin_m), self.velocity.shape[1]).astype(
            np.int64
        )
        return self.velocity[ti, si]

    def at_one(self, t: float, s: float) -> float:
        """Velocity at one time ``t`` and position ``s`` (same bins as :meth:`at`)."""
        n_t, n_s = self.velocity.shape
        ti = min(max(int(t / self.time_bin_s), 0), n_t - 1)
        si = math.floor(s / self.s_bin_m) % n_s
        return float(self.velocity[ti, si])

    def advect_one(self, s0: float, t0: float, t1: float) -> float:
        """Follow the flow from ``(t0, s0)`` to ``t1``: :meth:`advect` for one point."""
        s, t = float(s0), float(t0)
        dt = self.time_bin_s / 2
        for _ in range(100000):
            left = t1 - t
            if not abs(left) > 1e-9:
                break
            step = min(max(left, -dt), dt)
            s = s + self.at_one(t + step / 2, s) * step
            t = t + step
        return s

    def advect(self, s0: FloatArray, t0: FloatArray, t1: FloatArray) -> FloatArray:
        """Follow the flow from ``(t0, s0)`` to time ``t1`` (either direction)."""
        s = np.array(s0, dtype=np.float64, copy=True)
        t = np.array(t0, dtype=np.float64, copy=True)
        t1 = np.asarray(t1, dtype=np.float64)
        dt = self.time_bin_s / 2
        for _ in range(100000):
            left = t1 - t
            active = np.abs(left) > 1e-9
            if not active.any():
                break
            step = np.clip(left, -dt, dt)
            v = self.at(t + step / 2, s)
            s = s + np.where(active, v * step, 0.0)
            t = t + np.where(active, step, 0.0)
        return s


def flow_path(
    flow: FlowField, s0: float, t0: float, frames: IntArray, frame_rate: float
) -> FloatArray:
    """Positions at ``frames`` of a point following the flow from ``(t0, s0)``.

    ``frames`` must all lie on one side of ``t0``; the path is integrated once on the
    flow's time step and interpolated.
    """
    if frames.size == 0:
        return np.zeros(0)
    t_frames = frames / frame_rate
    t_far = float(t_frames.max() if t_frames.max() > t0 else t_frames.min())
    dt = flow.time_bin_s / 2
    n = max(1, int(np.ceil(abs(t_far - t0) / dt)))
    times = t0 + np.sign(t_far - t0) * dt * np.arange(n + 1)
    times[-1] = t_far
    path = [float(s0)]
    t_list = times.tolist()
    s_k = path[0]
    for k in range(n):
        step = t_list[k + 1] - t_list[k]
        s_k = s_k + step * flow.at_one(t_list[k] + step / 2, s_k)
        path.append(s_k)
    s = np.array(path)
    if times[-1] < times[0]:
        times, s = times[::-1], s[::-1]
    return np.interp(t_frames, times, s)


def build_flow_field(
    table: SampleTable,
    rows: IntArray,
    frame_rate: float,
    n_frames: int,
    *,
    time_bin_s: float = 0.25,
    s_bin_m: float = 0.5,
    chunk_rows: int = 1 << 18,
) -> FlowField:
    """Estimate the crowd's velocity field from the samples ``rows`` of moving markers."""
    period = table.period
    n_s = max(1, int(period // s_bin_m))
    s_bin = period / n_s
    n_t = max(1, int(np.ceil(n_frames / frame_rate / time_bin_s)))
    rows = np.asarray(rows, dtype=np.int64)
    total_flat = np.zeros(n_t * n_s)
    count_int = np.zeros(n_t * n_s, dtype=np.int64)
    # Rows in chunks: the per-sample temporaries stay small whatever the trial's length.
    # ``np.add.at`` adds in row order into one accumulator, so the sums are the same,
    # bit for bit, as one ``np.bincount`` over all rows.
    for c0 in range(0, rows.size, chunk_rows):
        part = rows[c0 : c0 + chunk_rows]
        part = part[part + 1 < table.frame.size]
        nxt = part + 1
        same = (table.fragment[nxt] == table.fragment[part]) & (
            table.frame[nxt] == table.frame[part] + 1
        )
        part, nxt = part[same], nxt[same]
        v = (table.s[nxt] - table.s[part]) * frame_rate
        ti = np.clip((table.frame[part] / frame_rate / time_bin_s).astype(np.int64), 0, n_t - 1)
        si = np.mod(np.floor(table.s_wrapped[part] / s_bin), n_s).astype(np.int64)
        key = ti * n_s + si
        np.add.at(total_flat, key, v)
        np.add.at(count_int, key, 1)
    total = total_flat.reshape(n_t, n_s)
    count = count_int.reshape(n_t, n_s).astype(np.float64)
    # Smooth along the lane (circular) and over time, then divide.
    kernel = (np.roll(total, 1, 1) + 2 * total + np.roll(total, -1, 1)) / 4
    kcount = (np.roll(count, 1, 1) + 2 * count + np.roll(count, -1, 1)) / 4
    kernel[1:-1] = (kernel[:-2] + 2 * kernel[1:-1] + kernel[2:]) / 4
    kcount[1:-1] = (kcount[:-2] + 2 * kcount[1:-1] + kcount[2:]) / 4
    known = kcount > 0.5
    velocity = np.where(known, kernel / np.maximum(kcount, 1e-9), 0.0)
    # Where nobody is seen (several walkers in a row hidden), the velocity between the
    # nearest places seen ahead and behind at that time: in stop-and-go the crowd's
    # mean speed says little about one stretch of the lane.
    centres = (np.arange(n_s) + 0.5) * s_bin
    for ti in np.flatnonzero(known.any(axis=1) & ~known.all(axis=1)).tolist():
        row = known[ti]
        velocity[ti, ~row] = np.interp(
            centres[~row], centres[row], velocity[ti, row], period=period
        )
    return FlowField(velocity, time_bin_s, s_bin, period)


def alive_table(tracks: GroupTracks, keep: IntArray, n_frames: int) -> IntArray:
    """``(n_frames, m)`` indices of the tracks ``keep`` seen on each frame (-1 padding)."""
    lengths = tracks.stop[keep] - tracks.start[keep]
    g = np.repeat(keep, lengths)
    first = np.repeat(tracks.start[keep] - np.concatenate(([0], np.cumsum(lengths)[:-1])), lengths)
    frame = first + np.arange(g.size)
    order = np.argsort(frame, kind="stable")
    frame, g = frame[order], g[order]
    bounds = np.searchsorted(frame, np.arange(n_frames + 1))
    rank = np.arange(frame.size) - bounds[frame]
    m = int(rank.max()) + 1 if rank.size else 1
    table = np.full((n_frames, m), -1, dtype=np.int64)
    table[frame, rank] = g
    return table


def order_crossings(
    tracks: GroupTracks,
    alive: IntArray,
    frame_a: IntArray,
    s_a: FloatArray,
    frame_b: IntArray,
    s_b: FloatArray,
    exclude_a: IntArray,
    exclude_b: IntArray,
    *,
    reach_m: float = 1.0,
) -> IntArray:
    """Count tracks whose order along the lane relative to a link flips across it.

    A link joins the end of track ``exclude_a`` (at ``frame_a``, position ``s_a``) to
    the start of ``exclude_b`` (``frame_b``, ``s_b``); a track seen near both ends on
    one side at the first and on the other at the second was passed.
    """
    if frame_a.size == 0:
        return np.zeros(0, dtype=np.int64)
    period = tracks.period
    ids = alive[frame_a]  # (k, m)
    fb = frame_b[:, None]
    safe = np.maximum(ids, 0)
    valid = (
        (ids >= 0)
        & (ids != exclude_a[:, None])
        & (ids != exclude_b[:, None])
        & (tracks.start[safe] <= fb)
        & (tracks.stop[safe] > fb)
    )
    fa = frame_a[:, None]
    pos_a = tracks.s[tracks.offset[safe] + np.clip(fa - tracks.start[safe], 0, None)]
    pos_b = tracks.s[tracks.offset[safe] + np.clip(fb - tracks.start[safe], 0, None) * valid]
    rel_a = circular_difference(pos_a, s_a[:, None], period)
    rel_b = circular_difference(pos_b, s_b[:, None], period)
    near = valid & (np.abs(rel_a) < reach_m) & (np.abs(rel_b) < reach_m)
    flip = near & (np.sign(rel_a) != np.sign(rel_b))
    return flip.sum(axis=1).astype(np.int64)
