"""Shared helpers of the figures: figure creation, colours, lane axis, subsampling.

Figures are built as :class:`matplotlib.figure.Figure` objects rendered by Agg, never
through pyplot's global state, so that plotting is safe in threads and batch runs.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Final

import numpy as np
from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from numpy.typing import NDArray

from crowdmocap.geometry.lane import CircleLane, Lane

__all__ = [
    "DPI",
    "MARKER_COLOURS",
    "SOURCE_COLOURS",
    "lane_axis",
    "new_figure",
    "padded_limits",
    "participant_colours",
    "raster_scatter",
    "save_figure",
    "subsample",
]

#: Resolution of the PNG figures (dots per inch).
DPI: Final = 100
#: Colours of the H, L, R, N markers (by marker index).
MARKER_COLOURS: Final[tuple[str, ...]] = ("#d62728", "#1f77b4", "#2ca02c", "#ff7f0e")
#: Colours of the trajectory sources, in the order of ``crowdmocap.data.SOURCES``.
SOURCE_COLOURS: Final[tuple[str, ...]] = (
    "#2b8a3e",  # markers
    "#74c0fc",  # fit
    "#fab005",  # interpolated
    "#e8590c",  # neighbours
    "#ae3ec9",  # extrapolated
    "#dee2e6",  # absent
)


def new_figure(width: float, height: float) -> Figure:
    """Return an empty figure of the given size (inches).

    The layout is fixed (``subplots_adjust``) rather than constrained: a constrained
    layout draws every figure twice, and the raster scatters need the axes' final
    size in pixels before drawing.
    """
    return Figure(figsize=(width, height), dpi=DPI)


def raster_scatter(
    ax: Axes,
    x: NDArray[np.float64],
    y: NDArray[np.float64],
    colours: NDArray[np.float64] | None,
    *,
    xlim: tuple[float, float],
    ylim: tuple[float, float],
    dot: int = 2,
) -> int:
    """Draw many points as one image at the axes' resolution (fast for 10^5-10^6 points).

    Every point is drawn (no subsampling): each sets a ``dot`` x ``dot`` pixel square to
    its colour, later points over earlier ones, in a fixed scrambled order so that no
    group hides another systematically. With ``colours`` None the points are shaded
    grey by how many fall on each pixel (logarithmic), a density map.

    Parameters
    ----------
    ax
        Axes whose position is final (fixed layout).
    x, y
        ``(n,)`` data coordinates.
    colours
        ``(n, 3 or 4)`` RGB(A) in ``[0, 1]``, or None for a grey density map.
    xlim, ylim
        Data limits of the axes.
    dot
        Side of a point in pixels.

    Returns
    -------
    int
        Number of points inside the limits.
    """
    figure = ax.get_figure(root=True)
    box = ax.get_position()
    size = figure.get_size_inches() if figure is not None else np.array([6.4, 4.8])
    width = max(round(float(box.width * size[0] * DPI)), 2)
    height = max(round(float(box.height * size[1] * DPI)), 2)
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    (x0, x1), (y0, y1) = xlim, ylim
    if not (x1 > x0 and y1 > y0):
        x1, y1 = x0 + 1.0, y0 + 1.0
    col = np.floor((x - x0) / (x1 - x0) * width)
    row = np.floor((y1 - y) / (y1 - y0) * height)
    inside = np.flatnonzero((col >= 0) & (col < width) & (row >= 0) & (row < height))
    col = col[inside].astype(np.int64)
    row = row[inside].astype(np.int64)
    image = np.zeros((height, width, 4), dtype=np.uint8)
    if colours is None:
        counts = np.bincount(row * width + col, minlength=height * width).reshape(height, width)
        level = np.log1p(counts) / np.log1p(max(int(counts.max()), 1))
        image[..., :3] = 64
        image[..., 3] = np.where(counts > 0, 64 + 191 * level, 0).astype(np.uint8)
    else:
        rgba = np.full((inside.size, 4), 255, dtype=np.uint8)
        chosen = np.asarray(colours, dtype=np.float64)[inside]
        rgba[:, : chosen.shape[1]] = np.rint(255 * np.clip(chosen, 0, 1)).astype(np.uint8)
        order = _scrambled(inside.size)
        flat = image.reshape(-1, 4)
        for dr in range(dot):
            for dc in range(dot):
                pixel = np.minimum(row + dr, height - 1) * width + np.minimum(col + dc, width - 1)
                flat[pixel[order]] = rgba[order]
    ax.imshow(
        image,
        extent=(x0, x1, y0, y1),
        origin="upper",
        aspect="auto",
        interpolation="nearest",
        zorder=2,
    )
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    return int(inside.size)


def _scrambled(n: int) -> NDArray[np.int64]:
    """A fixed permutation of ``range(n)`` that mixes neighbours (``i * step mod n``)."""
    step = 1_000_003
    while n > 1 and math.gcd(step, n) != 1:
        step += 2
    return (np.arange(n, dtype=np.int64) * step) % max(n, 1)


def padded_limits(values: NDArray[np.float64], *, quantile: float = 0.002) -> tuple[float, float]:
    """Limits holding all but the ``quantile`` extremes of the finite values, padded 5 %."""
    finite = np.asarray(values, dtype=np.float64)
    finite = finite[np.isfinite(finite)]
    if finite.size == 0:
        return 0.0, 1.0
    low, high = np.quantile(finite, [quantile, 1 - quantile])
    pad = 0.05 * (high - low) if high > low else 0.5
    return float(low - pad), float(high + pad)


def save_figure(figure: Figure, path: Path) -> None:
    """Write ``figure`` as a PNG (the folder is created when needed)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=DPI, format="png", pil_kwargs={"compress_level": 3})


def participant_colours(n: int) -> NDArray[np.float64]:
    """Return ``(n, 4)`` RGBA colours, distinct for up to 40 participants, cycling after."""
    table = np.vstack((colormaps["tab20"](np.arange(20)), colormaps["tab20b"](np.arange(20))))
    order = np.r_[np.arange(0, 20, 2), np.arange(1, 20, 2), np.arange(20, 40)]
    return np.asarray(table[order][np.arange(n) % 40], dtype=np.float64)


def lane_axis(lane: Lane) -> tuple[float, str]:
    """Return the factor from ``s`` (m) to the plotted coordinate, and its axis label.

    A circle is plotted as the paper does, in ``theta`` (rad); other lanes in ``s`` (m).
    """
    if isinstance(lane, CircleLane):
        return 1.0 / lane.radius, "θ (rad)"
    return 1.0, "s along the lane (m)"


def subsample(n: int, max_points: int) -> NDArray[np.int64]:
    """Return at most ``max_points`` evenly spaced indices into ``range(n)``, in order."""
    if n <= max_points:
        return np.arange(n, dtype=np.int64)
    # The spacing exceeds one, so the rounded indices are strictly increasing.
    return np.linspace(0, n - 1, max(max_points, 1)).astype(np.int64)
