"""From visible samples to capture points and fragments, as capture software does.

Every reappearance of a marker starts a new fragment. Fragments are given points:

- by default a new point ``*k`` per fragment, numbered in order of appearance;
- with ``reuse_points``, the lowest point index free since at least one frame;
- with ``labeled``, one point ``<participant>:<marker>`` per participant marker
  (ghosts stay unlabeled ``*k`` points after them).

With ``jump_fragments``, when two markers of neighbouring participants come within
``jump_distance_m``, the software may swap them: from that frame on, each point
continues on the other marker. The truth then splits such a fragment where it jumps.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from crowdmocap.data import DEFAULT_MARKERS, STATUS_GHOST, STATUS_LABELED, Capture, find_runs
from crowdmocap.geometry.lane import Alignment
from crowdmocap.simulation.ghosts import Ghosts
from crowdmocap.simulation.options import SceneOptions

__all__ = ["Fragments", "build_fragments", "participant_ids"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


def participant_ids(n: int) -> tuple[str, ...]:
    """Return ``P01``, ``P02``... (``P001``... from 100 participants)."""
    width = 2 if n < 100 else 3
    return tuple(f"P{i + 1:0{width}d}" for i in range(n))


@dataclass(frozen=True)
class Fragments:
    """The capture and its truth.

    Parameters
    ----------
    capture
        The capture as software writes it (input frame, metres).
    truth_capture
        Same samples with fragments split where a point jumps between markers.
    participant, marker, status
        ``(truth_capture.n_fragments,)`` truth of each truth fragment.
    n_jumps
        Number of jumps made.
    """

    capture: Capture
    truth_capture: Capture
    participant: IntArray
    marker: IntArray
    status: NDArray[np.int8]
    n_jumps: int


def _jump_assignment(
    true_markers: FloatArray,
    visible: NDArray[np.bool_],
    options: SceneOptions,
    rng: np.random.Generator,
) -> tuple[IntArray, int]:
    """``(n_frames, n_tracks)`` track held by each carrier point, and the number of jumps."""
    n_frames, n = true_markers.shape[:2]
    n_tracks = 4 * n
    assignment = np.tile(np.arange(n_tracks, dtype=np.int64), (n_frames, 1))
    if not options.jump_fragments or options.labeled or n < 2 or n_frames < 2:
        return assignment, 0
    if options.overtaking:  # anyone may pass anyone: every pair of participants
        first, second = np.triu_indices(n, k=1)
    else:  # single file: each participant and the one ahead
        first = np.arange(n) if n > 2 else np.array([0])
        second = (first + 1) % n
    pa = (first[:, None, None] * 4 + np.arange(4)[None, :, None]).repeat(4, axis=2).ravel()
    pb = (second[:, None, None] * 4 + np.arange(4)[None, None, :]).repeat(4, axis=1).ravel()
    flat = true_markers.reshape(n_frames, n_tracks, 3)
    vis = visible.reshape(n_frames, n_tracks)
    event_frames, event_pairs = [], []
    chunk = max(2, 2_000_000 // max(pa.size, 1))
    previous = np.zeros(pa.size, dtype=bool)  # close at the frame before the chunk
    for f0 in range(0, n_frames, chunk):
        f1 = min(n_frames, f0 + chunk)
        both = vis[f0:f1, pa] & vis[f0:f1, pb]
        close = both & (
            np.linalg.norm(flat[f0:f1, pa] - flat[f0:f1, pb], axis=-1) < options.jump_distance_m
        )
        before = np.vstack((previous[None], close[:-1]))
        both_before = np.vstack(
            (
                (vis[f0 - 1, pa] & vis[f0 - 1, pb])[None]
                if f0
                else np.zeros((1, pa.size), dtype=bool),
                both[:-1],
            )
        )
        rising = close & ~before & both_before
        frames, pair = np.nonzero(rising)
        event_frames.append(frames + f0)
        event_pairs.append(pair)
        previous = close[-1]
    frames = np.concatenate(event_frames)
    pair = np.concatenate(event_pairs)
    order = np.argsort(frames, kind="stable")
    frames, pair = frames[order], pair[order]
    accept = rng.random(frames.size) < options.jump_probability
    frames, pair = frames[accept], pair[accept]
    n_jumps = 0
    for t, k in zip(frames.tolist(), pair.tolist(), strict=True):
        row = assignment[t]
        ca = int(np.flatnonzero(row == pa[k])[0])
        cb = int(np.flatnonzero(row == pb[k])[0])
        assignment[t:, [ca, cb]] = assignment[t:, [cb, ca]]
        n_jumps += 1
    return assignment, n_jumps


def _points(
    run_start: IntArray,
    run_stop: IntArray,
    run_carrier: IntArray,
    run_track: IntArray,
    n_marker_tracks: int,
    options: SceneOptions,
    rng: np.random.Generator,
) -> tuple[IntArray, int]:
    """Point index of each run and the number of points.

    Runs are numbered by first frame; runs starting on the same frame in random order
    (so that point numbers tell nothing about participants).
    """
    n_runs = run_start.size
    order = np.lexsort((rng.permutation(n_runs), run_start))
    point = np.empty(n_runs, dtype=np.int64)
    if options.labeled:
        ghost = run_track < 0
        point[~ghost] = run_track[~ghost]
        ghost_runs = order[ghost[order]]
        point[ghost_runs] = n_marker_tracks + np.arange(ghost_runs.size)
        return point, n_marker_tracks + int(ghost_runs.size)
    if not options.reuse_points:
        point[order] = np.arange(n_runs)
        return point, n_runs
    free: list[int] = []
    busy: list[tuple[int, int]] = []  # (stop, point)
    n_points = 0
    for i in order.tolist():
        while busy and busy[0][0] < run_start[i]:
            heapq.heappush(free, heapq.heappop(busy)[1])
        if free:
            p = heapq.heappop(free)
        else:
            p = n_points
            n_points += 1
        point[i] = p
        heapq.heappush(busy, (int(run_stop[i]), p))
    return point, n_points


def build_fragments(
    noisy_markers: FloatArray,
    true_markers: FloatArray,
    visible: NDArray[np.bool_],
    ghosts: Ghosts,
    ghost_samples: FloatArray,
    alignment: Alignment,
    options: SceneOptions,
    *,
    participants: tuple[str, ...],
    rng: np.random.Generator,
) -> Fragments:
    """Cut the visible samples into fragments and give them points.

    Parameters
    ----------
    noisy_markers
        ``(n_frames, n, 4, 3)`` measured markers in the lane frame.
    true_markers
        ``(n_frames, n, 4, 3)`` noise-free markers (for jumps).
    visible
        ``(n_frames, n, 4)`` True where a marker is reconstructed.
    ghosts, ghost_samples
        The ghosts and their measured samples (lane frame).
    alignment
        True input-to-lane transform; samples are written in the input frame.
    options
        Scene options (``reuse_points``, ``labeled``, ``jump_fragments``).
    participants
        Participant ids.
    rng
        Source of randomness.
    """
    n_frames, n = visible.shape[:2]
    n_tracks = 4 * n
    flat = noisy_markers.reshape(n_frames, n_tracks, 3)
    vis = visible.reshape(n_frames, n_tracks)
    assignment, n_jumps = _jump_assignment(true_markers, visible, options, rng)
    carrier_vis = np.take_along_axis(vis, assignment, axis=1)
    # Pieces: runs of a carrier split where the track it holds changes.
    p_carrier, p_start, p_stop, p_track = [], [], [], []
    for c in range(n_tracks):
        starts, stops = find_runs(carrier_vis[:, c])
        if not starts.size:
            continue
        if n_jumps:
            change = np.flatnonzero(np.diff(assignment[:, c]) != 0) + 1
            cuts = change[carrier_vis[change, c] & carrier_vis[change - 1, c]]
            starts2 = np.sort(np.concatenate((starts, cuts)))
            stops2 = np.sort(np.concatenate((stops, cuts)))
            starts, stops = starts2, stops2
        p_carrier.append(np.full(starts.size, c))
        p_start.append(starts)
        p_stop.append(stops)
        p_track.append(assignment[starts, c])
    g = ghosts.n_ghosts
    p_carrier.append(n_tracks + np.arange(g))
    p_start.append(ghosts.start)
    p_stop.append(ghosts.start + ghosts.length)
    p_track.append(-1 - np.arange(g))
    carrier = np.concatenate(p_carrier).astype(np.int64)
    start = np.concatenate(p_start).astype(np.int64)
    stop = np.concatenate(p_stop).astype(np.int64)
    track = np.concatenate(p_track).astype(np.int64)
    # Runs: pieces of one carrier that touch.
    order = np.lexsort((start, carrier))
    carrier, start, stop, track = carrier[order], start[order], stop[order], track[order]
    new_run = np.ones(carrier.size, dtype=bool)
    new_run[1:] = (carrier[1:] != carrier[:-1]) | (start[1:] != stop[:-1])
    run_of_piece = np.cumsum(new_run) - 1
    first = np.flatnonzero(new_run)
    last = np.append(first[1:], carrier.size) - 1
    run_point, n_points = _points(
        start[first], stop[last], carrier[first], track[first], n_tracks, options, rng
    )
    piece_point = run_point[run_of_piece]
    # Final order: by point, then time.
    order = np.lexsort((start, piece_point))
    carrier, start, stop, track = carrier[order], start[order], stop[order], track[order]
    piece_point, run_of_piece = piece_point[order], run_of_piece[order]
    lengths = stop - start
    offset = np.concatenate(([0], np.cumsum(lengths))).astype(np.int64)
    piece_of_sample = np.repeat(np.arange(start.size), lengths)
    frames = start[piece_of_sample] + np.arange(offset[-1]) - offset[piece_of_sample]
    samples = np.empty((int(offset[-1]), 3))
    sample_track = track[piece_of_sample]
    is_marker = sample_track >= 0
    samples[is_marker] = flat[frames[is_marker], sample_track[is_marker]]
    ghost_id = -1 - sample_track[~is_marker]
    within = frames[~is_marker] - ghosts.start[ghost_id]
    samples[~is_marker] = ghost_samples[ghosts.offset[ghost_id] + within]
    samples = alignment.invert(samples)
    if options.labeled:
        labels = [f"{p}:{m}" for p in participants for m in DEFAULT_MARKERS]
        labels += [f"*{k}" for k in range(n_points - n_tracks)]
    else:
        labels = [f"*{k}" for k in range(n_points)]
    meta = {"units": "mm", "first_frame": 1, "software": "crowdmocap simulate"}
    truth_capture = Capture(
        frame_rate=options.frame_rate,
        n_frames=n_frames,
        labels=tuple(labels),
        fragment_point=piece_point,
        fragment_start=start,
        fragment_offset=offset,
        samples=samples,
        source="simulated",
        **meta,  # type: ignore[arg-type]
    )
    run_first = np.ones(start.size, dtype=bool)
    run_first[1:] = run_of_piece[1:] != run_of_piece[:-1]
    keep = np.flatnonzero(run_first)
    capture = Capture(
        frame_rate=options.frame_rate,
        n_frames=n_frames,
        labels=tuple(labels),
        fragment_point=piece_point[keep],
        fragment_start=start[keep],
        fragment_offset=np.append(offset[keep], offset[-1]),
        samples=samples,
        source="simulated",
        **meta,  # type: ignore[arg-type]
    )
    marker_piece = track >= 0
    return Fragments(
        capture=capture,
        truth_capture=truth_capture,
        participant=np.where(marker_piece, track // 4, -1),
        marker=np.where(marker_piece, track % 4, -1),
        status=np.where(marker_piece, STATUS_LABELED, STATUS_GHOST).astype(np.int8),
        n_jumps=n_jumps,
    )
