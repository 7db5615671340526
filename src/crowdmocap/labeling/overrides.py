"""User overrides of the automatic labeling: a small TOML file.

Fragments are identified as in ``markers.csv``: the 0-based ``point`` index in the
file's point list and the fragment's ``first_frame`` (0-based). Example::

    # Force two fragments to be the same participant: b joins a's participant.
    [[link]]
    a = { point = 12, first_frame = 340 }
    b = { point = 57, first_frame = 610 }

    # Forbid two fragments from being the same participant.
    [[forbid]]
    a = { point = 3, first_frame = 0 }
    b = { point = 9, first_frame = 1200 }

    # Give a fragment to a participant (and optionally a marker); a fragment of that
    # participant holding the same marker at the same time becomes unassigned.
    [[assign]]
    point = 21
    first_frame = 95
    participant = "P04"
    marker = "N"

    # Drop a fragment (it becomes a ghost).
    [[drop]]
    point = 40
    first_frame = 2210

A ``first_frame`` that falls inside a fragment of the point (e.g. after the tool split
it) designates that fragment. Unknown tables or keys are rejected. A forbidden pair is
kept out of one group and one chain; if both still end with one participant, the one
that fits worse is left out. Participant ids are those of the outputs (``P01``...), so
overrides are written after a first run and applied on a re-run.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from crowdmocap.config import read_toml
from crowdmocap.data import Capture
from crowdmocap.errors import ConfigError

__all__ = ["Assignment", "FragmentRef", "Overrides", "load_overrides", "overrides_from_dict"]


@dataclass(frozen=True)
class FragmentRef:
    """A fragment as named in ``markers.csv``.

    Parameters
    ----------
    point
        0-based index of the input point.
    first_frame
        0-based first frame of the fragment.
    """

    point: int
    first_frame: int

    def resolve(self, capture: Capture, where: str = "overrides") -> int:
        """Return the index of this fragment in ``capture``.

        Raises
        ------
        ConfigError
            When the point has no fragment at that frame.
        """
        of_point = np.flatnonzero(capture.fragment_point == self.point)
        if of_point.size == 0:
            raise ConfigError(
                f"Expected {where} to name a point of the capture, but point {self.point} "
                f"holds no fragment (the capture has {capture.n_points} points)",
                hint="use the point and first_frame columns of markers.csv",
            )
        start = capture.fragment_start[of_point]
        stop = capture.fragment_stop[of_point]
        exact = of_point[start == self.first_frame]
        if exact.size:
            return int(exact[0])
        inside = of_point[(start <= self.first_frame) & (self.first_frame < stop)]
        if inside.size:
            return int(inside[0])
        listed = ", ".join(str(int(s)) for s in start[:10])
        raise ConfigError(
            f"Expected {where} to name a fragment, but point {self.point} has no fragment "
            f"at frame {self.first_frame} (its fragments start at frames {listed}"
            f"{', ...' if start.size > 10 else ''})",
            hint="use the point and first_frame columns of markers.csv",
        )


@dataclass(frozen=True)
class Assignment:
    """Force a fragment onto a participant (and optionally a marker).

    Parameters
    ----------
    fragment
        The fragment.
    participant
        Participant id as written in the outputs (``P04``).
    marker
        Marker name, or None to let the tool name it.
    """

    fragment: FragmentRef
    participant: str
    marker: str | None = None


@dataclass(frozen=True)
class Overrides:
    """Decisions forced by the user.

    Parameters
    ----------
    link
        Pairs of fragments that must belong to the same participant.
    forbid
        Pairs of fragments that must not belong to the same participant.
    assign
        Fragments given to a participant.
    drop
        Fragments dropped (made ghosts).
    """

    link: tuple[tuple[FragmentRef, FragmentRef], ...] = ()
    forbid: tuple[tuple[FragmentRef, FragmentRef], ...] = ()
    assign: tuple[Assignment, ...] = ()
    drop: tuple[FragmentRef, ...] = ()

    @property
    def empty(self) -> bool:
        """True when nothing is overridden."""
        return not (self.link or self.forbid or self.assign or self.drop)


def _int(value: Any, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ConfigError(
            f"Expected {where} to be a non-negative integer, but got {value!r}",
            hint="copy point and first_frame from markers.csv",
        )
    return int(value)


def _keys(table: Any, allowed: set[str], required: set[str], where: str) -> dict[str, Any]:
    if not isinstance(table, dict):
        raise ConfigError(f"Expected {where} to be a table, but got {table!r}")
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise ConfigError(
            f"Unknown key(s) {', '.join(unknown)} in {where}; "
            f"expected {', '.join(sorted(allowed))}"
        )
    missing = sorted(required - set(table))
    if missing:
        raise ConfigError(f"Missing key(s) {', '.join(missing)} in {where}")
    return table


def _ref(table: Any, where: str) -> FragmentRef:
    table = _keys(table, {"point", "first_frame"}, {"point", "first_frame"}, where)
    return FragmentRef(
        _int(table["point"], f"{where}.point"), _int(table["first_frame"], f"{where}.first_frame")
    )


def _entries(data: dict[str, Any], name: str) -> list[Any]:
    value = data.get(name, [])
    if not isinstance(value, list):
        raise ConfigError(f"Expected [[{name}]] entries (an array of tables), but got {value!r}")
    return value


def overrides_from_dict(
    data: dict[str, Any], *, markers: tuple[str, ...] | None = None
) -> Overrides:
    """Build :class:`Overrides` from a dictionary (as read from TOML).

    Raises
    ------
    ConfigError
        On unknown tables or keys, missing keys or wrong types.
    """
    allowed = {"link", "forbid", "assign", "drop"}
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ConfigError(
            f"Unknown table(s) {', '.join(unknown)} in the overrides; expected "
            "[[link]], [[forbid]], [[assign]] or [[drop]]"
        )
    pairs: dict[str, list[tuple[FragmentRef, FragmentRef]]] = {"link": [], "forbid": []}
    for name in ("link", "forbid"):
        for k, entry in enumerate(_entries(data, name)):
            where = f"[[{name}]] #{k + 1}"
            entry = _keys(entry, {"a", "b"}, {"a", "b"}, where)
            a, b = _ref(entry["a"], f"{where}.a"), _ref(entry["b"], f"{where}.b")
            if a == b:
                raise ConfigError(
                    f"Expected two different fragments in {where}, but got the same twice"
                )
            pairs[name].append((a, b))
    assign = []
    for k, entry in enumerate(_entries(data, "assign")):
        where = f"[[assign]] #{k + 1}"
        entry = _keys(
            entry,
            {"point", "first_frame", "participant", "marker"},
            {"point", "first_frame", "participant"},
            where,
        )
        participant = entry["participant"]
        if not isinstance(participant, str) or not participant:
            raise ConfigError(
                f'Expected {where}.participant to be an id such as "P04", but got {participant!r}'
            )
        marker = entry.get("marker")
        if marker is not None and (
            not isinstance(marker, str) or (markers and marker not in markers)
        ):
            raise ConfigError(
                f"Expected {where}.marker to be one of "
                f"{', '.join(markers or ('H', 'L', 'R', 'N'))}, but got {marker!r}"
            )
        ref = FragmentRef(
            _int(entry["point"], f"{where}.point"),
            _int(entry["first_frame"], f"{where}.first_frame"),
        )
        assign.append(Assignment(ref, participant, marker))
    drop = [_ref(entry, f"[[drop]] #{k + 1}") for k, entry in enumerate(_entries(data, "drop"))]
    return Overrides(tuple(pairs["link"]), tuple(pairs["forbid"]), tuple(assign), tuple(drop))


def load_overrides(path: str | Path, *, markers: tuple[str, ...] | None = None) -> Overrides:
    """Read an overrides TOML file (see the module documentation for the schema).

    Raises
    ------
    InputNotFoundError
        When the file does not exist.
    ConfigError
        When it is not valid TOML or does not follow the schema.
    """
    data = read_toml(path, what="Overrides", option="--overrides")
    try:
        return overrides_from_dict(data, markers=markers)
    except ConfigError as exc:
        raise ConfigError(exc.message, path=str(path), hint=exc.hint or "fix the entry") from exc
