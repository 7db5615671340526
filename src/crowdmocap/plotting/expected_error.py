"""Expected reconstruction error of a participant given its own marker loss.

Section 4.1 of the paper measures the position error against the share of lost
samples ``a`` and the mean loss duration ``tau`` (its Fig. 6) and suggests reading a
trial's expected error from it. This module does that lookup for the report:

* the interpolation of ``crowdmocap.evaluation.robustness.expected_error`` is used
  when that module is importable (this module's own lookup otherwise), on a
  ``robustness.csv`` given by the caller, or that module's ``default_table()`` when
  it offers one, or else
* a small packaged table (``robustness_fallback.csv``, the schema of
  ``robustness.csv``) is used. It is **illustrative, not measured**: a smooth surface
  shaped after the paper's text (mean error from 1.4 mm with full data up to 6 cm at
  ``a = 0.9, tau = 2 s``; maximum error from 2 cm up to above 0.3 m only for
  ``a > 0.7`` and ``tau >= 2 s``). The report says which table it used.

The lookup is bilinear in ``(a, log tau)`` over the table's mean per ``(a, tau)``
(averaged over replicates), clamped to the table's range.
"""

from __future__ import annotations

import csv
import importlib
import io
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, Final

import numpy as np
from numpy.typing import NDArray

from crowdmocap.errors import InvalidDataError

__all__ = [
    "MAX_TRUSTED_ERROR_M",
    "MIN_TRUSTED_SHARE",
    "ErrorLookup",
    "expected_errors",
    "read_error_lookup",
]

#: A participant whose expected maximum error exceeds this (m) is flagged (paper 4.1).
MAX_TRUSTED_ERROR_M: Final = 0.3
#: A participant with markers on fewer than this share of frames is flagged.
MIN_TRUSTED_SHARE: Final = 0.5

