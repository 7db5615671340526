"""Figures of the reconstruction: skeletons, trajectories, sources, fundamental diagram.

The paper's Fig. 4 (left) and Fig. 5, a map of how each frame was estimated, and the
speed-headway relation of single-file walking.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.patches import Patch
from numpy.typing import NDArray

from crowdmocap.data import SOURCE_MARKERS, SOURCES, Trajectories
from crowdmocap.geometry.lane import Lane
from crowdmocap.plotting.style import (
    MARKER_COLOURS,
    SOURCE_COLOURS,
    lane_axis,
    new_figure,
    padded_limits,
    participant_colours,
    raster_scatter,
    subsample,
)

__all__ = [
    "plot_fundamental_diagram",
    "plot_skeletons",
    "plot_sources",
    "plot_trajectories",
]


def plot_skeletons(
    offsets: NDArray[np.float64], participants: tuple[str, ...], markers: tuple[str, ...]
) -> Figure:
    """Every participant's marker layout in its walking frame (the paper's Fig. 4, left).

    Parameters
    ----------
    offsets
        ``(n_participants, n_markers, 3)`` marker offsets (forward, left, up) from the
        mean of the markers, NaN for a participant never seen with all its markers.
    participants, markers
        Names.

    Returns
    -------
    Figure
        Top view and back view; thin lines join each participant's shoulder markers
        (L, N, R), the median over participants is drawn in black.
    """
    figure = new_figure(11, 4.8)
    top, back = figure.subplots(
        1, 2, gridspec_kw={"left": 0.07, "right": 0.98, "top": 0.86, "bottom": 0.12, "wspace": 0.2}
    )
    known = np.isfinite(offsets).all(axis=(1, 2))
    shoulder = [k for k, name in enumerate(markers) if k != 0]  # L, R, N by role order
    line_order = [shoulder[0], shoulder[2], shoulder[1]] if len(shoulder) == 3 else shoulder
    for ax, (i, j) in ((top, (0, 1)), (back, (1, 2))):
        for p in np.flatnonzero(known):
            ax.plot(
                offsets[p, line_order, i],
                offsets[p, line_order, j],
                color="#ced4da",
                linewidth=0.8,
                zorder=1,
            )
        for k, name in enumerate(markers):
            ax.scatter(
                offsets[known, k, i],
                offsets[known, k, j],
                s=14,
                c=MARKER_COLOURS[k % len(MARKER_COLOURS)],
                label=name,
                zorder=2,
            )
        if known.any():
            median = np.median(offsets[known], axis=0)
            ax.plot(median[line_order, i], median[line_order, j], color="black", linewidth=2)
            ax.scatter(median[:, i], median[:, j], s=40, c="black", marker="x", zorder=3)
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, linewidth=0.3)
    top.set_xlabel("forward (m)")
    top.set_ylabel("left (m)")
    top.set_title("top view (walking to the right)", fontsize=10)
    back.set_xlabel("left (m)")
    back.set_ylabel("up (m)")
    back.set_title("seen from behind", fontsize=10)
    top.legend(loc="upper right", fontsize=8)
    missing = [participants[p] for p in np.flatnonzero(~known)]
    note = f"; never seen with all markers: {', '.join(missing)}" if missing else ""
    figure.suptitle(
        f"Skeletons of {int(known.sum())} participants (median over frames with all "
        f"markers, black: median participant){note}",
        fontsize=10,
    )
    return figure


def _break_wraps(values: NDArray[np.float64], period: float) -> NDArray[np.float64]:
    """Insert NaN where a wrapped coordinate jumps by more than half a period."""
    out = np.array(values, dtype=np.float64)
    jump = np.abs(np.diff(out, axis=0)) > period / 2
    out[1:][jump] = np.nan
    return out


def plot_trajectories(
    trajectories: Trajectories, lane: Lane, *, max_points: int = 100_000
) -> Figure:
    """Reconstructed ``theta(t)`` (or ``s(t)``) per participant and a top view (Fig. 5).

    Parameters
    ----------
    trajectories
        Positions in the lane frame.
    lane
        The lane.
    max_points
        At most about this many points are drawn in each panel.

    Returns
    -------
    Figure
        Left: the lane coordinate over time, one colour per participant, darker where
        markers were measured and lighter where the position was estimated. Right:
        the trajectories seen from above, with the lane's centre line dashed.
    """
    figure = new_figure(13, 6)
    left, right = figure.subplots(
        1,
        2,
        width_ratios=(1.7, 1),
        gridspec_kw={"left": 0.06, "right": 0.99, "top": 0.94, "bottom": 0.09, "wspace": 0.15},
    )
    n_frames, n_people = trajectories.n_frames, trajectories.n_participants
    step = max(1, int(np.ceil(n_frames * max(n_people, 1) / max_points)))
    frames = np.arange(0, n_frames, step)
    t = frames / trajectories.frame_rate
    xy = trajectories.positions[frames, :, :2]
    s, _ = lane.to_lane(xy)
    scale, label = lane_axis(lane)
    coordinate = _break_wraps(s * scale, lane.length * scale)
    measured = trajectories.source[frames] == SOURCE_MARKERS
    colours = participant_colours(n_people)
    for p in range(n_people):
        colour = colours[p]
        left.plot(t, coordinate[:, p], color=colour, alpha=0.3, linewidth=1.2)
        left.plot(
            t, np.where(measured[:, p], coordinate[:, p], np.nan), color=colour, linewidth=1.2
        )
        right.plot(xy[:, p, 0], xy[:, p, 1], color=colour, linewidth=0.6, alpha=0.8)
        first = np.flatnonzero(np.isfinite(coordinate[:, p]))
        if first.size:
            left.text(
                t[first[0]],
                coordinate[first[0], p],
                f" {trajectories.participants[p]}",
                fontsize=7,
                color=colour,
                va="center",
                ha="right",
            )
    centre = lane.from_lane(np.linspace(0, lane.length, 361), np.zeros(361))
    right.plot(centre[:, 0], centre[:, 1], color="black", linestyle="--", linewidth=0.8)
    left.set_xlabel("time (s)")
    left.set_ylabel(label)
    left.set_ylim(0, lane.length * scale)
    left.set_xlim(-0.04 * max(t[-1] if t.size else 1.0, 1.0), t[-1] if t.size else 1.0)
    left.set_title(
        f"Reconstructed trajectories of {n_people} participants "
        "(light: estimated without markers)",
        fontsize=10,
    )
    right.set_aspect("equal", adjustable="datalim")
    right.set_xlabel("x (m)")
    right.set_ylabel("y (m)")
    right.set_title("top view (lane frame; dashed: lane centre line)", fontsize=10)
    return figure


def plot_sources(trajectories: Trajectories, *, max_columns: int = 2000) -> Figure:
    """How every participant's position was obtained at every frame.

    Parameters
    ----------
    trajectories
        The trajectories (their ``source`` codes).
    max_columns
        At most this many time columns are drawn (the most-estimated source of each
        block of frames wins, so short fills stay visible).

    Returns
    -------
    Figure
        One row per participant, time along the x axis, coloured by source.
    """
    n_frames, n_people = trajectories.n_frames, trajectories.n_participants
    height = max(2.4, 1.3 + 0.16 * n_people)
    figure = new_figure(11, height)
    ax = figure.subplots(
        gridspec_kw={
            "left": 0.08,
            "right": 0.99,
            "top": 1 - 0.35 / height,
            "bottom": 0.85 / height,
        }
    )
    block = max(1, int(np.ceil(n_frames / max_columns)))
    n_blocks = int(np.ceil(n_frames / block)) if n_frames else 0
    padded = np.full((n_blocks * block, n_people), SOURCE_MARKERS, dtype=np.int8)
    padded[:n_frames] = trajectories.source
    shown = padded.reshape(n_blocks, block, n_people).max(axis=1).T if n_blocks else padded.T
    cmap = ListedColormap(list(SOURCE_COLOURS))
    duration = n_frames / trajectories.frame_rate
    ax.imshow(
        shown,
        aspect="auto",
        interpolation="nearest",
        cmap=cmap,
        vmin=-0.5,
        vmax=len(SOURCES) - 0.5,
        extent=(0, duration, n_people - 0.5, -0.5),
    )
    ax.set_yticks(np.arange(n_people), labels=trajectories.participants, fontsize=7)
    ax.set_xlabel("time (s)")
    handles = []
    for code, name in enumerate(SOURCES):
        share = float((trajectories.source == code).mean()) * 100 if n_frames else 0.0
        handles.append(Patch(color=SOURCE_COLOURS[code], label=f"{name} ({share:.1f} %)"))
    figure.legend(
        handles=handles,
        loc="lower center",
        bbox_to_anchor=(0.5, 0.0),
        ncol=len(SOURCES),
        fontsize=8,
        frameon=False,
    )
    ax.set_title("How each position was obtained (share of all participant-frames)", fontsize=10)
    return figure


def _binned_median(
    x: NDArray[np.float64], y: NDArray[np.float64], n_bins: int = 20
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Median of ``y`` in quantile bins of ``x`` (bins with under 20 points dropped)."""
    if x.size < 40:
        return np.zeros(0), np.zeros(0)
    edges = np.unique(np.quantile(x, np.linspace(0, 1, n_bins + 1)))
    which = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, edges.size - 2)
    centres, medians = [], []
    for b in range(edges.size - 1):
        inside = which == b
        if inside.sum() >= 20:
            centres.append(float(np.median(x[inside])))
            medians.append(float(np.median(y[inside])))
    return np.asarray(centres), np.asarray(medians)


