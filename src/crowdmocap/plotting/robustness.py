"""The robustness figure (paper Fig. 6): error against the share of lost samples."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from crowdmocap.evaluation.robustness import RobustnessTable

__all__ = ["plot_robustness"]

#: Line style of each method (the project's default solid, the paper's dashed).
METHOD_STYLES: dict[str, Any] = {"default": "-", "paper": "--"}


def plot_robustness(table: RobustnessTable, path: str | Path | None = None) -> Figure:
    """Plot mean and maximum error against ``a``, one line per ``tau`` and method.

    Parameters
    ----------
    table
        The robustness table.
    path
        Where to save the figure (PNG), when given.

    Returns
    -------
    matplotlib.figure.Figure
        The figure, two panels: (a) mean and (b) maximum error, log scale.
    """
    from matplotlib import colormaps
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    figure = Figure(figsize=(10, 4.2), layout="constrained")
    axes = figure.subplots(1, 2, sharex=True)
    methods = list(dict.fromkeys(table.method.tolist()))
    taus = np.unique(table.tau_s)
    palette = colormaps["viridis"]
    colours = {float(t): palette(0.9 * i / max(taus.size - 1, 1)) for i, t in enumerate(taus)}
    for method in methods:
        a, tau, mean, worst = table.cell_means(method)
        style = METHOD_STYLES.get(method, ":")
        for j, t in enumerate(tau):
            colour = colours.get(float(t), "black")
            axes[0].plot(100 * a, mean[:, j], style, color=colour, marker="o", ms=3)
            axes[1].plot(100 * a, worst[:, j], style, color=colour, marker="o", ms=3)
    for ax, title in zip(axes, ("(a) mean error", "(b) maximum error"), strict=True):
        ax.set_xlabel("share of lost marker samples a (%)")
        ax.set_ylabel("distance to the full-data marker mean (m)")
        ax.set_title(title)
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
    handles = [Line2D([], [], color=colours[float(t)], label=f"τ = {t:g} s") for t in taus] + [
        Line2D([], [], color="black", linestyle=METHOD_STYLES.get(m, ":"), label=m)
        for m in methods
    ]
    axes[1].legend(handles=handles, fontsize=8, handlelength=3)
    n_rep = int(table.replicate.max()) + 1 if len(table) else 0
    figure.suptitle(
        f"Robustness to marker loss (two-state Markov model, {n_rep} replicates per cell; "
        "solid: default, dashed: paper)",
        fontsize=10,
    )
    if path is not None:
        figure.savefig(Path(path), dpi=120)
    return figure
