"""Validated parsing of a C3D file's header and parameter section.

Everything here works on bytes already in memory and checks every offset against the
buffer before using it, so a corrupted file gives :class:`~crowdmocap.errors.InvalidFileError`
rather than an exception from deep inside a library (or a crash of the process, which
a lenient C++ reader can do on the same files). The point block itself is decoded by
:mod:`crowdmocap.io.c3d_reader`.

Processor types (byte 4 of the parameter section): 84 Intel (little-endian integers,
IEEE floats), 85 DEC (little-endian integers, VAX F floats), 86 MIPS/SGI (big-endian).
"""

from __future__ import annotations

import struct
import warnings
from dataclasses import dataclass
from typing import Final

import numpy as np
from numpy.typing import NDArray

from crowdmocap.errors import InvalidFileError

__all__ = [
    "PROCESSOR_DEC",
    "PROCESSOR_INTEL",
    "PROCESSOR_MIPS",
    "C3DLayout",
    "Parameter",
    "TruncatedDataWarning",
    "decode_dec_float",
    "parse_layout",
]

PROCESSOR_INTEL: Final = 84
PROCESSOR_DEC: Final = 85
PROCESSOR_MIPS: Final = 86
C3D_MAGIC: Final = 0x50
BLOCK: Final = 512
#: Data types of parameters: -1 char, 1 byte, 2 int16, 4 float32.
PARAM_TYPES: Final = (-1, 1, 2, 4)


def decode_dec_float(raw: NDArray[np.uint8] | bytes) -> NDArray[np.float64]:
    """Decode 32-bit DEC (VAX F) floats to float64, exactly.

    Parameters
    ----------
    raw
        Bytes, a multiple of 4 long, as stored in a DEC-processor C3D file (two
        little-endian 16-bit words per value: sign, exponent and high mantissa first).

    Returns
    -------
    values
        ``(len(raw) // 4,)`` float64; exponent 0 gives 0 (DEC has no denormals).
    """
    words = np.frombuffer(bytes(raw) if isinstance(raw, bytes) else raw, dtype="<u2")
    high = words[0::2].astype(np.uint32)
    low = words[1::2].astype(np.uint32)
    sign = np.where(high & 0x8000, -1.0, 1.0)
    exponent = ((high >> 7) & 0xFF).astype(np.int64)
    mantissa = ((high & 0x7F) << 16) | low
    fraction = 0.5 + mantissa.astype(np.float64) / float(1 << 24)
    value = sign * np.ldexp(fraction, exponent - 128)
    return np.where(exponent == 0, 0.0, value)


@dataclass(frozen=True)
class Parameter:
    """One C3D parameter: raw data and how to read it.

    Parameters
    ----------
    name
        ``GROUP:NAME`` upper case.
    dtype
        -1 char, 1 byte, 2 int16, 4 float.
    dims
        Dimensions as stored (first dimension fastest).
    data
        Raw bytes of the data.
    processor
        Processor type of the file (for endianness and float format).
    """

    name: str
    dtype: int
    dims: tuple[int, ...]
    data: bytes
    processor: int

    def numbers(self) -> NDArray[np.float64]:
        """Return the values as float64 (chars are parsed as one number when possible)."""
        if self.dtype == 4:
            if self.processor == PROCESSOR_DEC:
                return decode_dec_float(self.data)
            order = ">" if self.processor == PROCESSOR_MIPS else "<"
            return np.frombuffer(self.data, dtype=f"{order}f4").astype(np.float64)
        if self.dtype == 2:
            order = ">" if self.processor == PROCESSOR_MIPS else "<"
            return np.frombuffer(self.data, dtype=f"{order}i2").astype(np.float64)
        if self.dtype == 1:
            return np.frombuffer(self.data, dtype=np.int8).astype(np.float64)
        try:
            return np.array([float(self.string())])
        except ValueError:
            return np.zeros(0)

    def unsigned(self) -> NDArray[np.float64]:
        """Return integer values read as unsigned (counts above 32767 are common)."""
        if self.dtype == 2:
            order = ">" if self.processor == PROCESSOR_MIPS else "<"
            return np.frombuffer(self.data, dtype=f"{order}u2").astype(np.float64)
        if self.dtype == 1:
            return np.frombuffer(self.data, dtype=np.uint8).astype(np.float64)
        return self.numbers()

    def number(self) -> float | None:
        """Return the first value as a float, or None when there is none."""
        values = self.numbers()
        return float(values[0]) if values.size else None

    def strings(self) -> list[str]:
        """Return a char array as a list of strings, trailing blanks removed."""
        if self.dtype != -1:
            return []
        if len(self.dims) <= 1:
            return [_decode_text(self.data)]
        width = self.dims[0]
        if width <= 0:
            return []
        count = len(self.data) // width
        return [_decode_text(self.data[i * width : (i + 1) * width]) for i in range(count)]

    def string(self) -> str:
        """Return a char parameter as one string (all elements joined by blanks)."""
        return " ".join(s for s in self.strings() if s).strip()


