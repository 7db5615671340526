"""Compose the stages: read, align, label, estimate, write.

:func:`run_reconstruction` works in memory and returns every intermediate result;
:func:`reconstruct` also writes the contract's files into an output folder, safely.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from crowdmocap._memory import release_free_memory
from crowdmocap.config import Config
from crowdmocap.data import (
    SOURCE_ABSENT,
    SOURCES,
    STATUS_GHOST,
    STATUS_LABELED,
    STATUS_UNASSIGNED,
    STATUSES,
    Capture,
    Labeling,
    Trajectories,
    find_runs,
)
from crowdmocap.errors import InvalidDataError
from crowdmocap.geometry.lane import Alignment, Lane

__all__ = ["Reconstruction", "reconstruct", "run_reconstruction"]

#: Called with the name of each stage as it starts.
StageCallback = Callable[[str], None]


@dataclass
class Reconstruction:
    """Everything a reconstruction produced.

    Attributes
    ----------
    capture
        The capture as read (input frame, metres).
    alignment
        Input frame to lane frame.
    lane
        The lane, in the lane frame.
    labeling
        Per-fragment decisions (on the aligned capture).
    trajectories
        One position per participant per frame, lane frame.
    config
        The settings used.
    labeled_input
        True when the input was already labeled (labeling skipped).
    estimation
        The estimation's report, per participant and for the trial (calibration,
        marker checks, twisted frames), as
        :meth:`~crowdmocap.reconstruction.estimate.EstimationReport.to_dict` gives it.
    warnings
        Plain-words warnings raised on the way.
    timings
        Seconds spent in each stage.
    """

    capture: Capture
    alignment: Alignment
    lane: Lane
    labeling: Labeling
    trajectories: Trajectories
    config: Config
    labeled_input: bool
    estimation: dict[str, Any] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)


class _Stages:
    """Time the stages and collect their warnings."""

    def __init__(self, on_stage: StageCallback | None) -> None:
        self.on_stage = on_stage
        self.timings: dict[str, float] = {}
        self.warnings: list[str] = []

    @contextmanager
    def stage(self, name: str) -> Iterator[None]:
        if self.on_stage is not None:
            self.on_stage(name)
        start = time.perf_counter()
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            yield
        # The stage's temporaries are gone: their pages need not add to the next one's.
        release_free_memory()
        self.timings[name] = self.timings.get(name, 0.0) + time.perf_counter() - start
        for item in caught:
            text = str(item.message)
            if text not in self.warnings:
                self.warnings.append(text)


def _marker_groups(labeling: Labeling) -> np.ndarray:
    """One id per fragment for each participant's marker, -1 where not labeled."""
    labeled = labeling.status == STATUS_LABELED
    ids = labeling.participant * len(labeling.markers) + labeling.marker
    return np.where(labeled, ids, -1).astype(np.int64)


def _relabel(labeling: Labeling, capture: Capture) -> Labeling:
    """The same decisions over another capture of the same fragments (e.g. aligned)."""
    return Labeling(
        capture,
        labeling.participants,
        labeling.markers,
        labeling.participant,
        labeling.marker,
        labeling.status,
        labeling.decisions,
        labeling.info,
    )


def _pad_participants(labeling: Labeling, wanted: int, warn: list[str]) -> Labeling:
    """Give a raw trial's labeling exactly ``wanted`` participants (``P01``...).

    Participants that hold no labeled fragment are reported as absent, with a warning.
    """
    found = len(labeling.participants)
    if found > wanted:
        raise InvalidDataError(
            f"Expected at most {wanted} participants (--participants), but the labeling "
            f"kept {found}.",
            hint="check --participants or the overrides",
        )
    if found < wanted:
        width = 3 if wanted >= 100 else 2
        labeling = replace(
            labeling, participants=tuple(f"P{i + 1:0{width}d}" for i in range(wanted))
        )
    holding = np.unique(labeling.participant[labeling.status == STATUS_LABELED])
    if holding.size < wanted:
        warn.append(
            f"Only {holding.size} of the {wanted} participants given by --participants were "
            "found; the others are reported as absent."
        )
    return labeling


