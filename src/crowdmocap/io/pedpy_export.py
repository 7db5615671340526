"""Trajectories for PedPy: the PeTrack text format, and an in-memory ``TrajectoryData``."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from crowdmocap.data import Trajectories
from crowdmocap.errors import CrowdMocapError
from crowdmocap.io.csv_format import float_column, format_rows, int_column

__all__ = ["to_pedpy", "write_pedpy_txt"]


def _rows(trajectories: Trajectories) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(ids 1..N, frames, xyz)`` of the finite positions, participant-major."""
    positions = np.swapaxes(trajectories.positions, 0, 1)  # (participants, frames, 3)
    finite = np.isfinite(positions).all(axis=-1)
    who, frame = np.nonzero(finite)
    return who + 1, frame, positions[who, frame]


def write_pedpy_txt(path: str | os.PathLike[str], trajectories: Trajectories) -> None:
    """Write ``trajectories.txt`` in the PedPy / PeTrack text format.

    A ``# framerate: <Hz>`` line, a ``# id frame x/m y/m z/m`` line, then one
    whitespace-separated row per participant and frame where the position is finite;
    ids are ``1..N`` in the order of ``trajectories.participants`` (listed in a comment).
    """
    ids, frames, xyz = _rows(trajectories)
    names = " ".join(f"{k + 1}={p}" for k, p in enumerate(trajectories.participants))
    header = (
        f"# framerate: {trajectories.frame_rate!r}\n"
        f"# participants: {names}\n"
        "# id frame x/m y/m z/m\n"
    )
    body = format_rows(
        [int_column(ids), int_column(frames)] + [float_column(xyz[:, k]) for k in range(3)],
        separator=" ",
    )
    Path(path).write_bytes(header.encode("utf-8") + body)


def to_pedpy(trajectories: Trajectories) -> Any:
    """Return a ``pedpy.TrajectoryData`` of the finite positions (x, y in metres).

    Ids are ``1..N`` in participant order, as in :func:`write_pedpy_txt`.

    Raises
    ------
    CrowdMocapError
        When PedPy is not installed (``pip install crowdmocap[pedpy]``).
    """
    try:
        import pandas as pd
        import pedpy
    except ImportError as exc:
        raise CrowdMocapError(
            "PedPy is not installed", hint="install it with: pip install 'crowdmocap[pedpy]'"
        ) from exc
    ids, frames, xyz = _rows(trajectories)
    data = pd.DataFrame(
        {
            "id": ids.astype(np.int64),
            "frame": frames.astype(np.int64),
            "x": xyz[:, 0],
            "y": xyz[:, 1],
        }
    )
    return pedpy.TrajectoryData(data=data, frame_rate=trajectories.frame_rate)
