"""The reconstruction report: ``report.html`` with its figures in ``figures/``.

The page is self-contained (no script, no server, no network): plain HTML with inline
style and PNG figures beside it. It shows, from top to bottom: the warnings in plain
words; the trial at a glance; one row per participant saying how much of it was seen,
how the rest was filled, the decisions taken for it and the error to expect given its
own marker loss (paper section 4.1), flagged when too poor to trust; then the figures
of the paper (Fig. 2 to 5), a map of how each position was obtained and the
single-file fundamental diagram.
"""

from __future__ import annotations

import html
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Final

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray

from crowdmocap.analysis.body_frame import (
    loss_statistics,
    walking_frame_skeletons,
)
from crowdmocap.analysis.single_file import single_file_measures
from crowdmocap.data import SOURCE_MARKERS, SOURCES
from crowdmocap.plotting.expected_error import (
    MAX_TRUSTED_ERROR_M,
    MIN_TRUSTED_SHARE,
    expected_errors,
)
from crowdmocap.plotting.figures_labeling import plot_fragments, plot_marker_naming
from crowdmocap.plotting.figures_trajectories import (
    plot_fundamental_diagram,
    plot_skeletons,
    plot_sources,
    plot_trajectories,
)
from crowdmocap.plotting.style import save_figure

if TYPE_CHECKING:
    from collections.abc import Callable

    from crowdmocap.pipeline import Reconstruction

__all__ = ["FIGURES", "ParticipantQuality", "participant_quality", "write_report"]

#: File name (under ``figures/``) and caption of each figure, in page order.
FIGURES: Final[tuple[tuple[str, str], ...]] = (
    (
        "fragments.png",
        "Raw fragments (paper Fig. 2). Top: position along the lane of every input "
        "fragment over time, one colour per fragment; a marker that reappears becomes a "
        "new fragment. Bottom: share of all samples held by fragments of each duration, "
        "by the labeling's decision: most information should sit in long fragments.",
    ),
    (
        "naming.png",
        "Marker naming (paper Fig. 3). Top, grey: every sample before naming. Bottom: "
        "the labeled samples coloured by marker (H head, L left shoulder, R right "
        "shoulder outer, N right shoulder inner). H should sit highest and L on the "
        "walker's left.",
    ),
    (
        "skeletons.png",
        "Skeletons (paper Fig. 4, left): each participant's median marker offsets from "
        "the mean of its four markers, in its walking frame.",
    ),
    (
        "trajectories.png",
        "Reconstructed trajectories (paper Fig. 5): one colour per participant, lighter "
        "where no marker was measured and the position was estimated.",
    ),
    (
        "sources.png",
        "How each position was obtained, per participant and time: measured markers, "
        "local fit over a short gap, interpolation along the lane, neighbours (paper "
        "eq. 6-8), extrapolation, or absent.",
    ),
    (
        "fundamental_diagram.png",
        "Single-file fundamental diagram from analysis.csv: speed along the lane against "
        "the distance to the participant ahead and against the local (1-D Voronoi) "
        "density, over the frames where the participant's markers were measured; grey "
        "shades count participant-frames.",
    ),
)

#: Short column titles of the sources in the participant table.
_SHORT_SOURCE: Final = {
    "interpolated": "interp.",
    "neighbours": "neighb.",
    "extrapolated": "extrap.",
}

#: Below this median speed (m/s) a participant is said to hardly move.
_STATIC_SPEED_M_S: Final = 0.05