def run_reconstruction(
    capture: Capture,
    *,
    config: Config | None = None,
    overrides: Any = None,
    on_stage: StageCallback | None = None,
) -> Reconstruction:
    """Label (when raw) and reconstruct a capture in memory.

    Parameters
    ----------
    capture
        The capture as read, in the input frame (metres).
    config
        Settings (default ``Config()``).
    overrides
        User decisions for the labeling (``crowdmocap.labeling.overrides.Overrides``).
    on_stage
        Called with each stage's name as it starts (for progress display).

    Returns
    -------
    Reconstruction
        Every intermediate result, the warnings and the stage timings.
    """
    from crowdmocap.geometry import align_capture
    from crowdmocap.io import labeling_from_labels
    from crowdmocap.labeling import label_capture
    from crowdmocap.reconstruction import estimate_trajectories_with_report

    config = config or Config()
    stages = _Stages(on_stage)
    if capture.n_frames < 2:
        raise InvalidDataError(
            f"Expected a capture of at least 2 frames, but got {capture.n_frames}.",
            path=capture.source or None,
            hint="check that the file holds point data",
        )
    if capture.n_samples == 0:
        raise InvalidDataError(
            "The capture holds no valid marker sample.",
            path=capture.source or None,
            hint="check the file, its units (--units) and that markers were reconstructed",
        )
    with stages.stage("align"):
        given = labeling_from_labels(capture, markers=config.markers)
        groups = None if given is None else _marker_groups(given)
        alignment, lane = align_capture(capture, options=config.lane, groups=groups)
        aligned = capture.with_samples(alignment.apply(capture.samples))
    if given is not None:
        labeling = _relabel(given, aligned)
        if config.participants is not None and config.participants != len(labeling.participants):
            raise InvalidDataError(
                f"Expected {config.participants} participants (--participants), but the "
                f"labeled input names {len(labeling.participants)}: "
                f"{', '.join(labeling.participants)}.",
                path=capture.source or None,
                hint="drop --participants or fix the subject names",
            )
    else:
        with stages.stage("label"):
            labeling = label_capture(
                aligned,
                lane,
                markers=config.markers,
                n_participants=config.participants,
                options=config.labeling,
                overrides=overrides,
            )
        if config.participants is not None:
            labeling = _pad_participants(labeling, config.participants, stages.warnings)
        if config.lane.floor == "robust":
            # Level the floor again, now that every fragment's marker is known: all the
            # fragments of one marker share one height, which pins the tilt down even
            # when fragments are short or people stand still.
            with stages.stage("align"):
                split = labeling.capture.with_samples(capture.samples)
                alignment, lane = align_capture(
                    split, options=config.lane, groups=_marker_groups(labeling)
                )
                labeling = _relabel(labeling, split.with_samples(alignment.apply(split.samples)))
    # The labeling holds the capture it was made on (re-levelled above with the robust
    # floor): the first aligned copy of every sample is not needed any more.
    del aligned
    if not labeling.participants:
        raise InvalidDataError(
            "No participant could be found in the capture.",
            path=capture.source or None,
            hint="check the lane options and that the file is a crowd capture",
        )
    with stages.stage("estimate"):
        marker_set = labeling.marker_set()
        trajectories, report = estimate_trajectories_with_report(
            marker_set, lane, options=config.estimation, method=config.method
        )
    return Reconstruction(
        capture=capture,
        alignment=alignment,
        lane=lane,
        labeling=labeling,
        trajectories=trajectories,
        config=config,
        labeled_input=given is not None,
        estimation=dict(report.to_dict()),
        warnings=stages.warnings,
        timings=stages.timings,
    )


def _longest_run(mask: Any) -> int:
    """Length of the longest run of True in a 1-D mask."""
    starts, stops = find_runs(mask)
    return int((stops - starts).max()) if starts.size else 0


def summarize(result: Reconstruction) -> dict[str, Any]:
    """Build the ``summary.json`` content of a reconstruction."""
    traj = result.trajectories
    lab = result.labeling
    cap = result.capture
    rate = traj.frame_rate
    markers = lab.markers
    visible = lab.visible()  # (n_frames, n_participants, n_markers)
    decisions_by_participant: dict[str, list[dict[str, Any]]] = {}
    for decision in lab.decisions:
        if decision.participant:
            decisions_by_participant.setdefault(decision.participant, []).append(
                decision.to_dict()
            )
    participants: dict[str, Any] = {}
    estimation_people = {
        str(item.get("participant")): item for item in result.estimation.get("participants", [])
    }
    for index, name in enumerate(traj.participants):
        source = traj.source[:, index]
        seen = visible[:, index, :]
        any_seen = seen.any(axis=1)
        participants[name] = {
            "frames_with_markers": int(any_seen.sum()),
            "share_with_markers": float(any_seen.mean()) if traj.n_frames else 0.0,
            "marker_share": {m: float(seen[:, k].mean()) for k, m in enumerate(markers)},
            "longest_gap_s": _longest_run(np.logical_not(any_seen)) / rate,
            "frames_by_source": {s: int((source == code).sum()) for code, s in enumerate(SOURCES)},
            "fragments": int(((lab.participant == index) & (lab.status == STATUS_LABELED)).sum()),
            "decisions": decisions_by_participant.get(name, []),
            "estimation": estimation_people.get(name, {}),
        }
    status_counts = {s: int((lab.status == code).sum()) for code, s in enumerate(STATUSES)}
    frag = lab.capture.sample_fragment()
    sample_status = lab.status[frag]
    trial: dict[str, Any] = {
        "input": Path(cap.source).name if cap.source else "",
        "labeled_input": result.labeled_input,
        "method": result.config.method,
        "n_frames": cap.n_frames,
        "frame_rate": cap.frame_rate,
        "duration_s": cap.duration_s,
        "units": cap.units,
        "n_points": cap.n_points,
        "n_fragments_input": cap.n_fragments,
        "n_fragments": lab.capture.n_fragments,
        "n_samples": cap.n_samples,
        "fragments_by_status": status_counts,
        "samples_labeled_share": float(np.mean(sample_status == STATUS_LABELED))
        if frag.size
        else 0.0,
        "samples_ghost": int((sample_status == STATUS_GHOST).sum()),
        "samples_unassigned": int((sample_status == STATUS_UNASSIGNED).sum()),
        "n_participants": traj.n_participants,
        "participants_given": result.config.participants,
        "participant_count": lab.info.get("participant_count", {}),
        "floor_tilt_deg": result.alignment.tilt_deg(),
        "lane": result.lane.to_dict(),
        "frames_by_source": {
            s: int((traj.source == code).sum()) for code, s in enumerate(SOURCES)
        },
        "absent_participant_frames": int((traj.source == SOURCE_ABSENT).sum()),
    }
    return {
        "trial": trial,
        "participants": participants,
        "decisions": [d.to_dict() for d in lab.decisions],
        "labeling": {k: v for k, v in lab.info.items() if k != "participant_count"},
        "estimation": {k: v for k, v in result.estimation.items() if k != "participants"},
        "warnings": list(result.warnings),
        "config": result.config.to_dict(),
    }


