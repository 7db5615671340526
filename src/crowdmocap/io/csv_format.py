"""Vectorised CSV formatting: whole columns to bytes with numpy, no per-row Python.

Each cell is rendered into a fixed-width byte matrix with a mask of the bytes to keep
(leading zeros, padding and empty cells are dropped), and one boolean index turns
the row-major matrix into the file's bytes. Floats use fixed six-decimal notation
(like ``%.6f``, rounded half away from zero on the binary value times 1e6);
non-finite floats are empty cells.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

__all__ = ["Column", "float_column", "format_rows", "int_column", "text_column"]

#: A rendered column: ``(bytes (n, width) uint8, keep (n, width) bool)``.
Column = tuple[NDArray[np.uint8], NDArray[np.bool_]]

_ZERO = ord("0")
_LIMIT = 10**12
_TRIPLES = np.array([list(b"%03d" % k) for k in range(1000)], dtype=np.uint8)


def _digits(q: NDArray[np.int64], min_digits: int) -> Column:
    """Decimal digits of non-negative integers, right-aligned, leading zeros dropped."""
    top = int(q.max()) if q.size else 0
    width = max(len(str(top)), min_digits)
    out = np.empty((q.size, width), dtype=np.uint8)
    rest = q.copy()
    for j in range(width - 1, -1, -1):
        out[:, j] = rest % 10 + _ZERO
        rest //= 10
    n_digits = np.ones(q.size, dtype=np.int64)
    for k in range(1, width):
        n_digits += q >= 10**k
    n_digits = np.maximum(n_digits, min_digits)
    keep = np.arange(width)[None, :] >= (width - n_digits)[:, None]
    return out, keep


def int_column(values: NDArray[np.integer]) -> Column:
    """Render integers."""
    values = np.asarray(values, dtype=np.int64)
    digits, keep = _digits(np.abs(values), 1)
    sign = np.full((values.size, 1), ord("-"), dtype=np.uint8)
    return np.hstack((sign, digits)), np.hstack(((values < 0)[:, None], keep))


def float_column(values: NDArray[np.floating]) -> Column:
    """Render floats with six decimals; NaN and infinities give empty cells."""
    values = np.asarray(values, dtype=np.float64)
    finite = np.isfinite(values)
    if np.any(np.abs(values[finite]) >= _LIMIT):
        text = np.char.mod("%.6f", np.where(finite, values, 0.0)).astype("S")
        matrix = text.view(np.uint8).reshape(values.size, -1)
        return matrix, (matrix != 0) & finite[:, None]
    q = np.round(np.abs(np.where(finite, values, 0.0)) * 1e6).astype(np.int64)
    fraction = q % 1_000_000
    digits, keep = _digits(q // 1_000_000, 1)
    n, width = digits.shape
    out = np.empty((n, width + 8), dtype=np.uint8)
    mask = np.ones((n, width + 8), dtype=bool)
    out[:, 0] = ord("-")
    mask[:, 0] = (values < 0) & (q != 0)
    out[:, 1 : width + 1] = digits
    mask[:, 1 : width + 1] = keep
    out[:, width + 1] = ord(".")
    out[:, width + 2 : width + 5] = _TRIPLES[fraction // 1000]
    out[:, width + 5 :] = _TRIPLES[fraction % 1000]
    mask &= finite[:, None]
    return out, mask


def text_column(codes: NDArray[np.integer], names: Sequence[str]) -> Column:
    """Render ``names[codes]`` (UTF-8), for columns with few distinct strings."""
    encoded = [name.encode("utf-8") for name in names]
    width = max([len(e) for e in encoded] + [1])
    table = np.zeros((len(encoded), width), dtype=np.uint8)
    for k, e in enumerate(encoded):
        table[k, : len(e)] = np.frombuffer(e, dtype=np.uint8)
    lengths = np.array([len(e) for e in encoded], dtype=np.int64)
    codes = np.asarray(codes, dtype=np.int64)
    keep = np.arange(width)[None, :] < lengths[codes][:, None]
    return table[codes], keep


def format_rows(columns: Sequence[Column]) -> bytes:
    """Join rendered columns with commas and end each row with a newline."""
    n = columns[0][0].shape[0]
    total = sum(matrix.shape[1] for matrix, _ in columns) + len(columns)
    out = np.empty((n, total), dtype=np.uint8)
    keep = np.ones((n, total), dtype=bool)
    at = 0
    for matrix, mask in columns:
        width = matrix.shape[1]
        out[:, at : at + width] = matrix
        keep[:, at : at + width] = mask
        out[:, at + width] = ord(",")
        at += width + 1
    out[:, -1] = ord("\n")
    return out[keep].tobytes()
