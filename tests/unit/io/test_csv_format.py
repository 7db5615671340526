"""The vectorised CSV formatter against Python's own formatting."""

from __future__ import annotations

import numpy as np
import pytest

from crowdmocap.errors import InvalidDataError
from crowdmocap.io.csv_format import float_column, format_rows, int_column, text_column


def test_float_column_matches_python_formatting(rng: np.random.Generator) -> None:
    values = np.concatenate(
        (
            rng.normal(0, 30, 500),
            [0.0, -0.0, -0.00004, 0.00005, 12345.6789, -9999.99995, 1e-9, 99999.0],
        )
    )
    for decimals in (0, 4, 6):
        text = format_rows([float_column(values, decimals=decimals)]).decode().splitlines()
        expected = [f"{v:.{decimals}f}" for v in values]
        expected = [e[1:] if e.startswith("-") and float(e) == 0 else e for e in expected]
        # Ties may round either way; every other value must match Python exactly.
        mismatch = [(a, b, v) for a, b, v in zip(text, expected, values, strict=True) if a != b]
        for written, _, value in mismatch:
            assert abs(float(written) - value) <= 0.5 * 10.0**-decimals + 1e-12
        assert len(mismatch) <= 2


def test_huge_floats_fall_back_to_printf_formatting() -> None:
    values = np.array([2.5e12, -1e13, 1.0, np.nan])
    assert format_rows([float_column(values)]) == (
        b"2500000000000.000000\n-10000000000000.000000\n1.000000\n\n"
    )


def test_columns_write_empty_fields_for_nan() -> None:
    cells = float_column(np.array([np.nan, 1.5, np.inf]), decimals=2)
    names = text_column(np.array([0, 1, 0]), ["x", '"a,b"'])
    assert format_rows([names, cells]) == b'x,\n"a,b",1.50\nx,\n'


def test_int_column_matches_python_formatting(rng: np.random.Generator) -> None:
    values = np.concatenate((rng.integers(-(10**9), 10**9, 200), [0, -1, 9, 10, -10]))
    assert format_rows([int_column(values)]).decode().splitlines() == [str(v) for v in values]


def test_bad_decimals_and_ragged_columns_are_refused() -> None:
    with pytest.raises(InvalidDataError, match="decimals"):
        float_column(np.zeros(2), decimals=13)
    with pytest.raises(InvalidDataError, match="rows"):
        format_rows([int_column(np.zeros(2, np.int64)), int_column(np.zeros(3, np.int64))])
    assert format_rows([]) == b""


def test_a_space_separator_writes_the_pedpy_text_rows(rng: np.random.Generator) -> None:
    """The PedPy text's rows come out of the same formatter, as ``%d %d %.6f %.6f %.6f``
    would write them for such values (the formatter writes no negative zero, and rounds
    the scaled value: an exact tie such as 2.5e-6 may round the other way)."""
    ids = rng.integers(1, 30, 50)
    frames = rng.integers(0, 100000, 50)
    xyz = rng.normal(0, 3, (50, 3))
    text = format_rows(
        [int_column(ids), int_column(frames)] + [float_column(xyz[:, k]) for k in range(3)],
        separator=" ",
    )
    expected = "".join(
        f"{i:d} {f:d} {p[0]:.6f} {p[1]:.6f} {p[2]:.6f}\n"
        for i, f, p in zip(ids, frames, xyz, strict=True)
    )
    assert text.decode() == expected
    for bad in ("", ", ", "\0", "é"):
        with pytest.raises(InvalidDataError, match="separator"):
            format_rows([int_column(ids)], separator=bad)
