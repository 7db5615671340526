"""Read the points of a C3D file straight into a compact :class:`~crowdmocap.data.Capture`.

The header and parameters are parsed and validated by :mod:`crowdmocap.io.c3d_layout`;
the point block is then read in chunks of frames with numpy, in two passes: the first
finds which samples are valid (a one-byte mask per point and frame, 1/16 of a float
file), the second copies only the valid samples to their place in the fragment
blocks. No dense array of the whole file is ever built, so a long raw trial costs
about its valid samples in memory.

A sample is *missing* when its residual word is negative, a coordinate is not finite,
or it is exactly ``(0, 0, 0)``.
"""

from __future__ import annotations

import os
import struct
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from crowdmocap.data import Capture
from crowdmocap.errors import InputNotFoundError, InvalidFileError
from crowdmocap.io.c3d_layout import (
    BLOCK,
    PROCESSOR_DEC,
    PROCESSOR_MIPS,
    C3DLayout,
    decode_dec_float,
    parse_layout,
)
from crowdmocap.io.units import resolve_units, unit_factor

__all__ = ["NonFiniteSamplesWarning", "read_c3d", "read_c3d_layout"]


class NonFiniteSamplesWarning(UserWarning):
    """Samples marked valid hold infinite coordinates; they are read as missing."""


#: Bytes of the file decoded at once.
CHUNK_BYTES = 1 << 24


def open_checked(path: str | os.PathLike[str]) -> tuple[Path, int]:
    """Return the path of an existing regular file and its size in bytes.

    Raises
    ------
    InputNotFoundError
        When the file does not exist.
    InvalidFileError
        When the path is a folder or a special file.
    """
    path = Path(path)
    if not path.exists():
        raise InputNotFoundError(
            "Input file not found", path=str(path), hint="check the path and the file name"
        )
    if not path.is_file():
        raise InvalidFileError(
            "Expected a file, but got a folder or a special file",
            path=str(path),
            hint="give the path of a .c3d or .csv file",
        )
    return path, path.stat().st_size


def read_c3d_layout(path: str | os.PathLike[str]) -> C3DLayout:
    """Read and validate the header and parameters of a C3D file (no point data).

    Raises
    ------
    InputNotFoundError
        When the file does not exist.
    InvalidFileError
        When it is not a readable C3D file.
    """
    path, size = open_checked(path)
    try:
        with path.open("rb") as handle:
            head = handle.read(BLOCK)
            if len(head) < BLOCK:
                raise InvalidFileError(
                    f"Expected a C3D file of at least 512 bytes, but got {len(head)} bytes",
                    path=str(path),
                    hint="the file is empty or truncated; copy it again",
                )
            param_start = max(head[0] - 1, 0) * BLOCK
            # The parameter section is at most 255 blocks long.
            rest = handle.read(max(param_start + 256 * BLOCK - BLOCK, 0))
    except OSError as exc:
        raise InvalidFileError(
            f"Cannot read the file: {exc.strerror or exc}", path=str(path)
        ) from exc
    try:
        return parse_layout(head + rest, size, path=str(path))
    except InvalidFileError:
        raise
    except (struct.error, ValueError, IndexError, OverflowError) as exc:
        # parse_layout checks every offset; this is a safety net for what it missed.
        raise InvalidFileError(
            f"Unreadable C3D header or parameters ({type(exc).__name__}: {exc})",
            path=str(path),
            hint="the file is corrupted; export it again from the capture software",
        ) from exc


def _chunks(
    handle: object, layout: C3DLayout, frames_per_chunk: int
) -> Iterator[tuple[int, NDArray[Any]]]:
    """Yield ``(first frame, words (k, n_points, 4))`` chunks, decoded but not copied."""
    n, k_max = layout.n_points, frames_per_chunk
    frame_bytes, word = layout.frame_bytes, layout.word_bytes
    buffer = bytearray(k_max * frame_bytes)
    view = memoryview(buffer)
    read = handle.readinto  # type: ignore[attr-defined]
    handle.seek(layout.data_offset)  # type: ignore[attr-defined]
    frame = 0
    while frame < layout.n_frames:
        k = min(k_max, layout.n_frames - frame)
        got = read(view[: k * frame_bytes])
        if got != k * frame_bytes:
            raise InvalidFileError(
                f"Expected {layout.n_frames} frames, but the file ends in frame {frame + 1}",
                hint="the file is truncated; copy the complete file again",
            )
        if layout.processor == PROCESSOR_DEC and layout.is_float:
            raw = np.frombuffer(buffer, dtype=np.uint8, count=k * frame_bytes)
            points = raw.reshape(k, frame_bytes)[:, : layout.point_bytes]
            values: NDArray[Any] = decode_dec_float(np.ascontiguousarray(points)).reshape(k, n, 4)
        else:
            order = ">" if layout.processor == PROCESSOR_MIPS else "<"
            dtype = np.dtype(f"{order}f4" if layout.is_float else f"{order}i2")
            values = np.ndarray(
                shape=(k, n, 4),
                dtype=dtype,
                buffer=buffer,
                offset=0,
                strides=(frame_bytes, 4 * word, word),
            )
        yield frame, values
        frame += k