_STYLE: Final = """
body { font-family: system-ui, -apple-system, 'Segoe UI', Roboto, sans-serif; margin: 24px;
       color: #212529; max-width: 1400px; }
h1 { font-size: 1.5em; margin-bottom: 0.2em; } h2 { font-size: 1.2em; margin-top: 1.6em; }
.warnings { background: #fff4e6; border-left: 6px solid #e8590c; padding: 8px 16px; }
.ok { background: #ebfbee; border-left: 6px solid #2b8a3e; padding: 8px 16px; }
table { border-collapse: collapse; font-size: 0.8em; }
table#participants { width: 100%; }
th, td { border: 1px solid #dee2e6; padding: 2px 5px; text-align: right; vertical-align: top; }
th { background: #f1f3f5; } td.name, th.name, td.text { text-align: left; }
th[colspan] { text-align: center; }
tr.poor td { background: #fff5f5; } td.flag { color: #c92a2a; min-width: 10em; font-size: 0.9em; }
td.flag strong { display: block; }
figure { margin: 1.2em 0; } figure img { max-width: 100%; border: 1px solid #e9ecef; }
figcaption { font-size: 0.9em; color: #495057; max-width: 1100px; }
.note { font-size: 0.85em; color: #495057; } details { font-size: 0.9em; }
"""


@dataclass(frozen=True)
class ParticipantQuality:
    """What the report says about one participant.

    Parameters
    ----------
    participant
        Id.
    share_with_markers
        Share of frames with at least one measured marker.
    longest_gap_s
        Longest run of frames without any marker (s).
    frames_by_source
        Frames obtained by each source.
    loss_share
        Share of lost marker samples (the model's ``a``).
    mean_loss_s
        Mean duration of a marker loss (the model's ``tau``).
    expected_mean_error_m, expected_max_error_m
        Read from the robustness table at ``(a, tau)``.
    decisions
        The labeling decisions concerning it (dictionaries of ``Decision.to_dict``).
    reasons
        Why it is too poor to trust (empty when trusted).
    """

    participant: str
    share_with_markers: float
    longest_gap_s: float
    frames_by_source: dict[str, int]
    loss_share: float
    mean_loss_s: float
    expected_mean_error_m: float
    expected_max_error_m: float
    decisions: tuple[dict[str, Any], ...]
    reasons: tuple[str, ...]

    @property
    def trusted(self) -> bool:
        """False when the data are too poor to trust."""
        return not self.reasons


def _float(value: object, default: float) -> float:
    """``value`` as a float; ``default`` for None (a non-finite number in JSON form)."""
    return default if not isinstance(value, int | float) else float(value)


def participant_quality(
    summary: dict[str, Any],
    visible: NDArray[np.bool_],
    frame_rate: float,
    *,
    method: str = "default",
) -> tuple[list[ParticipantQuality], str]:
    """Per-participant quality rows from ``summary.json`` content and marker visibility.

    Parameters
    ----------
    summary
        The output of :func:`crowdmocap.pipeline.summarize`.
    visible
        ``(n_frames, n_participants, n_markers)`` True where a marker is measured, in
        the order of ``summary["participants"]``.
    frame_rate
        Frames per second.
    method
        Method whose robustness rows give the expected error.

    Returns
    -------
    rows
        One :class:`ParticipantQuality` per participant.
    source
        Which robustness table gave the expected errors.
    """
    names = list(summary["participants"])
    share, tau = loss_statistics(visible, frame_rate)
    try:
        mean, worst, source = expected_errors(share, tau, method=method)
    except (OSError, ValueError) as exc:  # no readable table: say so, flag nobody on it
        mean = worst = np.full(share.shape, np.nan)
        source = f"no robustness table ({exc})"
    rows = []
    for index, name in enumerate(names):
        entry = summary["participants"][name]
        seen = _float(entry.get("share_with_markers"), 0.0)
        reasons = []
        if np.isfinite(worst[index]) and worst[index] > MAX_TRUSTED_ERROR_M:
            reasons.append(
                f"expected maximum error {worst[index]:.2f} m exceeds {MAX_TRUSTED_ERROR_M} m"
            )
        if seen < MIN_TRUSTED_SHARE:
            reasons.append(
                f"markers seen on only {100 * seen:.0f} % of frames "
                f"(under {100 * MIN_TRUSTED_SHARE:.0f} %)"
            )
        rows.append(
            ParticipantQuality(
                participant=name,
                share_with_markers=seen,
                longest_gap_s=_float(entry.get("longest_gap_s"), np.nan),
                frames_by_source={k: int(v) for k, v in entry.get("frames_by_source", {}).items()},
                loss_share=float(share[index]),
                mean_loss_s=float(tau[index]),
                expected_mean_error_m=float(mean[index]),
                expected_max_error_m=float(worst[index]),
                decisions=tuple(entry.get("decisions", [])),
                reasons=tuple(reasons),
            )
        )
    return rows, source