def plot_fundamental_diagram(
    measures: dict[str, NDArray[Any]],
    *,
    keep: NDArray[np.bool_] | None = None,
    max_points: int = 2_000_000,
) -> Figure:
    """Speed against headway and against local density (single-file fundamental diagram).

    Parameters
    ----------
    measures
        The output of :func:`crowdmocap.analysis.single_file_measures`.
    keep
        ``(n_frames, n_participants)`` participant-frames to draw (e.g. those measured
        by markers, so that filled gaps do not shape the diagram); all when None.
    max_points
        At most this many participant-frames are drawn per panel (grey shades: how
        many fall on each pixel).

    Returns
    -------
    Figure
        Left: speed against spatial headway; right: speed against local density; the
        black line is the median speed in bins of the x quantity.
    """
    figure = new_figure(11, 4.8)
    axes = figure.subplots(
        1, 2, gridspec_kw={"left": 0.07, "right": 0.98, "top": 0.92, "bottom": 0.12, "wspace": 0.2}
    )
    speed = measures["speed_m_s"].ravel()
    if keep is not None:
        speed = np.where(np.asarray(keep, dtype=bool).ravel(), speed, np.nan)
    for ax, key, label in (
        (axes[0], "headway_m", "spatial headway (m)"),
        (axes[1], "density_1_m", "local density (1/m)"),
    ):
        x = measures[key].ravel()
        ok = np.flatnonzero(np.isfinite(x) & np.isfinite(speed))
        pick = ok[subsample(ok.size, max_points)]
        high = float(np.quantile(x[ok], 0.995)) if ok.size else 1.0
        xlim = (0.0, high * 1.05 if high > 0 else 1.0)
        low_v, high_v = padded_limits(speed[ok])
        raster_scatter(ax, x[pick], speed[pick], None, xlim=xlim, ylim=(min(low_v, 0.0), high_v))
        centres, medians = _binned_median(x[ok], speed[ok])
        if centres.size:
            ax.plot(centres, medians, color="black", linewidth=2, label="median speed", zorder=3)
            ax.legend(loc="best", fontsize=8)
        ax.set_xlabel(label)
        ax.set_ylabel("speed along the lane (m/s)")
        ax.grid(True, linewidth=0.3)
    axes[0].set_title("speed-headway relation", fontsize=10)
    axes[1].set_title("speed-density relation (fundamental diagram)", fontsize=10)
    return figure
