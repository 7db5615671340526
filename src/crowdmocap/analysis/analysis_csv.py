"""Write the single-file measures as ``analysis.csv``.

Columns (one row per participant per frame, participant-major, frames ``0..n-1``):
``participant,frame,time_s,s_m,speed_m_s,headway_m,time_headway_s,density_1_m``.
Numbers are fixed-point (``time_s`` 6 decimals, the others 4); undefined values
(absent participant, stopped walker...) are empty fields. See
:mod:`crowdmocap.analysis.single_file` for the definitions.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Any, Final

import numpy as np
from numpy.typing import NDArray

from crowdmocap.analysis.single_file import single_file_measures
from crowdmocap.data import Trajectories
from crowdmocap.geometry.lane import Lane
from crowdmocap.io.csv_format import float_column, format_rows, int_column, text_column

__all__ = ["ANALYSIS_COLUMNS", "write_analysis_csv"]

#: Column names of ``analysis.csv``.
ANALYSIS_COLUMNS: Final[tuple[str, ...]] = (
    "participant",
    "frame",
    "time_s",
    "s_m",
    "speed_m_s",
    "headway_m",
    "time_headway_s",
    "density_1_m",
)

#: Measure written in each numeric column after ``frame``, and its decimals.
_NUMERIC: Final[tuple[tuple[str, int], ...]] = (
    ("s_m", 4),
    ("speed_m_s", 4),
    ("headway_m", 4),
    ("time_headway_s", 4),
    ("density_1_m", 4),
)

#: Rows formatted at once (bounds the memory of the byte blocks).
_CHUNK_ROWS: Final = 400_000


def _csv_field(text: str) -> str:
    """Quote a text field the way :mod:`csv` does (only when needed)."""
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="").writerow([text])
    return buffer.getvalue()


def write_analysis_csv(
    path: str | Path,
    trajectories: Trajectories,
    lane: Lane,
    *,
    measures: dict[str, NDArray[Any]] | None = None,
) -> None:
    """Write ``analysis.csv``: the single-file measures of every participant and frame.

    Parameters
    ----------
    path
        File to write (replaced if it exists).
    trajectories
        Positions in the lane frame.
    lane
        The lane.
    measures
        The result of :func:`~crowdmocap.analysis.single_file_measures` when already
        computed (it is computed with its defaults otherwise).
    """
    if measures is None:
        measures = single_file_measures(trajectories, lane)
    n_frames, n_people = trajectories.n_frames, trajectories.n_participants
    names = [_csv_field(name) for name in trajectories.participants]
    time_s = measures["time_s"]
    per_chunk = max(1, _CHUNK_ROWS // max(n_frames, 1))
    with Path(path).open("wb") as handle:
        handle.write((",".join(ANALYSIS_COLUMNS) + "\n").encode("ascii"))
        if n_frames == 0:
            return
        frame_cells = int_column(np.arange(n_frames))
        time_cells = float_column(time_s, decimals=6)
        for first in range(0, n_people, per_chunk):
            people = np.arange(first, min(first + per_chunk, n_people))
            rows = people.size * n_frames
            columns = [
                text_column(np.repeat(people, n_frames), names),
                np.tile(frame_cells, (people.size, 1)),
                np.tile(time_cells, (people.size, 1)),
            ]
            for key, decimals in _NUMERIC:
                column = measures[key][:, people].T.reshape(rows)
                columns.append(float_column(column, decimals=decimals))
            handle.write(format_rows(columns))