def _e(value: object) -> str:
    return html.escape(str(value), quote=True)


def _number(value: float, fmt: str) -> str:
    return format(value, fmt) if np.isfinite(value) else "–"


def _decisions_cell(decisions: tuple[dict[str, Any], ...]) -> str:
    if not decisions:
        return "none"
    counts = Counter(str(d.get("kind", "?")) for d in decisions)
    head = ", ".join(f"{_e(kind)} ×{n}" for kind, n in sorted(counts.items()))
    items = []
    for decision in decisions:
        cost = decision.get("cost")
        runner = decision.get("runner_up")
        numbers = f"cost {cost:.3g}" if isinstance(cost, int | float) else "cost –"
        if isinstance(runner, int | float):
            numbers += f", runner-up {runner:.3g}"
        items.append(
            f"<li>{_e(decision.get('kind', '?'))}: {_e(decision.get('detail', ''))} "
            f"({_e(numbers)})</li>"
        )
    return f"<details><summary>{head}</summary><ul>{''.join(items)}</ul></details>"


def _quality_table(rows: list[ParticipantQuality], n_frames: int) -> str:
    head = (
        "<tr><th class='name' rowspan='2'>participant</th><th rowspan='2'>frames with "
        "markers</th><th rowspan='2'>longest gap (s)</th>"
        f"<th colspan='{len(SOURCES)}'>frames by source</th>"
        "<th rowspan='2'>lost samples a</th><th rowspan='2'>mean loss τ (s)</th>"
        "<th colspan='2'>expected error (m)</th><th class='name' rowspan='2'>decisions</th>"
        "<th class='name' rowspan='2'>trust</th></tr><tr>"
        + "".join(f"<th title='{_e(s)}'>{_e(_SHORT_SOURCE.get(s, s))}</th>" for s in SOURCES)
        + "<th>mean</th><th>max</th></tr>"
    )
    body = []
    for row in rows:
        sources = "".join(f"<td>{row.frames_by_source.get(s, 0):,}</td>" for s in SOURCES)
        trust = (
            "<td class='text'>ok</td>"
            if row.trusted
            else f"<td class='flag text'><strong>too poor to trust</strong>"
            f"{_e('; '.join(row.reasons))}</td>"
        )
        body.append(
            f"<tr class='{'trusted' if row.trusted else 'poor'}'>"
            f"<td class='name'>{_e(row.participant)}</td>"
            f"<td>{100 * row.share_with_markers:.1f} %</td>"
            f"<td>{_number(row.longest_gap_s, '.2f')}</td>{sources}"
            f"<td>{_number(100 * row.loss_share, '.1f')} %</td>"
            f"<td>{_number(row.mean_loss_s, '.2f')}</td>"
            f"<td>{_number(row.expected_mean_error_m, '.3f')}</td>"
            f"<td>{_number(row.expected_max_error_m, '.3f')}</td>"
            f"<td class='text'>{_decisions_cell(row.decisions)}</td>{trust}</tr>"
        )
    return f"<table id='participants'>{head}{''.join(body)}</table>"


