"""Read the ``Trajectories`` section of a Vicon Nexus CSV export.

Layout (see ``CONTRACT.md``): possibly other sections around it; a line
``Trajectories``; the frame rate; the marker names, each at the first of its three
columns after two leading cells; ``Frame,Sub Frame,X,Y,Z,...``; the units
(``,,mm,mm,mm,...``); one row per frame with empty cells for missing samples; a blank
line ends the section.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from crowdmocap.data import Capture
from crowdmocap.errors import InvalidDataError, InvalidFileError
from crowdmocap.io.units import resolve_units, unit_factor

__all__ = ["read_nexus_csv"]


#: A character that ``str.strip`` or the quote stripping of :func:`_cells` would remove.
_STRIPPED = re.compile(r'[\s"]')


def _cells(line: str) -> list[str]:
    """Split a line into cells without surrounding whitespace and quotes."""
    line = line.rstrip("\r\n")
    cells = line.split(",")
    if _STRIPPED.search(line) is None:  # the common case: nothing to strip, no per-cell work
        return cells
    return [cell.strip().strip('"') for cell in cells]


def _first_cell(line: str) -> str:
    return line.split(",", 1)[0].strip().strip('"')


def _blank(line: str) -> bool:
    return not line.strip().strip(",").strip()


def read_nexus_csv(path: str | os.PathLike[str], *, units: str | None = None) -> Capture:
    """Read a Vicon Nexus trajectories CSV export.

    Parameters
    ----------
    path
        The ``.csv`` file.
    units
        Unit of the coordinates, overriding the file's units row.

    Returns
    -------
    capture
        Samples in metres; ``first_frame`` is the first row's frame number.

    Raises
    ------
    InvalidFileError
        When the file has no well-formed ``Trajectories`` section.
    """
    name = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8-sig", errors="strict")
    except UnicodeDecodeError as exc:
        raise InvalidFileError(
            "Expected a text CSV file, but it is binary",
            path=name,
            hint="give a C3D file or a Nexus trajectories CSV export",
        ) from exc
    lines = text.splitlines()
    starts = [i for i, line in enumerate(lines) if _first_cell(line).lower() == "trajectories"]
    if not starts:
        raise InvalidFileError(
            "Expected a 'Trajectories' section in the CSV file, but found none",
            path=name,
            hint="export the trajectories from Vicon Nexus (File > Export > CSV)",
        )
    i = starts[0] + 1
    if i + 4 > len(lines):
        raise InvalidFileError("The 'Trajectories' section is truncated", path=name)
    try:
        rate = float(_cells(lines[i])[0])
    except ValueError as exc:
        raise InvalidFileError(
            f"Expected the frame rate after 'Trajectories', but got {lines[i]!r}", path=name
        ) from exc
    if not np.isfinite(rate) or rate <= 0:
        raise InvalidFileError(f"Expected a positive frame rate, but got {rate}", path=name)
    names = _cells(lines[i + 1])
    columns = _cells(lines[i + 2])
    if len(columns) < 2 or columns[0].lower() != "frame":
        raise InvalidFileError(
            f"Expected the 'Frame,Sub Frame,X,Y,Z,...' row, but got {lines[i + 2][:60]!r}",
            path=name,
        )
    n_points = (len(columns) - 2) // 3
    labels = [names[2 + 3 * k] if 2 + 3 * k < len(names) else "" for k in range(n_points)]
    unit_cells = [c for c in _cells(lines[i + 3])[2:] if c]
    chosen = resolve_units(unit_cells[0] if unit_cells else None, units, path=name)
    rows: list[list[str]] = []
    for line in lines[i + 4 :]:
        if _blank(line):
            break
        cells = _cells(line)
        cells += [""] * (2 + 3 * n_points - len(cells))
        rows.append(cells[: 2 + 3 * n_points])
    table = np.array(rows, dtype=object).reshape(len(rows), 2 + 3 * n_points)
    try:
        frames = table[:, 0].astype(np.float64).astype(np.int64)
        sub = np.where(table[:, 1] == "", "0", table[:, 1]).astype(np.float64)
        values = np.where(table[:, 2:] == "", "nan", table[:, 2:]).astype(np.float64)
    except ValueError as exc:
        raise InvalidFileError(
            f"Expected numbers in the trajectories rows, but got {exc}", path=name
        ) from exc
    keep = sub == 0
    frames, values = frames[keep], values[keep]
    first = int(frames.min()) if frames.size else 1
    index = frames - first
    n_frames = int(index.max()) + 1 if frames.size else 0
    if np.unique(index).size != index.size:
        raise InvalidFileError("Expected one row per frame, but frames repeat", path=name)
    dense = np.full((n_frames, n_points, 3), np.nan)
    dense[index] = values.reshape(-1, n_points, 3) * unit_factor(chosen)
    zero = (dense == 0).all(axis=-1)
    dense[zero] = np.nan
    dense[~np.isfinite(dense).all(axis=-1)] = np.nan
    try:
        return Capture.from_dense(
            dense,
            labels,
            rate,
            first_frame=first,
            units=chosen,
            software=None,
            source=name,
        )
    except InvalidDataError as exc:
        raise InvalidFileError(exc.message, path=name, hint=exc.hint) from exc
