"""Figures of the raw fragments and of the marker naming (the paper's Fig. 2 and 3)."""

from __future__ import annotations

import numpy as np
from matplotlib import colormaps
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure

from crowdmocap.data import STATUS_GHOST, STATUS_LABELED, STATUS_UNASSIGNED, Capture, Labeling
from crowdmocap.geometry.lane import CircleLane, Lane
from crowdmocap.plotting.style import (
    MARKER_COLOURS,
    lane_axis,
    new_figure,
    padded_limits,
    raster_scatter,
    subsample,
)

__all__ = ["plot_fragments", "plot_marker_naming"]


def plot_fragments(
    raw: Capture,
    labeling: Labeling,
    lane: Lane,
    *,
    ghost_min_duration_s: float | None = None,
    max_points: int = 300_000,
) -> Figure:
    """Raw fragments along the lane over time, and information by fragment duration.

    Parameters
    ----------
    raw
        The input capture with its samples in the lane frame (fragments as read).
    labeling
        The labeling (its fragments, possibly split, give the status of each sample).
    lane
        The lane.
    ghost_min_duration_s
        Duration under which fragments are ghosts by the paper's rule, drawn as a line.
    max_points
        At most this many evenly spaced samples are drawn (rasterised at the axes'
        resolution, so a few hundred thousand fill the panel).

    Returns
    -------
    Figure
        Top: ``theta(t)`` (or ``s(t)``) of every fragment, one colour per fragment.
        Bottom: share of all samples held by fragments of each duration (log bins),
        stacked by the labeling's status.
    """
    figure = new_figure(11, 7.5)
    top, bottom = figure.subplots(
        2,
        1,
        height_ratios=(1.6, 1),
        gridspec_kw={"left": 0.07, "right": 0.98, "top": 0.95, "bottom": 0.08, "hspace": 0.38},
    )
    scale, label = lane_axis(lane)
    rate = raw.frame_rate
    pick = subsample(raw.n_samples, max_points)
    if pick.size:
        s, _ = lane.to_lane(raw.samples[pick, :2])
        fragment = raw.sample_fragment()[pick]
        colours = colormaps["tab20"](np.arange(20))[fragment % 20]
        raster_scatter(
            top,
            raw.sample_frame()[pick] / rate,
            s * scale,
            colours,
            xlim=(0.0, raw.duration_s),
            ylim=(0.0, lane.length * scale),
        )
    top.set_xlim(0, raw.duration_s)
    top.set_ylim(0, lane.length * scale)
    top.set_xlabel("time (s)")
    top.set_ylabel(label)
    if pick.size == raw.n_samples:
        shown = f"all {raw.n_samples:,} samples" if raw.n_samples else "no sample"
    else:
        shown = f"{pick.size:,} of {raw.n_samples:,} samples shown"
    top.set_title(f"Raw fragments: {raw.n_fragments:,} fragments, one colour each ({shown})")

    cap = labeling.capture
    durations = cap.fragment_length / cap.frame_rate
    if durations.size:
        low = 1.0 / cap.frame_rate
        high = max(float(durations.max()), 2 * low)
        edges = np.geomspace(low * 0.999, high * 1.001, 31)
        total = float(cap.n_samples)
        stacked = []
        for status, name, colour in (
            (STATUS_LABELED, "labeled", "#1c7ed6"),
            (STATUS_UNASSIGNED, "unassigned", "#adb5bd"),
            (STATUS_GHOST, "ghost", "#e03131"),
        ):
            keep = labeling.status == status
            share, _ = np.histogram(
                durations[keep], bins=edges, weights=100 * cap.fragment_length[keep] / total
            )
            stacked.append((share, name, colour))
        base = np.zeros(edges.size - 1)
        for share, name, colour in stacked:
            bottom.bar(
                edges[:-1],
                share,
                width=np.diff(edges),
                bottom=base,
                align="edge",
                color=colour,
                edgecolor="white",
                linewidth=0.4,
                label=f"{name} ({share.sum():.1f} % of samples)",
            )
            base = base + share
        bottom.set_xscale("log")
        if ghost_min_duration_s:
            bottom.axvline(ghost_min_duration_s, color="black", linestyle="--", linewidth=1)
            bottom.text(
                ghost_min_duration_s,
                base.max() * 0.95 if base.max() > 0 else 1,
                f" {ghost_min_duration_s:g} s ghost rule",
                fontsize=8,
                va="top",
            )
        bottom.legend(loc="upper left", fontsize=8, frameon=False)
    bottom.set_xlabel("fragment duration (s, log scale)")
    bottom.set_ylabel("share of all samples (%)")
    bottom.set_title("Distribution of information by fragment duration")
    return figure


