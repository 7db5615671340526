"""Length units at the input boundary: names, factors to metres, and the missing-unit warning."""

from __future__ import annotations

import warnings
from typing import Final

from crowdmocap.errors import InvalidDataError

__all__ = ["UNIT_FACTORS", "UnitsWarning", "resolve_units", "unit_factor"]

#: Metres per unit.
UNIT_FACTORS: Final[dict[str, float]] = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}

_ALIASES: Final[dict[str, str]] = {
    "mm": "mm",
    "millimeter": "mm",
    "millimeters": "mm",
    "millimetre": "mm",
    "millimetres": "mm",
    "cm": "cm",
    "centimeter": "cm",
    "centimeters": "cm",
    "centimetre": "cm",
    "centimetres": "cm",
    "m": "m",
    "meter": "m",
    "meters": "m",
    "metre": "m",
    "metres": "m",
}


class UnitsWarning(UserWarning):
    """The input does not say its length unit (or says one we do not know); mm is assumed."""


def unit_factor(units: str) -> float:
    """Return metres per ``units`` (``"mm"``, ``"cm"`` or ``"m"``).

    Raises
    ------
    InvalidDataError
        For any other unit.
    """
    key = _ALIASES.get(str(units).strip().lower())
    if key is None:
        raise InvalidDataError(
            f"Expected units 'mm', 'cm' or 'm', but got {units!r}.",
            hint="pass units='mm', 'cm' or 'm' (--units on the command line)",
        )
    return UNIT_FACTORS[key]


def resolve_units(found: str | None, override: str | None, *, path: str | None = None) -> str:
    """Choose the unit of a file: ``override`` if given, else the file's own.

    Parameters
    ----------
    found
        Unit written in the file (``POINT:UNITS``), None when absent.
    override
        Unit given by the user, which wins.
    path
        File name for the warning.

    Returns
    -------
    units
        ``"mm"``, ``"cm"`` or ``"m"``.

    Warns
    -----
    UnitsWarning
        When the file does not say a known unit and no override is given: mm is assumed.
    """
    if override is not None:
        unit_factor(override)
        return _ALIASES[override.strip().lower()]
    key = _ALIASES.get((found or "").strip().lower())
    if key is not None:
        return key
    what = "no length unit" if not found else f"unknown length unit {found!r}"
    warnings.warn(
        f"{path or 'the input'} gives {what}; assuming millimetres "
        "(pass units= or --units mm|cm|m to say otherwise)",
        UnitsWarning,
        stacklevel=3,
    )
    return "mm"
