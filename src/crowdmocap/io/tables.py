"""The CSV outputs of ``reconstruct``: ``trajectories.csv`` and ``markers.csv``.

Formats are those of ``CONTRACT.md``. Floats are written with fixed ``%.6f``
formatting so that the same result gives byte-identical files.
"""

from __future__ import annotations

import csv
import io
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import numpy as np
from numpy.typing import NDArray

from crowdmocap.data import SOURCES, STATUSES, Labeling, Trajectories
from crowdmocap.errors import InvalidDataError, InvalidFileError
from crowdmocap.geometry.lane import CircleLane, Lane
from crowdmocap.io.csv_format import (
    float_column,
    format_rows,
    int_column,
    take_rows,
    text_column,
)

__all__ = [
    "MARKERS_COLUMNS",
    "TRAJECTORIES_COLUMNS",
    "MarkersTable",
    "read_markers_csv",
    "read_trajectories_csv",
    "write_markers_csv",
    "write_trajectories_csv",
]

TRAJECTORIES_COLUMNS: Final = (
    "participant",
    "frame",
    "time_s",
    "x",
    "y",
    "z",
    "source",
    "n_markers",
)
MARKERS_COLUMNS: Final = (
    "point",
    "first_frame",
    "last_frame",
    "label",
    "participant",
    "marker",
    "status",
)
_ROWS_PER_CHUNK: Final = 200_000


def write_trajectories_csv(
    path: str | os.PathLike[str], trajectories: Trajectories, *, lane: Lane | None = None
) -> None:
    """Write ``trajectories.csv``: one row per participant per frame, participant-major.

    Parameters
    ----------
    path
        File to write.
    trajectories
        Positions in the lane frame (metres).
    lane
        When given, lane coordinates follow in extra columns ``s_m, d_m`` (and
        ``theta_rad, r_m`` for a :class:`~crowdmocap.geometry.lane.CircleLane`).

    Notes
    -----
    ``absent`` rows (and any non-finite coordinate) have empty ``x, y, z`` and lane
    cells. Formatting is vectorised (:mod:`crowdmocap.io.csv_format`).
    """
    n_frames, n_participants = trajectories.n_frames, trajectories.n_participants
    columns = list(TRAJECTORIES_COLUMNS)
    positions = np.ascontiguousarray(np.swapaxes(trajectories.positions, 0, 1)).reshape(-1, 3)
    floats = [positions[:, 0], positions[:, 1], positions[:, 2]]
    extra: list[NDArray[np.float64]] = []
    if lane is not None:
        s, d = lane.to_lane(positions[:, :2])
        extra += [np.asarray(s, dtype=np.float64), np.asarray(d, dtype=np.float64)]
        columns += ["s_m", "d_m"]
        if isinstance(lane, CircleLane):
            extra += [extra[0] / lane.radius, extra[1] + lane.radius]
            columns += ["theta_rad", "r_m"]
    frames = np.tile(np.arange(n_frames, dtype=np.int64), n_participants)
    who = np.repeat(np.arange(n_participants, dtype=np.int64), n_frames)
    source = np.swapaxes(trajectories.source, 0, 1).ravel()
    n_markers = np.swapaxes(trajectories.n_markers, 0, 1).ravel()
    # Every participant has the same frames: their cells are rendered once (a field's
    # text does not depend on the other rows).
    frame_cells = int_column(np.arange(n_frames, dtype=np.int64))
    time_cells = float_column(np.arange(n_frames, dtype=np.int64) / trajectories.frame_rate)
    with Path(path).open("wb") as handle:
        handle.write((",".join(columns) + "\n").encode("utf-8"))
        for begin in range(0, n_frames * n_participants, _ROWS_PER_CHUNK):
            rows = slice(begin, min(begin + _ROWS_PER_CHUNK, n_frames * n_participants))
            cells = [
                text_column(who[rows], trajectories.participants),
                take_rows(frame_cells, frames[rows]),
                take_rows(time_cells, frames[rows]),
                *(float_column(column[rows]) for column in floats),
                text_column(source[rows], SOURCES),
                int_column(n_markers[rows]),
                *(float_column(column[rows]) for column in extra),
            ]
            handle.write(format_rows(cells))