def plot_marker_naming(
    labeling: Labeling,
    lane: Lane,
    participant_d: np.ndarray,
    *,
    direction: int,
    max_points: int = 300_000,
) -> Figure:
    """Across-lane position and height of the markers before and after naming.

    Parameters
    ----------
    labeling
        The labeling over the aligned capture.
    lane
        The lane.
    participant_d
        ``(n_frames, n_participants)`` across-lane coordinate ``d`` of each
        participant's trajectory (m), to show each marker's offset from its walker.
    direction
        Walking direction (+1 counter-clockwise), to tell left from right.
    max_points
        At most this many samples are drawn in each panel (rasterised).

    Returns
    -------
    Figure
        Top row (grey shades: sample density): ``r`` (or ``d``) and ``z`` over time, and ``z``
        against ``r``. Bottom row (labeled samples coloured by marker): the same, the
        last panel against the offset to the walker's left.
    """
    cap = labeling.capture
    figure = new_figure(13, 7.5)
    axes = figure.subplots(
        2,
        3,
        width_ratios=(1.4, 1.4, 1),
        gridspec_kw={
            "left": 0.06,
            "right": 0.99,
            "top": 0.95,
            "bottom": 0.08,
            "hspace": 0.38,
            "wspace": 0.25,
        },
    )
    is_circle = isinstance(lane, CircleLane)
    across = "r (m)" if is_circle else "d across the lane (m)"
    shift = lane.radius if isinstance(lane, CircleLane) else 0.0
    rate = cap.frame_rate
    pick = subsample(cap.n_samples, max_points)
    frames = cap.sample_frame()
    fragment = cap.sample_fragment()
    duration = (0.0, cap.duration_s)
    _, d_all = lane.to_lane(cap.samples[:, :2])
    r_lim = padded_limits(d_all + shift)
    z_lim = padded_limits(cap.samples[:, 2])
    if pick.size:
        t = frames[pick] / rate
        r = d_all[pick] + shift
        z = cap.samples[pick, 2]
        raster_scatter(axes[0, 0], t, r, None, xlim=duration, ylim=r_lim)
        raster_scatter(axes[0, 1], t, z, None, xlim=duration, ylim=z_lim)
        raster_scatter(axes[0, 2], r, z, None, xlim=r_lim, ylim=z_lim)
    labeled = np.flatnonzero(labeling.status[fragment] == STATUS_LABELED)
    chosen = labeled[subsample(labeled.size, max_points)]
    if chosen.size:
        d = d_all[chosen]
        who = labeling.participant[fragment[chosen]]
        which = labeling.marker[fragment[chosen]]
        t = frames[chosen] / rate
        z = cap.samples[chosen, 2]
        own = (
            participant_d[frames[chosen], who] if participant_d.size else np.full(d.shape, np.nan)
        )
        left = -direction * (d - own)
        colours = np.array([to_rgba(c) for c in MARKER_COLOURS])[which % len(MARKER_COLOURS)]
        raster_scatter(axes[1, 0], t, d + shift, colours, xlim=duration, ylim=r_lim)
        raster_scatter(axes[1, 1], t, z, colours, xlim=duration, ylim=z_lim)
        raster_scatter(axes[1, 2], left, z, colours, xlim=padded_limits(left), ylim=z_lim)
        for k, name in enumerate(labeling.markers):
            axes[1, 2].scatter([], [], s=20, c=MARKER_COLOURS[k % len(MARKER_COLOURS)], label=name)
        axes[1, 2].legend(loc="lower right", fontsize=8, markerscale=1.5)
    for row, title in ((0, "before naming (all samples)"), (1, "after naming (labeled)")):
        axes[row, 0].set_ylabel(across)
        axes[row, 1].set_ylabel("z (m)")
        axes[row, 0].set_title(f"{across.split(' ')[0]} over time, {title}", fontsize=10)
        axes[row, 1].set_title(f"height over time, {title}", fontsize=10)
        for col in (0, 1):
            axes[row, col].set_xlabel("time (s)")
            axes[row, col].set_xlim(0, cap.duration_s)
        axes[row, 2].set_ylabel("z (m)")
    axes[0, 2].set_xlabel(across)
    axes[0, 2].set_title("height against across-lane position", fontsize=10)
    axes[1, 2].set_xlabel("offset to the walker's left (m)")
    axes[1, 2].set_title("height against offset from the walker", fontsize=10)
    return figure
