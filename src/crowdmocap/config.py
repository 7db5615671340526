"""Typed, validated settings of a reconstruction.

A configuration file is TOML with one table per stage; unknown keys are rejected::

    markers = ["H", "L", "R", "N"]

    [lane]
    shape = "circle"
    radius = 2.0

    [labeling]
    group_mean_distance_m = 0.13

    [estimation]
    t0_s = 0.1
    n_coefficients = [2, 2, 1]

Each stage owns its options class (``LaneOptions``, ``LabelingOptions``,
``EstimationOptions``); this module composes them.
"""

from __future__ import annotations

import dataclasses
import tomllib
import types
import typing
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any, Final

from crowdmocap.data import DEFAULT_MARKERS
from crowdmocap.errors import ConfigError, InputNotFoundError
from crowdmocap.geometry.options import LaneOptions
from crowdmocap.labeling.options import LabelingOptions
from crowdmocap.reconstruction.options import EstimationOptions

__all__ = ["METHODS", "UNITS", "Config", "load_config"]

METHODS: Final = ("default", "paper")
UNITS: Final = ("mm", "cm", "m")


@dataclass(frozen=True, kw_only=True)
class Config:
    """All settings of a reconstruction.

    Parameters
    ----------
    method
        ``"default"`` (the project's best method) or ``"paper"`` (as published).
    markers
        Marker names, in the order H (head), L (left), R (right, outer), N (right, inner).
    units
        Unit of the input when its file does not say (``"mm"``, ``"cm"``, ``"m"``);
        None means: read it from the file, assume mm with a warning when absent.
    participants
        Exact number of participants of a raw trial, or None to estimate it.
    lane, labeling, estimation
        Options of each stage.
    """

    method: str = "default"
    markers: tuple[str, ...] = DEFAULT_MARKERS
    units: str | None = None
    participants: int | None = None
    lane: LaneOptions = field(default_factory=LaneOptions)
    labeling: LabelingOptions = field(default_factory=LabelingOptions)
    estimation: EstimationOptions = field(default_factory=EstimationOptions)

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ConfigError(
                f"Expected method to be one of {', '.join(METHODS)}, but got {self.method!r}."
            )
        if len(self.markers) != 4 or len(set(self.markers)) != 4:
            raise ConfigError(
                f"Expected four distinct marker names (H, L, R, N roles), but got {self.markers}."
            )
        if self.units is not None and self.units not in UNITS:
            raise ConfigError(
                f"Expected units to be one of {', '.join(UNITS)}, but got {self.units!r}."
            )
        if self.participants is not None and self.participants < 1:
            raise ConfigError(f"Expected participants >= 1, but got {self.participants}.")

    @classmethod
    def paper(cls, **changes: Any) -> Config:
        """Return the paper's method as published (section 3, parameters of 4.1)."""
        base = cls(
            method="paper",
            labeling=LabelingOptions(
                ghost_rule="duration", ghost_min_duration_s=1.0, link_predictor="linear"
            ),
            lane=LaneOptions(shape="circle", floor="regression"),
        )
        return replace(base, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Return a JSON-ready dictionary of every setting."""
        return dataclasses.asdict(self)


def _coerce(value: Any, annotation: Any, where: str) -> Any:
    """Check ``value`` against a (simple) type annotation and convert lists to tuples."""
    hint = annotation
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        options = typing.get_args(hint)
        if value is None and type(None) in options:
            return None
        errors = []
        for option in options:
            if option is type(None):
                continue
            try:
                return _coerce(value, option, where)
            except ConfigError as exc:
                errors.append(exc)
        raise errors[0]
    if origin is tuple:
        args = typing.get_args(hint)
        if not isinstance(value, list | tuple):
            raise ConfigError(f"Expected {where} to be a list, but got {value!r}.")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(item, args[0], where) for item in value)
        if len(args) != len(value):
            raise ConfigError(f"Expected {where} to hold {len(args)} values, but got {value!r}.")
        return tuple(_coerce(item, arg, where) for item, arg in zip(value, args, strict=True))
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"Expected {where} to be a number, but got {value!r}.")
        return float(value)
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"Expected {where} to be an integer, but got {value!r}.")
        return value
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"Expected {where} to be true or false, but got {value!r}.")
        return value
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(f"Expected {where} to be a string, but got {value!r}.")
        return value
    return value


def _build(cls: Any, table: dict[str, Any], where: str) -> Any:
    hints = typing.get_type_hints(cls)
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(table) - known)
    if unknown:
        raise ConfigError(
            f"Unknown key(s) {', '.join(unknown)} in {where or 'the top level'}; "
            f"expected some of {', '.join(sorted(known))}."
        )
    values: dict[str, Any] = {}
    for name, value in table.items():
        hint = hints[name]
        key = f"{where}.{name}" if where else name
        if dataclasses.is_dataclass(hint):
            if not isinstance(value, dict):
                raise ConfigError(f"Expected [{key}] to be a table, but got {value!r}.")
            values[name] = _build(hint, value, key)
        else:
            values[name] = _coerce(value, hint, key)
    try:
        return cls(**values)
    except (TypeError, ValueError) as exc:
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(f"Invalid settings in {where or 'the configuration'}: {exc}") from exc


def config_from_dict(table: dict[str, Any], *, base: Config | None = None) -> Config:
    """Build a :class:`Config` from a nested dictionary (as read from TOML).

    Parameters
    ----------
    table
        Settings; unknown keys are rejected.
    base
        Settings to start from (default: ``Config()``; ``method = "paper"`` in the
        table starts from :meth:`Config.paper`).
    """
    if base is None:
        base = Config.paper() if table.get("method") == "paper" else Config()
    built = _build(Config, table, "")
    changes: dict[str, Any] = {}
    for name in table:
        value = getattr(built, name)
        if dataclasses.is_dataclass(value):
            sub = {k: getattr(value, k) for k in table[name]}
            value = replace(getattr(base, name), **sub)
        changes[name] = value
    return replace(base, **changes)


def read_toml(path: str | Path, *, what: str, option: str) -> dict[str, Any]:
    """Read a TOML file given on the command line into a dictionary.

    Parameters
    ----------
    path
        The file.
    what
        What the file is, for messages (``"Configuration"``, ``"Overrides"``).
    option
        The option that named it (``"--config"``), for the hint.

    Raises
    ------
    InputNotFoundError
        When the file does not exist.
    ConfigError
        When it is not valid TOML.
    """
    path = Path(path)
    if not path.is_file():
        raise InputNotFoundError(
            f"{what} file not found", path=str(path), hint=f"check the {option} path"
        )
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(
            f"Not a valid TOML file: {exc}", path=str(path), hint="fix the syntax"
        ) from exc


def load_config(path: str | Path, *, base: Config | None = None) -> Config:
    """Read a TOML configuration file.

    Raises
    ------
    InputNotFoundError
        When the file does not exist.
    ConfigError
        When it is not valid TOML or holds unknown keys or wrong types.
    """
    table = read_toml(path, what="Configuration", option="--config")
    try:
        return config_from_dict(table, base=base)
    except ConfigError as exc:
        raise ConfigError(exc.message, path=str(path), hint="fix or remove the key") from exc
