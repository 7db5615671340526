"""Read any supported capture file, and describe it (``crowdmocap inspect``)."""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any, Final

from crowdmocap.data import Capture
from crowdmocap.errors import InvalidFileError
from crowdmocap.io.c3d_reader import open_checked, read_c3d
from crowdmocap.io.nexus_csv import read_nexus_csv

__all__ = [
    "INSPECT_KEYS",
    "inspect_capture",
    "is_labeled_name",
    "is_unlabeled_name",
    "read_capture",
]

#: Keys of ``inspect --json``, in order.
INSPECT_KEYS: Final = (
    "n_points",
    "n_frames",
    "frame_rate",
    "units",
    "first_frame",
    "n_labeled",
    "n_unlabeled",
    "n_fragments",
    "valid_share",
    "software",
)

_UNLABELED: Final = re.compile(r"^(\*\d+|U\d+|unlabeled[ _-]?\d*)$", re.IGNORECASE)


def is_unlabeled_name(label: str) -> bool:
    """Return True for the names software gives unlabeled trajectories.

    ``*12`` (Vicon), ``U7`` (Qualisys), ``Unlabeled 3`` and the empty label.
    """
    text = str(label).strip()
    return not text or bool(_UNLABELED.match(text))


def is_labeled_name(label: str) -> bool:
    """Return True for a ``<subject>:<marker>`` label (both parts non-empty)."""
    text = str(label).strip()
    if is_unlabeled_name(text) or ":" not in text:
        return False
    subject, _, marker = text.rpartition(":")
    return bool(subject.strip()) and bool(marker.strip()) and not is_unlabeled_name(marker)


def _is_c3d(path: Path) -> bool:
    with path.open("rb") as handle:
        head = handle.read(2)
    return len(head) == 2 and head[1] == 0x50


def read_capture(path: str | os.PathLike[str], *, units: str | None = None) -> Capture:
    """Read a C3D file or a Vicon Nexus trajectories CSV export.

    The format is recognised by content (the C3D signature byte), then by extension.

    Parameters
    ----------
    path
        The input file (opened read-only).
    units
        Unit of the file's coordinates (``"mm"``, ``"cm"``, ``"m"``), overriding the
        file's own.

    Returns
    -------
    capture
        Samples in metres.

    Raises
    ------
    InputNotFoundError
        When the file does not exist.
    InvalidFileError
        When it is corrupted, truncated, or neither format.
    """
    file, _ = open_checked(path)
    try:
        c3d = _is_c3d(file)
    except OSError as exc:
        raise InvalidFileError(
            f"Cannot read the file: {exc.strerror or exc}", path=str(path)
        ) from exc
    if c3d or file.suffix.lower() == ".c3d":
        return read_c3d(file, units=units)
    return read_nexus_csv(file, units=units)


def inspect_capture(path: str | os.PathLike[str], *, units: str | None = None) -> dict[str, Any]:
    """Describe a capture file with the keys of ``crowdmocap inspect --json``.

    Returns
    -------
    facts
        ``n_points``, ``n_frames``, ``frame_rate``, ``units``, ``first_frame``,
        ``n_labeled`` (``<subject>:<marker>`` labels), ``n_unlabeled`` (``*12``,
        ``U7``, empty), ``n_fragments``, ``valid_share`` (valid samples over points x
        frames) and ``software`` (None when the file does not say).
    """
    capture = read_capture(path, units=units)
    cells = capture.n_points * capture.n_frames
    return {
        "n_points": capture.n_points,
        "n_frames": capture.n_frames,
        "frame_rate": capture.frame_rate,
        "units": capture.units,
        "first_frame": capture.first_frame,
        "n_labeled": sum(is_labeled_name(label) for label in capture.labels),
        "n_unlabeled": sum(is_unlabeled_name(label) for label in capture.labels),
        "n_fragments": capture.n_fragments,
        "valid_share": capture.n_samples / cells if cells else 0.0,
        "software": capture.software,
    }