def _decode_text(raw: bytes) -> str:
    raw = raw.split(b"\x00", 1)[0]
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        text = raw.decode("latin-1")
    return text.strip()


class TruncatedDataWarning(UserWarning):
    """A C3D file declares more frames than it stores (but ends on a whole frame)."""


@dataclass(frozen=True)
class C3DLayout:
    """Everything needed to decode the point block of a C3D file.

    Parameters
    ----------
    processor
        84 Intel, 85 DEC or 86 MIPS.
    n_points
        Points per frame.
    analog_words
        Analog values stored per frame after the points (skipped).
    is_float
        Float storage (scale < 0) or 16-bit integers.
    scale
        Absolute scale of integer coordinates (1.0 for floats).
    data_offset
        Byte offset of the first frame.
    n_frames
        Frames stored (declared, checked against the file size).
    frame_rate
        Point frame rate in Hz.
    first_frame
        Header first frame.
    parameters
        Every parameter by ``GROUP:NAME``.
    """

    processor: int
    n_points: int
    analog_words: int
    is_float: bool
    scale: float
    data_offset: int
    n_frames: int
    frame_rate: float
    first_frame: int
    parameters: dict[str, Parameter]

    @property
    def word_bytes(self) -> int:
        """Bytes per stored word (4 for floats, 2 for integers)."""
        return 4 if self.is_float else 2

    @property
    def point_bytes(self) -> int:
        """Bytes of point data per frame."""
        return 4 * self.n_points * self.word_bytes

    @property
    def frame_bytes(self) -> int:
        """Bytes per frame, analog samples included."""
        return self.point_bytes + self.analog_words * self.word_bytes

    def get(self, name: str) -> Parameter | None:
        """Return parameter ``GROUP:NAME`` or None."""
        return self.parameters.get(name.upper())

    def text(self, name: str) -> str | None:
        """Return a char parameter as text, or None when absent or empty."""
        param = self.get(name)
        if param is None:
            return None
        text = param.string()
        return text or None

    def labels(self) -> tuple[str, ...]:
        """Point labels from ``POINT:LABELS``, ``LABELS2``, ``LABELS3``...

        Missing labels (fewer stored than points) are empty strings.
        """
        labels: list[str] = []
        index = 1
        while len(labels) < self.n_points:
            param = self.get("POINT:LABELS" if index == 1 else f"POINT:LABELS{index}")
            if param is None:
                break
            labels.extend(param.strings())
            index += 1
        labels = labels[: self.n_points]
        labels.extend([""] * (self.n_points - len(labels)))
        return tuple(labels)


def _fail(message: str, path: str | None, hint: str | None = None) -> InvalidFileError:
    return InvalidFileError(
        message,
        path=path,
        hint=hint
        or "the file is corrupted or not a C3D file; export it again from the capture software",
    )


def _parse_parameters(
    buffer: bytes, start: int, processor: int, path: str | None
) -> dict[str, Parameter]:
    """Parse the parameter records in ``buffer[start:]`` (section header excluded)."""
    order = ">" if processor == PROCESSOR_MIPS else "<"
    end = len(buffer)
    groups: dict[int, str] = {}
    pending: list[tuple[int, str, int, tuple[int, ...], bytes]] = []
    pos = start
    while pos + 2 <= end:
        n_chars, group_id = struct.unpack_from("bb", buffer, pos)
        if n_chars == 0 or group_id == 0:
            break
        name_end = pos + 2 + abs(n_chars)
        if name_end + 2 > end:
            raise _fail(f"Parameter record at byte {pos} runs past the parameter section", path)
        name = _decode_text(buffer[pos + 2 : name_end]).upper()
        (offset,) = struct.unpack_from(f"{order}h", buffer, name_end)
        body = name_end + 2
        next_pos = end if offset == 0 else name_end + offset
        # An offset outside the section ends the parsing after this record (as the c3d
        # package does); the record itself must still fit in the section.
        last = offset <= 0 or next_pos > end or offset < 2
        if group_id < 0:
            groups.setdefault(-group_id, name)
        else:
            if body + 2 > end:
                raise _fail(f"Parameter {name!r} is truncated", path)
            dtype, n_dims = struct.unpack_from("bB", buffer, body)
            if dtype not in PARAM_TYPES:
                raise _fail(
                    f"Expected parameter {name!r} of type -1, 1, 2 or 4, but got {dtype}", path
                )
            dims_end = body + 2 + n_dims
            if dims_end > end:
                raise _fail(f"Parameter {name!r} is truncated", path)
            dims = tuple(buffer[body + 2 : dims_end])
            size = abs(dtype) * int(np.prod(dims, dtype=np.int64)) if n_dims else abs(dtype)
            if dims_end + size > end:
                raise _fail(
                    f"Expected parameter {name!r} to hold {size} bytes inside the parameter "
                    "section, but it runs past its end",
                    path,
                )
            pending.append((group_id, name, dtype, dims, buffer[dims_end : dims_end + size]))
        if last:
            break
        pos = next_pos
    parameters: dict[str, Parameter] = {}
    for group_id, name, dtype, dims, data in pending:
        key = f"{groups.get(group_id, f'GROUP{group_id}')}:{name}"
        parameters.setdefault(key, Parameter(key, dtype, dims, data, processor))
    return parameters