_FALLBACK: Final = "robustness_fallback.csv"
_FALLBACK_SOURCE: Final = (
    "illustrative built-in table shaped after the paper's section 4.1 (not a "
    "measurement: run `crowdmocap evaluate robustness` for one)"
)
#: Losses shorter than this (s), including none, are read at the table's shortest.
_SHORTEST_LOSS_S: Final = 1e-3
_COLUMNS: Final = ("method", "a", "tau_s", "mean_error_m", "max_error_m")

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ErrorLookup:
    """Mean and maximum error on a grid of ``(a, tau)``.

    Parameters
    ----------
    a
        ``(n_a,)`` increasing shares of lost samples.
    tau_s
        ``(n_tau,)`` increasing mean loss durations (s).
    mean_error_m, max_error_m
        ``(n_a, n_tau)`` errors in metres.
    source
        Where the table comes from, in plain words.
    """

    a: FloatArray
    tau_s: FloatArray
    mean_error_m: FloatArray
    max_error_m: FloatArray
    source: str

    def __call__(
        self, loss_share: FloatArray, mean_loss_s: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """Interpolate the mean and maximum error at the given losses (NaN stays NaN)."""
        a = np.clip(np.asarray(loss_share, dtype=np.float64), self.a[0], self.a[-1])
        tau = np.clip(np.asarray(mean_loss_s, dtype=np.float64), self.tau_s[0], self.tau_s[-1])
        return _bilinear(self, a, np.log(tau), self.mean_error_m), _bilinear(
            self, a, np.log(tau), self.max_error_m
        )


def _bilinear(
    lookup: ErrorLookup, a: FloatArray, log_tau: FloatArray, grid: FloatArray
) -> FloatArray:
    x, y = lookup.a, np.log(lookup.tau_s)
    finite = np.isfinite(a) & np.isfinite(log_tau)
    a0 = np.where(finite, a, x[0])
    t0 = np.where(finite, log_tau, y[0])
    i = np.clip(np.searchsorted(x, a0, side="right") - 1, 0, max(x.size - 2, 0))
    j = np.clip(np.searchsorted(y, t0, side="right") - 1, 0, max(y.size - 2, 0))
    i1 = np.minimum(i + 1, x.size - 1)
    j1 = np.minimum(j + 1, y.size - 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        u = np.where(i1 > i, (a0 - x[i]) / (x[i1] - x[i]), 0.0)
        v = np.where(j1 > j, (t0 - y[j]) / (y[j1] - y[j]), 0.0)
    value = (
        grid[i, j] * (1 - u) * (1 - v)
        + grid[i1, j] * u * (1 - v)
        + grid[i, j1] * (1 - u) * v
        + grid[i1, j1] * u * v
    )
    return np.where(finite, value, np.nan)


def read_error_lookup(
    text: str | None = None, *, method: str = "default", source: str | None = None
) -> ErrorLookup:
    """Build a lookup from ``robustness.csv`` text (the packaged fallback when None).

    Parameters
    ----------
    text
        CSV with at least ``method,a,tau_s,mean_error_m,max_error_m``.
    method
        Rows of this method are used (all rows when none has it).
    source
        Description of where the table comes from.

    Raises
    ------
    InvalidDataError
        When columns are missing or the rows do not fill an ``(a, tau)`` grid.
    """
    if text is None:
        text = resources.files("crowdmocap.plotting").joinpath(_FALLBACK).read_text("utf-8")
        source = source or _FALLBACK_SOURCE
    rows = list(csv.DictReader(io.StringIO(text)))
    if not rows or any(column not in rows[0] for column in _COLUMNS):
        raise InvalidDataError(
            f"Expected a robustness table with columns {', '.join(_COLUMNS)}, but got "
            f"{', '.join(rows[0]) if rows else 'no row'}.",
            hint="give the robustness.csv written by `crowdmocap evaluate robustness`",
        )
    chosen = [row for row in rows if row["method"] == method] or rows
    a = np.array([float(row["a"]) for row in chosen])
    tau = np.array([float(row["tau_s"]) for row in chosen])
    values = np.array([[float(row["mean_error_m"]), float(row["max_error_m"])] for row in chosen])
    a_grid, ia = np.unique(a, return_inverse=True)
    tau_grid, it = np.unique(tau, return_inverse=True)
    if np.any(tau_grid <= 0):
        raise InvalidDataError("Expected positive tau_s values in the robustness table.")
    total = np.zeros((a_grid.size, tau_grid.size, 2))
    count = np.zeros((a_grid.size, tau_grid.size))
    np.add.at(total, (ia, it), values)
    np.add.at(count, (ia, it), 1)
    if np.any(count == 0):
        raise InvalidDataError(
            "Expected the robustness table to hold every (a, tau_s) pair of its grid, but "
            f"{int((count == 0).sum())} are missing."
        )
    mean = total / count[..., None]
    return ErrorLookup(
        a_grid, tau_grid, mean[..., 0], mean[..., 1], source or "robustness table given"
    )


def _robustness_module() -> Any:
    """Return ``crowdmocap.evaluation.robustness`` when it offers the lookup, else None."""
    try:
        module = importlib.import_module("crowdmocap.evaluation.robustness")
    except ImportError:
        return None
    if not callable(getattr(module, "expected_error", None)) or not callable(
        getattr(module, "read_robustness_csv", None)
    ):
        return None
    return module


def _table_and_source(module: Any, table_path: Path | None) -> tuple[Any, str]:
    """The robustness table to use with ``module`` and where it comes from."""
    if table_path is not None:
        return module.read_robustness_csv(table_path), str(table_path)
    loader = getattr(module, "default_table", None)
    if callable(loader):
        table = loader()
        if table is not None:
            return table, "measured robustness table of crowdmocap.evaluation.robustness"
    with resources.as_file(resources.files("crowdmocap.plotting").joinpath(_FALLBACK)) as path:
        return module.read_robustness_csv(path), _FALLBACK_SOURCE


def expected_errors(
    loss_share: FloatArray,
    mean_loss_s: FloatArray,
    *,
    method: str = "default",
    table_path: str | Path | None = None,
) -> tuple[FloatArray, FloatArray, str]:
    """Expected mean and maximum error (m) of participants from their marker loss.

    Parameters
    ----------
    loss_share
        ``(n,)`` share of lost samples of each participant.
    mean_loss_s
        ``(n,)`` mean loss duration (s); 0 (nothing lost) reads the shortest losses.
    method
        Reconstruction method whose rows of the table are used.
    table_path
        A ``robustness.csv`` to use instead of the default table.

    Returns
    -------
    mean, max
        ``(n,)`` metres, NaN where the loss is unknown.
    source
        Which table was used, in plain words.
    """
    share = np.asarray(loss_share, dtype=np.float64)
    tau = np.maximum(np.asarray(mean_loss_s, dtype=np.float64), _SHORTEST_LOSS_S)
    path = None if table_path is None else Path(table_path)
    module = _robustness_module()
    if module is not None:
        table, source = _table_and_source(module, path)
        mean = np.full(share.shape, np.nan)
        worst = np.full(share.shape, np.nan)
        for index in np.flatnonzero(np.isfinite(share) & np.isfinite(tau)):
            mean[index], worst[index] = module.expected_error(
                table, float(share[index]), float(tau[index]), method=method
            )
        return mean, worst, source
    if path is not None:
        lookup = read_error_lookup(path.read_text("utf-8"), method=method, source=str(path))
    else:
        lookup = read_error_lookup(method=method)
    mean, worst = lookup(share, tau)
    return mean, worst, lookup.source