def _facts_table(trial: dict[str, Any]) -> str:
    count = trial.get("participant_count") or {}
    facts = [
        ("input", trial.get("input", "")),
        ("labeled input", "yes" if trial.get("labeled_input") else "no (labeled automatically)"),
        ("method", trial.get("method", "")),
        (
            "frames",
            f"{trial.get('n_frames', 0):,} at {trial.get('frame_rate', 0):g} Hz "
            f"({trial.get('duration_s', 0):.1f} s)",
        ),
        (
            "input points / fragments",
            f"{trial.get('n_points', 0):,} / {trial.get('n_fragments_input', 0):,}",
        ),
        (
            "fragments by decision",
            ", ".join(f"{k} {v:,}" for k, v in (trial.get("fragments_by_status") or {}).items()),
        ),
        ("samples labeled", f"{100 * float(trial.get('samples_labeled_share', 0.0)):.1f} %"),
        (
            "participants",
            f"{trial.get('n_participants', 0)}"
            + (
                f" (given: {trial['participants_given']})"
                if trial.get("participants_given")
                else ""
            ),
        ),
        (
            "participant count",
            ", ".join(f"{k}: {v}" for k, v in count.items())
            if isinstance(count, dict)
            else str(count),
        ),
        ("floor tilt", f"{float(trial.get('floor_tilt_deg', 0.0)):.2f}°"),
        (
            "lane",
            ", ".join(
                f"{k} {v:.3f} m" if isinstance(v, float) else f"{k} {v}"
                for k, v in (trial.get("lane") or {}).items()
            ),
        ),
    ]
    rows = "".join(
        f"<tr><th class='name'>{_e(k)}</th><td class='text'>{_e(v)}</td></tr>"
        for k, v in facts
        if v not in ("", None)
    )
    return f"<table id='trial'>{rows}</table>"


def _warnings(
    result: Reconstruction,
    summary: dict[str, Any],
    rows: list[ParticipantQuality],
    speed: NDArray[np.float64],
) -> list[str]:
    """Plain-words warnings: the pipeline's, then what the report itself notices."""
    messages = [str(w) for w in result.warnings]
    finite = np.isfinite(speed).any(axis=0)
    median = np.full(speed.shape[1], np.nan)
    if finite.any():
        median[finite] = np.nanmedian(speed[:, finite], axis=0)
    static = [
        row.participant
        for row, value in zip(rows, median, strict=True)
        if abs(value) < _STATIC_SPEED_M_S
    ]
    if static:
        messages.append(
            f"{', '.join(static)} hardly move{'s' if len(static) == 1 else ''} (median "
            f"speed under {_STATIC_SPEED_M_S} m/s): a static reflection may have been taken "
            "for a participant, or the participant stood still."
        )
    poor = [row.participant for row in rows if not row.trusted]
    if poor:
        messages.append(
            f"{len(poor)} of {len(rows)} participants are too poor to trust "
            f"({', '.join(poor)}): check them in the table below before using them."
        )
    trial = summary.get("trial", {})
    unassigned = int(trial.get("samples_unassigned", 0))
    n_samples = max(int(trial.get("n_samples", 0)), 1)
    if unassigned / n_samples > 0.05:
        messages.append(
            f"{100 * unassigned / n_samples:.1f} % of the measured samples could not be "
            "assigned to any participant."
        )
    absent = int(trial.get("absent_participant_frames", 0))
    if absent:
        messages.append(
            f"{absent:,} participant-frames have no position at all (source 'absent')."
        )
    return messages


#: Errors of a figure that cannot show the data (empty, degenerate, non-finite); they
#: are reported in the page. Other exceptions (a bug, a full disk) are not hidden.
_FIGURE_ERRORS: Final = (
    ValueError,
    TypeError,
    IndexError,
    KeyError,
    ArithmeticError,
    RuntimeError,
)


def _draw(name: str, build: Callable[[], Figure], folder: Path, failures: list[str]) -> str | None:
    """Build and save one figure; a failure is reported, never fatal to the outputs."""
    try:
        figure = build()
        save_figure(figure, folder / "figures" / name)
    except _FIGURE_ERRORS as exc:  # data a figure cannot show; bugs and OSError propagate
        failures.append(f"The figure {name} could not be drawn: {exc}")
        return None
    return f"figures/{name}"