def _parameter_frame_counts(parameters: dict[str, Parameter]) -> list[int]:
    """Frame counts written in parameters (for files beyond the header's 65535 frames)."""
    counts: list[int] = []
    end = parameters.get("TRIAL:ACTUAL_END_FIELD")
    begin = parameters.get("TRIAL:ACTUAL_START_FIELD")
    if end is not None and begin is not None:
        stop_words, start_words = end.unsigned(), begin.unsigned()
        if stop_words.size >= 2 and start_words.size >= 2:
            stop = int(stop_words[0]) + int(stop_words[1]) * 65536
            start = int(start_words[0]) + int(start_words[1]) * 65536
            counts.append(stop - start + 1)
    for name in ("POINT:LONG_FRAMES", "POINT:FRAMES"):
        param = parameters.get(name)
        if param is not None:
            values = param.unsigned() if param.dtype == 2 else param.numbers()
            if values.size and np.isfinite(values[0]) and 0 <= values[0] < 2**31:
                counts.append(int(values[0]))
    return counts


def parse_layout(buffer: bytes, file_size: int, *, path: str | None = None) -> C3DLayout:
    """Parse and validate a C3D header and parameter section.

    Parameters
    ----------
    buffer
        The file's bytes up to at least the end of the parameter section (the whole
        file for small files).
    file_size
        Size of the whole file in bytes, to check the data block against.
    path
        File name for error messages.

    Returns
    -------
    layout
        How to decode the point block.

    Raises
    ------
    InvalidFileError
        When the bytes are not a consistent C3D file.
    """
    if file_size < BLOCK or len(buffer) < BLOCK:
        raise _fail(f"Expected a C3D file of at least 512 bytes, but got {file_size} bytes", path)
    param_block, magic = buffer[0], buffer[1]
    if magic != C3D_MAGIC:
        raise _fail(
            f"Expected the C3D signature 0x50 in byte 2, but got {magic:#04x}: not a C3D file",
            path,
        )
    param_start = (param_block - 1) * BLOCK
    if param_block < 1 or param_start + 4 > len(buffer):
        raise _fail(
            f"Expected the parameter section in the file, but it starts at block {param_block}",
            path,
        )
    n_param_blocks = buffer[param_start + 2]
    processor = buffer[param_start + 3]
    if processor not in (PROCESSOR_INTEL, PROCESSOR_DEC, PROCESSOR_MIPS):
        raise _fail(
            f"Expected processor type 84 (Intel), 85 (DEC) or 86 (MIPS), but got {processor}",
            path,
        )
    order = ">" if processor == PROCESSOR_MIPS else "<"
    words = struct.unpack_from(f"{order}HHHHH", buffer, 2)
    header_points, header_analog, header_first, header_last, _max_gap = words
    (header_analog_per_frame,) = struct.unpack_from(f"{order}H", buffer, 18)
    if processor == PROCESSOR_DEC:
        header_scale, header_rate = decode_dec_float(buffer[12:16] + buffer[20:24])
    else:
        header_scale, header_rate = (
            struct.unpack_from(f"{order}f", buffer, 12)[0],
            (struct.unpack_from(f"{order}f", buffer, 20)[0]),
        )
    (header_data_block,) = struct.unpack_from(f"{order}H", buffer, 16)
    data_offset = (header_data_block - 1) * BLOCK
    # Some writers understate the number of parameter blocks: the parameters run up to
    # the data block.
    param_end = min(max(param_start + max(n_param_blocks, 1) * BLOCK, data_offset), len(buffer))
    parameters = _parse_parameters(buffer[:param_end], param_start + 4, processor, path)

    def number(name: str) -> float | None:
        param = parameters.get(name)
        value = param.number() if param is not None else None
        return value if value is not None and np.isfinite(value) else None

    used = parameters.get("POINT:USED")
    used_values = used.unsigned() if used is not None else np.zeros(0)
    point_counts = [int(used_values[0])] if used_values.size else []
    if int(header_points) not in point_counts:
        point_counts.append(int(header_points))

    scale = number("POINT:SCALE")
    if scale is None or scale == 0:
        scale = float(header_scale)
    if not np.isfinite(scale) or scale == 0:
        raise _fail(f"Expected a non-zero POINT:SCALE, but got {scale}", path)
    is_float = scale < 0
    word = 4 if is_float else 2

    rate = number("POINT:RATE")
    if rate is None or rate <= 0:
        rate = float(header_rate)
    if not np.isfinite(rate) or rate <= 0:
        raise _fail(
            f"Expected a positive frame rate in POINT:RATE or the header, but got {rate}",
            path,
            hint="the file does not say its frame rate; export it again with the rate set",
        )

    if header_data_block < 2 or data_offset > file_size or data_offset < param_start + 4:
        raise _fail(
            f"Expected the data block after the parameters and inside the file, but the "
            f"header says block {header_data_block}",
            path,
        )
    available_bytes = file_size - data_offset

    # Analog values per frame: the header's total (as ezc3d reads it), or ANALOG:USED times
    # the analog samples per frame when only that fits the file.
    analog_counts = [int(header_analog)]
    analog_used = parameters.get("ANALOG:USED")
    analog_rate = number("ANALOG:RATE")
    if (
        analog_used is not None
        and analog_used.unsigned().size
        and analog_rate
        and 0 < analog_rate / rate < 1e9
    ):
        per_frame = round(analog_rate / rate)
        analog_counts.append(int(analog_used.unsigned()[0]) * per_frame)
    if header_analog_per_frame:
        analog_counts.append(int(header_analog) * int(header_analog_per_frame))

    first = int(header_first)
    header_count = max(int(header_last) - max(first, 1) + 1, 0)
    counts = [header_count, *_parameter_frame_counts(parameters)]

    def fits(n_frames: int, n_points: int, analog: int) -> bool:
        return n_frames * (4 * n_points + analog) * word <= available_bytes

    # POINT:USED and the header may disagree, and writers differ on whether the header's
    # analog count is per frame or per analog sample: take the reading under which the
    # declared frames fill the file most exactly (POINT:USED and the header's total first).
    n_points, analog_words = point_counts[0], analog_counts[0]
    leftover = [
        (available_bytes - header_count * (4 * points + analog) * word, rank, points, analog)
        for rank, (points, analog) in enumerate(
            (points, analog) for points in point_counts for analog in analog_counts
        )
        if fits(header_count, points, analog)
    ]
    if leftover and header_count > 0:
        _, _, n_points, analog_words = min(leftover)
    frame_bytes = (4 * n_points + analog_words) * word
    n_frames = header_count
    for count in counts[1:]:
        if count > n_frames and fits(count, n_points, analog_words):
            n_frames = count
    if frame_bytes and n_frames * frame_bytes > available_bytes:
        held = available_bytes // frame_bytes
        # Writers that declare more frames than they store either stop right after a
        # whole frame without padding (Optotrak) or store one frame less and pad to a
        # whole block (Dance.c3d); a file cut anywhere else, or at a block boundary, is
        # truncated.
        whole = held > 0 and (
            (available_bytes % frame_bytes == 0 and file_size % BLOCK != 0)
            or (held == n_frames - 1 and file_size % BLOCK == 0)
        )
        if not whole:
            raise _fail(
                f"Expected {n_frames} frames of {frame_bytes} bytes from byte {data_offset}, "
                f"but the file holds {available_bytes / frame_bytes:.2f}: it is truncated",
                path,
                hint="copy the complete file again from the capture software",
            )
        warnings.warn(
            f"{path or 'the file'} declares {n_frames} frames but holds {held}; reading {held}",
            TruncatedDataWarning,
            stacklevel=4,
        )
        n_frames = held
    return C3DLayout(
        processor=processor,
        n_points=n_points,
        analog_words=analog_words,
        is_float=is_float,
        scale=abs(scale) if not is_float else 1.0,
        data_offset=data_offset,
        n_frames=n_frames,
        frame_rate=float(rate),
        first_frame=first,
        parameters=parameters,
    )
