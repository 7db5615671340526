"""Fast, deterministic text formatting of numeric columns for large CSV files.

Python's per-value formatting costs about a microsecond a field, which is seconds for
the millions of rows of a long crowd trial. Here every column is turned into a
fixed-width block of ASCII bytes with numpy, padded with NUL bytes; the blocks are
joined side by side and the padding is dropped in one vectorised step, which leaves
variable-width fields without any Python loop over rows.

Numbers are written in fixed-point notation with a given number of decimals
(``-1.2500``); non-finite values (NaN, missing) are written as empty fields.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from crowdmocap.errors import InvalidDataError

__all__ = ["fixed_point_block", "join_blocks", "text_block"]

_PAD = 0
_ZERO = ord("0")


_GROUP = 4
#: ``_DIGITS[k]`` is the four ASCII digits of ``k`` (``0000`` to ``9999``).
_DIGITS = (
    (np.arange(10**_GROUP)[:, None] // 10 ** np.arange(_GROUP - 1, -1, -1)[None, :]) % 10 + _ZERO
).astype(np.uint8)


def _write_digits(out: NDArray[np.uint8], numbers: NDArray[np.int64]) -> None:
    """Write the last ``out.shape[1]`` decimal digits of ``numbers`` (zero-filled) into ``out``."""
    remaining = numbers.copy()
    stop = out.shape[1]
    while stop > 0:
        start = max(0, stop - _GROUP)
        out[:, start:stop] = _DIGITS[remaining % 10**_GROUP][:, _GROUP - (stop - start) :]
        remaining //= 10**_GROUP
        stop = start


def fixed_point_block(values: NDArray[np.float64], decimals: int) -> NDArray[np.uint8]:
    """Format numbers in fixed-point notation as a NUL-padded byte block.

    Parameters
    ----------
    values
        ``(n,)`` numbers; NaN and infinities give empty fields.
    decimals
        Digits after the decimal point (0 writes integers without a point).

    Returns
    -------
    numpy.ndarray
        ``(n, width)`` uint8 ASCII codes, NUL where a field is shorter than ``width``.
    """
    values = np.asarray(values, dtype=np.float64).ravel()
    if decimals < 0 or decimals > 12:
        raise InvalidDataError(f"Expected 0 <= decimals <= 12, but got {decimals}.")
    finite = np.isfinite(values)
    scale = 10**decimals
    scaled = np.where(finite, np.abs(values) * scale, 0.0)
    if scaled.size and scaled.max() >= 2.0**62:
        raise InvalidDataError(
            f"Expected values below {2.0**62 / scale:.3g} to write with {decimals} decimals, "
            f"but got {np.nanmax(np.abs(values[finite])):.3g}.",
            hint="use fewer decimals",
        )
    quantum = np.rint(scaled).astype(np.int64)
    integer = quantum // scale
    fraction = quantum % scale
    n_int = max(1, len(str(int(integer.max())))) if integer.size else 1
    n = values.size
    width = 1 + n_int + (1 + decimals if decimals else 0)
    block = np.empty((n, width), dtype=np.uint8)
    block[:, 0] = np.where(finite & (values < 0) & (quantum > 0), ord("-"), _PAD)
    _write_digits(block[:, 1 : 1 + n_int], integer)
    # Leading zeros of the integer part are padding, except the units digit.
    for column in range(n_int - 1):
        block[integer < 10 ** (n_int - 1 - column), 1 + column] = _PAD
    if decimals:
        block[:, 1 + n_int] = ord(".")
        _write_digits(block[:, 2 + n_int :], fraction)
    block[~finite] = _PAD
    return block


def text_block(texts: list[str] | tuple[str, ...], index: NDArray[np.int64]) -> NDArray[np.uint8]:
    """Repeat a few ASCII strings along the rows as a NUL-padded byte block.

    Parameters
    ----------
    texts
        The distinct strings (already quoted for CSV when needed).
    index
        ``(n,)`` index into ``texts`` of each row.

    Returns
    -------
    numpy.ndarray
        ``(n, width)`` uint8 codes.
    """
    encoded = [text.encode("utf-8") for text in texts]
    width = max((len(item) for item in encoded), default=0) or 1
    table = np.zeros((max(len(encoded), 1), width), dtype=np.uint8)
    for row, item in enumerate(encoded):
        table[row, : len(item)] = np.frombuffer(item, dtype=np.uint8)
    return table[np.asarray(index, dtype=np.int64)]


def join_blocks(blocks: list[NDArray[np.uint8]], *, separator: str = ",") -> bytes:
    """Join byte blocks into CSV lines and drop the padding.

    Parameters
    ----------
    blocks
        ``(n, width_k)`` blocks, one per column, all with ``n`` rows.
    separator
        Single-character field separator.

    Returns
    -------
    bytes
        ``n`` lines, each ending with a newline.
    """
    if not blocks:
        return b""
    n = blocks[0].shape[0]
    for column, block in enumerate(blocks):
        if block.shape[0] != n:
            raise InvalidDataError(
                f"Expected every column to have {n} rows, but column {column} has "
                f"{block.shape[0]}."
            )
    width = sum(block.shape[1] + 1 for block in blocks)
    matrix = np.empty((n, width), dtype=np.uint8)
    at = 0
    for block in blocks:
        matrix[:, at : at + block.shape[1]] = block
        at += block.shape[1]
        matrix[:, at] = ord(separator)
        at += 1
    matrix[:, -1] = ord("\n")
    return matrix.tobytes().replace(b"\x00", b"")
