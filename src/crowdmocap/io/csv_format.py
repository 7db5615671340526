"""Vectorised CSV formatting: whole columns to bytes with numpy, no per-row Python.

Python's per-value formatting costs about a microsecond a field, which is seconds for
the millions of rows of a long crowd trial. Here each column is rendered into a
fixed-width matrix of ASCII (UTF-8) bytes, padded with NUL bytes (leading zeros, short
names and empty cells); the matrices are joined side by side and the padding is
dropped in one step, which leaves variable-width fields without any Python loop over
rows. Floats use fixed-point notation with a given number of decimals, as ``%.6f``
would write them except at exact ties and for negative zero: the value is multiplied by
``10**decimals`` in floating point and that product rounded half to even (``%.6f``
rounds the exact binary value), and values that round to zero have no sign; non-finite
floats are empty cells.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from crowdmocap.errors import InvalidDataError

__all__ = ["Column", "float_column", "format_rows", "int_column", "take_rows", "text_column"]

#: A rendered column: ``(n, width)`` uint8 bytes, NUL where nothing is written.
Column = NDArray[np.uint8]

_PAD = 0
_GROUP = 4
#: ``_QUADS[k]`` is the four ASCII digits of ``k`` (``0000`` to ``9999``).
_QUADS = (
    np.arange(10**_GROUP)[:, None] // 10 ** np.arange(_GROUP - 1, -1, -1) % 10 + ord("0")
).astype(np.uint8)
#: The same digits, each row as one 4-byte word: gathering words is about 2.5 times as
#: fast as gathering rows of bytes.
_QUAD_WORDS = _QUADS.view(np.uint32).ravel()
#: Scaled magnitudes from here on are formatted by :func:`numpy.char.mod` (int64 limit).
_SCALED_LIMIT = 10**18
_MAX_DECIMALS = 12


def _zero_filled(out: NDArray[np.uint8], q: NDArray[np.int64]) -> None:
    """Write the last ``out.shape[1]`` decimal digits of ``q >= 0`` (zero-filled) into ``out``."""
    rest = q
    stop = out.shape[1]
    while stop > 0:
        start = max(0, stop - _GROUP)
        rest, quad = np.divmod(rest, 10**_GROUP)
        digits = _QUAD_WORDS[quad].view(np.uint8).reshape(-1, _GROUP)
        out[:, start:stop] = digits[:, _GROUP - (stop - start) :]
        stop = start


def _signed_digits(q: NDArray[np.int64], negative: NDArray[np.bool_], extra: int) -> Column:
    """A sign byte and the digits of ``q >= 0``, then ``extra`` bytes left to the caller."""
    top = int(q.max()) if q.size else 0
    width = len(str(top))
    out = np.empty((q.size, 1 + width + extra), dtype=np.uint8)
    out[:, 0] = np.where(negative, np.uint8(ord("-")), np.uint8(_PAD))
    _zero_filled(out[:, 1 : 1 + width], q)
    # Leading zeros are padding, except the units digit.
    for column in range(width - 1):
        out[q < 10 ** (width - 1 - column), 1 + column] = _PAD
    return out


def int_column(values: NDArray[np.integer]) -> Column:
    """Render integers."""
    values = np.asarray(values, dtype=np.int64).ravel()
    return _signed_digits(np.abs(values), values < 0, 0)


def float_column(values: NDArray[np.floating], *, decimals: int = 6) -> Column:
    """Render floats in fixed-point notation; NaN and infinities give empty cells.

    Parameters
    ----------
    values
        ``(n,)`` numbers.
    decimals
        Digits after the decimal point, 0 to 12 (0 writes integers without a point).
        Negative values that round to zero are written without a sign.

    Returns
    -------
    Column
        The rendered cells.
    """
    if not 0 <= decimals <= _MAX_DECIMALS:
        raise InvalidDataError(f"Expected 0 <= decimals <= {_MAX_DECIMALS}, but got {decimals}.")
    values = np.asarray(values, dtype=np.float64).ravel()
    finite = np.isfinite(values)
    scale = 10**decimals
    if np.any((np.abs(values) >= _SCALED_LIMIT / scale) & finite):
        text = np.char.mod(f"%.{decimals}f", np.where(finite, values, 0.0)).astype("S")
        matrix = text.view(np.uint8).reshape(values.size, -1).copy()
        matrix[~finite] = _PAD
        return matrix
    q = np.rint(np.abs(np.where(finite, values, 0.0)) * scale).astype(np.int64)
    point = 1 + decimals if decimals else 0
    out = _signed_digits(q // scale, (values < 0) & (q != 0), point)
    if decimals:
        out[:, -point] = ord(".")
        _zero_filled(out[:, 1 - point :], q % scale)
    out[~finite] = _PAD
    return out


def text_column(codes: NDArray[np.integer], names: Sequence[str]) -> Column:
    """Render ``names[codes]`` (UTF-8), for columns with few distinct strings.

    The names are written as given: quote them for CSV beforehand when needed.
    """
    encoded = [name.encode("utf-8") for name in names]
    width = max([len(e) for e in encoded] + [1])
    table = np.zeros((max(len(encoded), 1), width), dtype=np.uint8)
    for k, e in enumerate(encoded):
        table[k, : len(e)] = np.frombuffer(e, dtype=np.uint8)
    return take_rows(table, np.asarray(codes, dtype=np.int64))


def take_rows(cells: Column, index: NDArray[np.integer]) -> Column:
    """``cells[index]`` for a rendered column, gathering each row as one item (faster)."""
    cells = np.ascontiguousarray(cells)
    if cells.shape[1] == 0:
        return cells[index]
    rows = cells.view(np.dtype((np.void, cells.shape[1]))).reshape(cells.shape[0])
    return rows[index].view(np.uint8).reshape(-1, cells.shape[1])


def format_rows(columns: Sequence[Column], *, separator: str = ",") -> bytes:
    """Join rendered columns with ``separator``, end each row with a newline, drop the padding.

    Raises
    ------
    InvalidDataError
        When the columns do not all have the same number of rows.
    """
    if not columns:
        return b""
    n = columns[0].shape[0]
    if any(matrix.shape[0] != n for matrix in columns):
        raise InvalidDataError(
            f"Expected every column to have {n} rows, but got "
            f"{[matrix.shape[0] for matrix in columns]}."
        )
    if len(separator) != 1 or not separator.isascii() or separator == "\0":
        raise InvalidDataError(
            f"Expected a one-character ASCII separator, but got {separator!r}.",
            hint='use "," or " "',
        )
    out = np.empty((n, sum(matrix.shape[1] + 1 for matrix in columns)), dtype=np.uint8)
    at = 0
    for matrix in columns:
        out[:, at : at + matrix.shape[1]] = matrix
        at += matrix.shape[1]
        out[:, at] = ord(separator)
        at += 1
    out[:, -1] = ord("\n")
    return out.tobytes().translate(None, b"\x00")  # drop the padding