def read_trajectories_csv(path: str | os.PathLike[str]) -> Trajectories:
    """Read a ``trajectories.csv`` written by :func:`write_trajectories_csv`.

    Participants keep their order of first appearance; the frame rate is recovered
    from ``frame`` and ``time_s``.

    Raises
    ------
    InvalidFileError
        When the columns of the contract are missing or the rows are not a full
        participant x frame table.
    """
    name = str(path)
    try:
        lines = Path(path).read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise InvalidFileError(f"Cannot read the file: {exc}", path=name) from exc
    header = lines[0].split(",") if lines else []
    if header[: len(TRAJECTORIES_COLUMNS)] != list(TRAJECTORIES_COLUMNS):
        raise InvalidFileError(
            f"Expected the columns {','.join(TRAJECTORIES_COLUMNS)}, but got {lines[:1]}",
            path=name,
        )
    rows = [line.split(",") for line in lines[1:] if line]
    if not rows:
        raise InvalidFileError("Expected at least one trajectory row", path=name)
    try:
        table = np.array([row[:8] for row in rows], dtype=object)
        participants_col = table[:, 0].astype(str)
        frames = table[:, 1].astype(np.int64)
        times = table[:, 2].astype(np.float64)
        xyz = np.where(table[:, 3:6] == "", "nan", table[:, 3:6]).astype(np.float64)
        n_markers = table[:, 7].astype(np.int64)
    except (ValueError, IndexError) as exc:
        raise InvalidFileError(f"Expected numbers in the rows, but got {exc}", path=name) from exc
    lookup = {code: k for k, code in enumerate(SOURCES)}
    try:
        source = np.array([lookup[s] for s in table[:, 6]], dtype=np.int8)
    except KeyError as exc:
        raise InvalidFileError(f"Unknown source {exc} in the rows", path=name) from exc
    _, first_index, who = np.unique(participants_col, return_index=True, return_inverse=True)
    order = np.argsort(first_index)
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    who = rank[who]
    participants = tuple(participants_col[np.sort(first_index)])
    n_frames = int(frames.max()) + 1
    if frames.min() < 0 or len(rows) != n_frames * len(participants):
        raise InvalidFileError(
            f"Expected {n_frames} frames for each of {len(participants)} participants, but "
            f"got {len(rows)} rows",
            path=name,
        )
    positive = times > 0
    rate = (
        float(np.sum(frames[positive] ** 2) / np.sum(frames[positive] * times[positive]))
        if positive.any()
        else 1.0
    )
    positions = np.full((n_frames, len(participants), 3), np.nan)
    positions[frames, who] = xyz
    src = np.full((n_frames, len(participants)), SOURCES.index("absent"), dtype=np.int8)
    src[frames, who] = source
    count = np.zeros((n_frames, len(participants)), dtype=np.int8)
    count[frames, who] = n_markers
    try:
        return Trajectories(rate, participants, positions, src, count)
    except InvalidDataError as exc:
        raise InvalidFileError(exc.message, path=name) from exc


@dataclass(frozen=True)
class MarkersTable:
    """The rows of ``markers.csv``, one per fragment, as numpy arrays.

    Parameters
    ----------
    point
        0-based index of the fragment's point in the input.
    first_frame, last_frame
        Inclusive 0-based frame range.
    label
        The input point's label.
    participant, marker
        Empty unless ``status`` is ``labeled``.
    status
        ``labeled``, ``ghost`` or ``unassigned``.
    """

    point: NDArray[np.int64]
    first_frame: NDArray[np.int64]
    last_frame: NDArray[np.int64]
    label: NDArray[np.str_]
    participant: NDArray[np.str_]
    marker: NDArray[np.str_]
    status: NDArray[np.str_]

    def __len__(self) -> int:
        return int(self.point.size)


def write_markers_csv(path: str | os.PathLike[str], labeling: Labeling) -> None:
    """Write ``markers.csv``: one row per fragment of ``labeling.capture``."""
    capture = labeling.capture
    labels = np.array((*capture.labels, ""), dtype=object)
    participants = np.array((*labeling.participants, ""), dtype=object)
    markers = np.array((*labeling.markers, ""), dtype=object)
    statuses = np.array(STATUSES, dtype=object)
    columns = [
        capture.fragment_point.tolist(),
        capture.fragment_start.tolist(),
        (capture.fragment_stop - 1).tolist(),
        labels[capture.fragment_point].tolist(),
        participants[labeling.participant].tolist(),  # -1 picks the trailing ""
        markers[labeling.marker].tolist(),
        statuses[labeling.status].tolist(),
    ]
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(MARKERS_COLUMNS)
    writer.writerows(zip(*columns, strict=True))
    Path(path).write_text(buffer.getvalue(), encoding="utf-8", newline="")


def read_markers_csv(path: str | os.PathLike[str]) -> MarkersTable:
    """Read a ``markers.csv`` file.

    Raises
    ------
    InvalidFileError
        When the contract's columns are missing or a number does not parse.
    """
    name = str(path)
    try:
        with Path(path).open(encoding="utf-8", newline="") as handle:
            rows = list(csv.reader(handle))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise InvalidFileError(f"Cannot read the file: {exc}", path=name) from exc
    if not rows or rows[0][: len(MARKERS_COLUMNS)] != list(MARKERS_COLUMNS):
        raise InvalidFileError(
            f"Expected the columns {','.join(MARKERS_COLUMNS)}, but got {rows[:1]}", path=name
        )
    body = [row[: len(MARKERS_COLUMNS)] for row in rows[1:] if row]
    if any(len(row) != len(MARKERS_COLUMNS) for row in body):
        raise InvalidFileError("Expected 7 cells in every row of markers.csv", path=name)
    cols = list(zip(*body, strict=True)) if body else [()] * len(MARKERS_COLUMNS)
    try:
        ints = [np.array(c, dtype=np.int64) for c in cols[:3]]
    except ValueError as exc:
        raise InvalidFileError(f"Expected integers, but got {exc}", path=name) from exc
    texts = [np.array(c, dtype=str) for c in cols[3:]]
    return MarkersTable(ints[0], ints[1], ints[2], texts[0], texts[1], texts[2], texts[3])