def write_outputs(result: Reconstruction, folder: Path, *, report: bool = True) -> list[str]:
    """Write the contract's files of a reconstruction into ``folder``.

    Returns
    -------
    list of str
        The names of the files written.
    """
    from crowdmocap import io
    from crowdmocap.analysis import write_analysis_csv

    folder = Path(folder)
    summary = summarize(result)
    io.write_trajectories_csv(folder / "trajectories.csv", result.trajectories, lane=result.lane)
    io.write_markers_csv(folder / "markers.csv", result.labeling)
    alignment = result.alignment.to_dict()
    alignment["lane"] = result.lane.to_dict()
    alignment["floor_tilt_deg"] = result.alignment.tilt_deg()
    io.write_json(folder / "alignment.json", alignment)
    io.write_json(folder / "summary.json", summary)
    io.write_pedpy_txt(folder / "trajectories.txt", result.trajectories)
    io.write_labeled_c3d(folder / "labeled.c3d", result.labeling, result.capture)
    write_analysis_csv(folder / "analysis.csv", result.trajectories, result.lane)
    written = [
        "trajectories.csv",
        "markers.csv",
        "alignment.json",
        "summary.json",
        "trajectories.txt",
        "labeled.c3d",
        "analysis.csv",
    ]
    if report:
        from crowdmocap.plotting.report import write_report

        written += write_report(result, folder, summary=summary)
    return written


def reconstruct(
    input_path: str | Path,
    out: str | Path,
    *,
    config: Config | None = None,
    overrides_path: str | Path | None = None,
    force: bool = False,
    report: bool = True,
    on_stage: StageCallback | None = None,
) -> Reconstruction:
    """Read a capture, reconstruct it and write the contract's files into ``out``.

    Parameters
    ----------
    input_path
        A C3D file or a Vicon Nexus trajectories CSV export.
    out
        Output folder: absent or empty (or any folder with ``force``).
    config
        Settings (default ``Config()``).
    overrides_path
        A TOML file of labeling overrides.
    force
        Replace the files this command writes in a non-empty ``out``; keep the others.
    report
        Also write ``report.html`` and its figures.
    on_stage
        Called with each stage's name as it starts.

    Returns
    -------
    Reconstruction
        The in-memory result.
    """
    from crowdmocap.io import read_capture
    from crowdmocap.staging import check_output_dir, staged_output

    config = config or Config()
    out = Path(out)
    check_output_dir(out, force=force)
    overrides = None
    if overrides_path is not None:
        from crowdmocap.labeling.overrides import load_overrides

        overrides = load_overrides(overrides_path, markers=config.markers)
    if on_stage is not None:
        on_stage("read")
    start = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        capture = read_capture(input_path, units=config.units)
    release_free_memory()  # the reader's frame-by-frame arrays
    read_time = time.perf_counter() - start
    result = run_reconstruction(capture, config=config, overrides=overrides, on_stage=on_stage)
    result.warnings[:0] = [str(w.message) for w in caught]
    result.timings = {"read": read_time, **result.timings}
    if on_stage is not None:
        on_stage("write")
    start = time.perf_counter()
    with staged_output(out, force=force) as staging:
        write_outputs(result, staging, report=report)
    result.timings["write"] = time.perf_counter() - start
    return result