def write_report(
    result: Reconstruction, folder: str | Path, *, summary: dict[str, Any] | None = None
) -> list[str]:
    """Write ``report.html`` and its figures (``figures/*.png``) into ``folder``.

    Parameters
    ----------
    result
        The reconstruction.
    folder
        Output folder (it exists).
    summary
        ``summarize(result)`` when already computed (it is computed otherwise).

    Returns
    -------
    list of str
        The files written, relative to ``folder`` (``report.html`` first).
    """
    from crowdmocap.pipeline import summarize

    folder = Path(folder)
    lane = result.lane
    trajectories = result.trajectories
    if summary is None:
        summary = summarize(result)
    marker_set = result.labeling.marker_set()
    rows, table_source = participant_quality(
        summary, marker_set.visible, trajectories.frame_rate, method=result.config.method
    )
    measures = single_file_measures(trajectories, lane)
    direction = int(measures["direction"])
    _, participant_d = lane.to_lane(trajectories.positions[..., :2])
    raw = result.capture.with_samples(result.alignment.apply(result.capture.samples))
    ghost_s = getattr(result.config.labeling, "ghost_min_duration_s", None)

    def skeletons() -> Figure:
        offsets, _ = walking_frame_skeletons(marker_set, lane, direction=direction)
        return plot_skeletons(offsets, marker_set.participants, marker_set.markers)

    builders: dict[str, Callable[[], Figure]] = {
        "fragments.png": lambda: plot_fragments(
            raw,
            result.labeling,
            lane,
            ghost_min_duration_s=float(ghost_s) if isinstance(ghost_s, int | float) else None,
        ),
        "naming.png": lambda: plot_marker_naming(
            result.labeling, lane, participant_d, direction=direction
        ),
        "skeletons.png": skeletons,
        "trajectories.png": lambda: plot_trajectories(trajectories, lane),
        "sources.png": lambda: plot_sources(trajectories),
        "fundamental_diagram.png": lambda: plot_fundamental_diagram(
            measures, keep=trajectories.source == SOURCE_MARKERS
        ),
    }
    failures: list[str] = []
    figures = []
    for name, caption in FIGURES:
        written = _draw(name, builders[name], folder, failures)
        if written is not None:
            figures.append((written, caption))
    warnings = _warnings(result, summary, rows, measures["speed_m_s"]) + failures
    if warnings:
        warning_html = (
            "<div class='warnings' id='warnings'><strong>Warnings</strong><ul>"
            + "".join(f"<li>{_e(w)}</li>" for w in warnings)
            + "</ul></div>"
        )
    else:
        warning_html = "<div class='ok' id='warnings'>No warning: nothing unusual was found.</div>"
    figure_html = "".join(
        f"<figure><img src='{_e(path)}' alt='{_e(caption.split('.')[0])}'>"
        f"<figcaption>{_e(caption)}</figcaption></figure>"
        for path, caption in figures
    )
    title = summary["trial"].get("input") or "capture"
    page = (
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
        f"<title>crowdmocap report: {_e(title)}</title><style>{_STYLE}</style></head><body>"
        f"<h1>Reconstruction of {_e(title)}</h1>"
        f"<p class='note'>{trajectories.n_participants} participants, "
        f"{trajectories.n_frames / trajectories.frame_rate:.1f} s; walking "
        f"{'counter-clockwise' if direction > 0 else 'clockwise'} seen from above.</p>"
        f"{warning_html}<h2>Trial</h2>{_facts_table(summary['trial'])}"
        "<h2>Participants</h2>"
        f"{_quality_table(rows, trajectories.n_frames)}"
        "<p class='note'>Lost samples a and mean loss τ are measured on each participant's "
        "own markers; the expected error is read at (a, τ) from the "
        f"{_e(table_source)}. A participant is flagged too poor to trust when its "
        f"expected maximum error exceeds {MAX_TRUSTED_ERROR_M} m (paper section 4.1) or "
        f"its markers are seen on fewer than {100 * MIN_TRUSTED_SHARE:.0f} % of the "
        "frames.</p>"
        f"<h2>Figures</h2>{figure_html}"
        # No clock time here: the same input gives a byte-identical report (issue 7).
        "<p class='note'>Report drawn by crowdmocap.</p>"
        "</body></html>\n"
    )
    (folder / "report.html").write_text(page, encoding="utf-8")
    return ["report.html", *(path for path, _ in figures)]