def _valid_samples(
    values: NDArray[Any],
) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[Any], int]:
    """``(points, frames, xyz, n_infinite)`` of the valid samples of a chunk, point-major.

    ``n_infinite`` counts the samples whose residual says valid but whose coordinates
    are infinite (corrupted data): they are read as missing, like NaN coordinates.

    The residual word is tested on every sample; coordinates are gathered (with one
    flat ``take``) and tested only where it is not negative: in a raw trial most
    samples are missing, so this is the cheap order.
    """
    with np.errstate(invalid="ignore"):
        candidate = values[..., 3] >= 0
    points, frames = np.nonzero(np.ascontiguousarray(candidate.T))
    word = values.itemsize
    flat = (
        np.ndarray(
            shape=(values.strides[0] // word * (values.shape[0] - 1) + 4 * values.shape[1],),
            dtype=values.dtype,
            buffer=values.base if values.base is not None else values,
        )
        if values.size
        else values.reshape(-1)
    )
    first = frames * (values.strides[0] // word) + points * (values.strides[1] // word)
    xyz = np.take(flat, first[:, None] + np.arange(3))
    x, y, z = xyz[:, 0], xyz[:, 1], xyz[:, 2]
    finite = np.isfinite(x) & np.isfinite(y) & np.isfinite(z)
    keep = ((x != 0) | (y != 0) | (z != 0)) & finite
    # NaN is a common way of writing a missing sample; an infinity is corrupted data.
    infinite = np.count_nonzero(np.isinf(x) | np.isinf(y) | np.isinf(z))
    return points[keep], frames[keep], xyz[keep], int(infinite)


def read_c3d(path: str | os.PathLike[str], *, units: str | None = None) -> Capture:
    """Read the points of a C3D file.

    Parameters
    ----------
    path
        The ``.c3d`` file (opened read-only).
    units
        Length unit of the file's coordinates, overriding ``POINT:UNITS``.

    Returns
    -------
    capture
        Samples in metres, one fragment per maximal run of valid samples of a point,
        fragments in point-major order sorted by start; frame rate from ``POINT:RATE``
        (or the header), ``first_frame`` from the header, ``software`` from
        ``MANUFACTURER:SOFTWARE`` (or ``COMPANY``) when present.

    Raises
    ------
    InputNotFoundError
        When the file does not exist.
    InvalidFileError
        When it is not a C3D file, or is corrupted or truncated.

    Warns
    -----
    UnitsWarning
        When the file gives no known unit and ``units`` is not given (mm is assumed).
    NonFiniteSamplesWarning
        When samples marked valid hold infinite coordinates (read as missing; NaN
        coordinates are a usual way of writing a missing sample and are not reported).
    """
    layout = read_c3d_layout(path)
    name = str(path)
    chosen = resolve_units(layout.text("POINT:UNITS"), units, path=name)
    factor = unit_factor(chosen) * layout.scale
    n_frames, n_points = layout.n_frames, layout.n_points
    frames_per_chunk = max(1, min(CHUNK_BYTES // max(layout.frame_bytes, 1), max(n_frames, 1)))
    # One pass over the file keeps each chunk's valid samples compactly (in the file's
    # number type) with their point, frame and the point's count before the chunk; their
    # place in the point-major fragment blocks is known once every point's count is.
    parts: list[tuple[NDArray[Any], NDArray[Any], NDArray[Any], NDArray[np.int64]]] = []
    seen = np.zeros(n_points, dtype=np.int64)
    n_infinite = 0
    try:
        with Path(path).open("rb") as handle:
            if n_points and n_frames:
                for frame, values in _chunks(handle, layout, frames_per_chunk):
                    points, frames, xyz, bad = _valid_samples(values)
                    n_infinite += bad
                    in_chunk = np.bincount(points, minlength=n_points).astype(np.int64)
                    parts.append(
                        (frames.astype(np.int32) + np.int32(frame), xyz, seen.copy(), in_chunk)
                    )
                    seen += in_chunk
    except InvalidFileError as exc:
        raise InvalidFileError(exc.message, path=name, hint=exc.hint) from exc
    except OSError as exc:
        raise InvalidFileError(f"Cannot read the file: {exc.strerror or exc}", path=name) from exc
    if n_infinite:
        warnings.warn(
            f"{name}: {n_infinite} samples marked valid have infinite coordinates "
            "(corrupted data); they are read as missing",
            NonFiniteSamplesWarning,
            stacklevel=2,
        )
    base = np.concatenate(([0], np.cumsum(seen)))
    n_samples = int(base[-1])
    samples = np.empty((n_samples, 3), dtype=np.float64)
    sample_frame = np.empty(n_samples, dtype=np.int64)
    while parts:
        frames_abs, xyz, before, in_chunk = parts.pop()
        first = np.cumsum(in_chunk) - in_chunk
        dest = np.repeat(base[:-1] + before - first, in_chunk) + np.arange(frames_abs.size)
        samples[dest] = np.asarray(xyz, dtype=np.float64) * factor
        sample_frame[dest] = frames_abs
        del frames_abs, xyz, dest
    # A fragment starts where a point's block starts or a frame is skipped.
    new = np.ones(n_samples, dtype=bool)
    np.not_equal(sample_frame[1:], sample_frame[:-1] + 1, out=new[1:])
    new[base[:-1][seen > 0]] = True
    starts = np.flatnonzero(new)
    point = np.searchsorted(base, starts, side="right") - 1
    start = sample_frame[starts]
    offset = np.concatenate((starts, [n_samples])).astype(np.int64)
    del sample_frame, new
    software = layout.text("MANUFACTURER:SOFTWARE") or layout.text("MANUFACTURER:COMPANY")
    return Capture(
        frame_rate=layout.frame_rate,
        n_frames=n_frames,
        labels=layout.labels(),
        fragment_point=point,
        fragment_start=start,
        fragment_offset=offset,
        samples=samples,
        first_frame=layout.first_frame,
        units=chosen,
        software=software,
        source=name,
    )
