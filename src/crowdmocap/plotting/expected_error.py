"""Expected reconstruction error of each participant given its own marker loss.

Section 4.1 of the paper measures the position error against the share of lost samples
``a`` and the mean loss duration ``tau`` (its Fig. 6) and suggests reading a trial's
expected error from it. This reads the robustness table measured by
``crowdmocap evaluate robustness`` (the one shipped with the package, or one given) with
:func:`crowdmocap.evaluation.robustness.expected_error`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Final

import numpy as np
from numpy.typing import NDArray

from crowdmocap.evaluation.robustness import default_table, expected_error, read_robustness_csv

__all__ = ["MAX_TRUSTED_ERROR_M", "MIN_TRUSTED_SHARE", "expected_errors"]

#: A participant whose expected maximum error exceeds this (m) is flagged (paper 4.1).
MAX_TRUSTED_ERROR_M: Final = 0.3
#: A participant with markers on fewer than this share of frames is flagged.
MIN_TRUSTED_SHARE: Final = 0.5
#: Losses shorter than this (s), including none, are read at the table's shortest.
_SHORTEST_LOSS_S: Final = 1e-3

FloatArray = NDArray[np.float64]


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
        A ``robustness.csv`` to use instead of the table shipped with the package.

    Returns
    -------
    mean, max
        ``(n,)`` metres, NaN where the loss is unknown or no table is available.
    source
        Which table was used, in plain words.
    """
    share = np.asarray(loss_share, dtype=np.float64)
    tau = np.maximum(np.asarray(mean_loss_s, dtype=np.float64), _SHORTEST_LOSS_S)
    mean = np.full(share.shape, np.nan)
    worst = np.full(share.shape, np.nan)
    if table_path is not None:
        table, source = read_robustness_csv(table_path), str(table_path)
    else:
        shipped = default_table()
        if shipped is None:
            return mean, worst, "no robustness table (run `crowdmocap evaluate robustness`)"
        table, source = shipped, "robustness table measured with crowdmocap's simulator"
    for index in np.flatnonzero(np.isfinite(share) & np.isfinite(tau)):
        mean[index], worst[index] = expected_error(
            table, float(share[index]), float(tau[index]), method=method
        )
    return mean, worst, source
