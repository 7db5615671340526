"""Write a :class:`~crowdmocap.data.Capture` as a float-storage, Intel C3D file.

The point block is written frame chunk by frame chunk straight from the compact
fragments, so a long raw trial never needs a dense array in memory. Missing samples
are written as Vicon writes them: coordinates 0 and residual -1; valid samples have
residual 0.
"""

from __future__ import annotations

import os
import struct
from pathlib import Path

import numpy as np

from crowdmocap.data import Capture
from crowdmocap.errors import InvalidDataError
from crowdmocap.io.c3d_layout import BLOCK, C3D_MAGIC, PROCESSOR_INTEL
from crowdmocap.io.units import unit_factor

__all__ = ["write_c3d"]

#: Frames written at once (bounded memory: n_points x 16 bytes per frame).
_CHUNK_VALUES = 1 << 22


def _param(group_id: int, name: str, dtype: int, dims: tuple[int, ...], data: bytes) -> bytes:
    encoded = name.upper().encode("ascii")
    body = struct.pack("<bB", dtype, len(dims)) + bytes(dims) + data + b"\x00"
    return (
        struct.pack("<bb", len(encoded), group_id)
        + encoded
        + struct.pack("<h", len(body) + 2)
        + body
    )


def _group(group_id: int, name: str) -> bytes:
    encoded = name.upper().encode("ascii")
    return struct.pack("<bb", len(encoded), -group_id) + encoded + struct.pack("<hB", 3, 0)


def _int(group_id: int, name: str, value: int) -> bytes:
    return _param(group_id, name, 2, (), struct.pack("<H", value))


def _float(group_id: int, name: str, value: float) -> bytes:
    return _param(group_id, name, 4, (), struct.pack("<f", value))


def _text(group_id: int, name: str, text: str) -> bytes:
    data = text.encode("utf-8")
    return _param(group_id, name, -1, (len(data),), data)


def _texts(group_id: int, name: str, texts: list[str]) -> bytes:
    encoded = [t.encode("utf-8") for t in texts]
    width = max([len(e) for e in encoded] + [1])
    if width > 255 or len(encoded) > 255:
        raise InvalidDataError(
            f"Expected at most 255 labels of at most 255 bytes in {name}, but got "
            f"{len(encoded)} labels up to {width} bytes.",
            hint="shorten the labels",
        )
    data = b"".join(e.ljust(width) for e in encoded)
    return _param(group_id, name, -1, (width, len(encoded)), data)


def _parameters(
    labels: list[str], n_frames: int, rate: float, units: str, data_block: int, software: str
) -> bytes:
    n_points = len(labels)
    records = [_group(1, "POINT")]
    records += [
        _int(1, "USED", n_points),
        _float(1, "SCALE", -1.0),
        _float(1, "RATE", rate),
        _int(1, "DATA_START", data_block),
        _int(1, "FRAMES", min(n_frames, 65535)),
        _float(1, "LONG_FRAMES", float(n_frames)),
        _text(1, "UNITS", units),
    ]
    for index in range(max(1, (n_points + 254) // 255)):
        chunk = labels[index * 255 : (index + 1) * 255]
        suffix = "" if index == 0 else str(index + 1)
        records.append(_texts(1, f"LABELS{suffix}", chunk))
        records.append(_texts(1, f"DESCRIPTIONS{suffix}", [""] * len(chunk)))
    records += [_group(2, "ANALOG"), _int(2, "USED", 0), _float(2, "RATE", rate)]
    records += [_group(3, "MANUFACTURER"), _text(3, "SOFTWARE", software)]
    return b"".join(records)


def write_c3d(
    path: str | os.PathLike[str],
    capture: Capture,
    *,
    units: str = "mm",
    labels: tuple[str, ...] | list[str] | None = None,
) -> None:
    """Write a capture as a C3D file (float storage, Intel, no analog data).

    Parameters
    ----------
    path
        File to write (replaced if it exists).
    capture
        The capture; its samples are metres.
    units
        Unit of the coordinates in the file: ``"mm"``, ``"cm"`` or ``"m"``.
    labels
        Point labels, default ``capture.labels``; beyond 255 points they continue in
        ``POINT:LABELS2``, ``LABELS3``...

    Raises
    ------
    InvalidDataError
        For unknown units, a wrong number of labels, or a capture too long for a
        C3D header (first frame + frames above 65535 is written in
        ``POINT:LONG_FRAMES``; the header keeps 65535).
    """
    scale = 1.0 / unit_factor(units)
    labels = list(capture.labels if labels is None else labels)
    if len(labels) != capture.n_points:
        raise InvalidDataError(
            f"Expected {capture.n_points} labels, but got {len(labels)}.",
            hint="give one label per point",
        )
    n_frames, n_points = capture.n_frames, capture.n_points
    if n_points > 65535:
        raise InvalidDataError(
            f"Expected at most 65535 points in a C3D file, but got {n_points}.",
            hint="split the capture into several files",
        )
    first = int(capture.first_frame)
    if not 0 <= first <= 65535:
        raise InvalidDataError(f"Expected a first frame in 0..65535, but got {first}.")
    last = min(first + n_frames - 1, 65535) if n_frames else max(first, 1) - 1
    software = capture.software or "crowdmocap"
    # The parameter size depends on DATA_START only through its value: compute twice.
    params = _parameters(labels, n_frames, capture.frame_rate, units, 2, software)
    n_blocks = (4 + len(params) + BLOCK - 1) // BLOCK
    if n_blocks > 255:
        raise InvalidDataError(
            f"Expected the parameters to fit in 255 blocks, but they need {n_blocks}.",
            hint="write fewer points",
        )
    data_block = 2 + n_blocks
    params = _parameters(labels, n_frames, capture.frame_rate, units, data_block, software)
    header = struct.pack(
        "<BBHHHHHfHHf",
        2,
        C3D_MAGIC,
        n_points,
        0,
        first,
        last,
        0,
        -1.0,
        data_block,
        1,  # analog samples per frame: ANALOG:RATE / POINT:RATE, as the c3d package checks
        capture.frame_rate,
    ).ljust(BLOCK, b"\x00")
    section = (struct.pack("<BBBB", 1, C3D_MAGIC, n_blocks, PROCESSOR_INTEL) + params).ljust(
        n_blocks * BLOCK, b"\x00"
    )
    frame_of_sample = capture.sample_frame()
    point_of_sample = capture.fragment_point[capture.sample_fragment()]
    order = np.argsort(frame_of_sample, kind="stable")
    sorted_frames = frame_of_sample[order]
    chunk = max(1, _CHUNK_VALUES // max(4 * n_points, 1))
    with Path(path).open("wb") as handle:
        handle.write(header)
        handle.write(section)
        for begin in range(0, n_frames, chunk):
            end = min(begin + chunk, n_frames)
            block = np.zeros((end - begin, n_points, 4), dtype="<f4")
            block[..., 3] = -1.0
            lo, hi = np.searchsorted(sorted_frames, [begin, end])
            rows = order[lo:hi]
            frames = frame_of_sample[rows] - begin
            points = point_of_sample[rows]
            block[frames, points, :3] = capture.samples[rows] * scale
            block[frames, points, 3] = 0.0
            handle.write(block.data)
        size = handle.tell()
        if size % BLOCK:
            handle.write(b"\x00" * (BLOCK - size % BLOCK))
