"""Robustness of the position estimation to marker loss (paper section 4.1, Fig. 6).

Fully visible participants walk a ring; each of their markers is hidden by the
paper's two-state Markov model (share of time lost ``a``, mean loss duration
``tau``); the degraded marker set is reconstructed by each method and compared, in
the horizontal plane, with the mean of the four markers of the full data.

Differences from the paper, on purpose: the participants are simulated (the paper
used the 3 fully visible participants of a 16-person trial), and every participant is
degraded (in the paper the neighbours kept their real, nearly complete data), which
makes the neighbour interpolation harder at high ``a`` and ``tau``.
"""

from __future__ import annotations

import csv
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Final, cast

import numpy as np
from numpy.typing import NDArray

from crowdmocap.data import DEFAULT_MARKERS, MarkerSet, Trajectories
from crowdmocap.errors import InvalidDataError, InvalidFileError
from crowdmocap.geometry.lane import CircleLane, Lane

__all__ = [
    "COLUMNS",
    "RobustnessOptions",
    "RobustnessTable",
    "default_table",
    "estimate_positions",
    "expected_error",
    "fully_visible_markers",
    "horizontal_error",
    "read_robustness_csv",
    "run_robustness_grid",
    "synthetic_markers",
]

#: Columns of ``robustness.csv``, in order.
COLUMNS: Final = ("method", "a", "tau_s", "replicate", "mean_error_m", "max_error_m")

FloatArray = NDArray[np.float64]
ProgressCallback = Callable[[int, int], None]
#: ``estimator(marker_set, lane, method) -> Trajectories``: a position estimation.
Estimator = Callable[[MarkerSet, Lane, str], Trajectories]


@dataclass(frozen=True, kw_only=True)
class RobustnessOptions:
    """The grid and the scene of the robustness experiment.

    Parameters
    ----------
    loss_shares
        Values of ``a``, the share of time each marker is lost (paper 5 % to 90 %).
    mean_losses_s
        Values of ``tau``, the mean duration of a loss in seconds (paper 0.1 to 2 s).
    n_replicates
        Independent draws of the loss per cell (paper 20).
    methods
        Estimation methods compared (``"default"``, ``"paper"``).
    n_participants
        Participants walking the ring, all fully visible before degradation.
    duration_s
        Duration of the trial.
    frame_rate
        Frame rate in hertz.
    noise_m
        Measurement noise (standard deviation per coordinate) added to the markers.
    radius_m
        Radius of the ring's centre line.
    scene
        ``"simulator"`` (``crowdmocap.simulation``), ``"synthetic"`` (a simple rigid
        walk of this module) or ``"auto"`` (the simulator when it is importable).
    workers
        Processes to run the cells in (1: in this process).
    """

    loss_shares: tuple[float, ...] = (0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)
    mean_losses_s: tuple[float, ...] = (0.1, 0.25, 0.5, 1.0, 2.0)
    n_replicates: int = 20
    methods: tuple[str, ...] = ("default", "paper")
    n_participants: int = 8
    duration_s: float = 30.0
    frame_rate: float = 120.0
    noise_m: float = 0.001
    radius_m: float = 2.0
    scene: str = "auto"
    workers: int = 1

    def __post_init__(self) -> None:
        if not self.loss_shares or any(not 0 < a < 1 for a in self.loss_shares):
            raise InvalidDataError(
                f"Expected loss shares a in (0, 1), but got {self.loss_shares}."
            )
        if not self.mean_losses_s or any(not t > 0 for t in self.mean_losses_s):
            raise InvalidDataError(
                f"Expected positive mean loss durations, but got {self.mean_losses_s}."
            )
        if self.n_replicates < 1 or self.n_participants < 1 or self.workers < 1:
            raise InvalidDataError(
                "Expected n_replicates, n_participants and workers >= 1, but got "
                f"{self.n_replicates}, {self.n_participants} and {self.workers}."
            )
        if self.scene not in ("auto", "simulator", "synthetic"):
            raise InvalidDataError(
                f"Expected scene 'auto', 'simulator' or 'synthetic', but got {self.scene!r}."
            )
        if not self.methods:
            raise InvalidDataError("Expected at least one method.")

    @classmethod
    def quick(cls, **changes: object) -> RobustnessOptions:
        """The same range with fewer cells and 3 replicates (under two minutes)."""
        base: dict[str, object] = {
            "loss_shares": (0.05, 0.25, 0.5, 0.7, 0.9),
            "mean_losses_s": (0.1, 0.5, 2.0),
            "n_replicates": 3,
            "n_participants": 8,
            "duration_s": 20.0,
        }
        base.update(changes)
        return cls(**base)  # type: ignore[arg-type]

    @property
    def n_cells(self) -> int:
        """Number of ``(a, tau)`` cells."""
        return len(self.loss_shares) * len(self.mean_losses_s)


@dataclass(frozen=True)
class RobustnessTable:
    """One row per method, cell and replicate (the content of ``robustness.csv``).

    Parameters
    ----------
    method
        Method of each row.
    a, tau_s
        Loss share and mean loss duration (s) of each row.
    replicate
        Replicate index within its cell.
    mean_error_m, max_error_m
        Mean and maximum horizontal distance (m) to the full-data mean of the four
        markers, over every participant and frame of the replicate.
    info
        Facts about the run (scene, duration...), not written to the CSV.
    """

    method: NDArray[np.str_]
    a: FloatArray
    tau_s: FloatArray
    replicate: NDArray[np.int64]
    mean_error_m: FloatArray
    max_error_m: FloatArray
    info: dict[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = len(self.method)
        arrays = {
            "method": np.asarray(self.method).astype(str),
            "a": np.asarray(self.a, dtype=np.float64),
            "tau_s": np.asarray(self.tau_s, dtype=np.float64),
            "replicate": np.asarray(self.replicate, dtype=np.int64),
            "mean_error_m": np.asarray(self.mean_error_m, dtype=np.float64),
            "max_error_m": np.asarray(self.max_error_m, dtype=np.float64),
        }
        if any(v.shape != (n,) for v in arrays.values()):
            raise InvalidDataError(
                "Expected every column of the robustness table to have the same length."
            )
        for name, value in arrays.items():
            object.__setattr__(self, name, value)

    def __len__(self) -> int:
        return len(self.method)

    def cell_means(self, method: str) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Mean over replicates of each cell for one method.

        Returns
        -------
        a, tau_s, mean_error, max_error
            ``a`` ``(n_a,)`` and ``tau_s`` ``(n_tau,)`` sorted; errors ``(n_a, n_tau)``,
            NaN for a cell without rows.
        """
        mine = self.method == method
        if not mine.any():
            raise InvalidDataError(
                f"Expected rows of method {method!r} in the robustness table, but found "
                f"only {sorted(set(self.method.tolist()))}."
            )
        a_values = np.unique(self.a[mine])
        tau_values = np.unique(self.tau_s[mine])
        ia = np.searchsorted(a_values, self.a[mine])
        it = np.searchsorted(tau_values, self.tau_s[mine])
        shape = (a_values.size, tau_values.size)
        flat = np.ravel_multi_index((ia, it), shape)
        n_cells = a_values.size * tau_values.size
        out = []
        for column in (self.mean_error_m[mine], self.max_error_m[mine]):
            ok = np.isfinite(column)
            total = np.bincount(flat[ok], column[ok], minlength=n_cells)
            count = np.bincount(flat[ok], minlength=n_cells)
            means = np.where(count > 0, total / np.maximum(count, 1), np.nan)
            out.append(means.reshape(shape))
        return a_values, tau_values, out[0], out[1]

    def write_csv(self, path: str | Path) -> None:
        """Write ``robustness.csv`` with exactly the columns :data:`COLUMNS`."""
        with Path(path).open("w", newline="", encoding="utf-8") as handle:
            writer = csv.writer(handle)
            writer.writerow(COLUMNS)
            for row in zip(
                self.method,
                self.a,
                self.tau_s,
                self.replicate,
                self.mean_error_m,
                self.max_error_m,
                strict=True,
            ):
                writer.writerow(
                    [
                        row[0],
                        f"{row[1]:.6g}",
                        f"{row[2]:.6g}",
                        int(row[3]),
                        "" if not np.isfinite(row[4]) else f"{row[4]:.6e}",
                        "" if not np.isfinite(row[5]) else f"{row[5]:.6e}",
                    ]
                )


def read_robustness_csv(path: str | Path) -> RobustnessTable:
    """Read a ``robustness.csv`` written by :meth:`RobustnessTable.write_csv`.

    Raises
    ------
    InvalidFileError
        When the header or a value is not as expected.
    """
    path = Path(path)
    with path.open(newline="", encoding="utf-8") as handle:
        rows = list(csv.reader(handle))
    if not rows or tuple(rows[0][: len(COLUMNS)]) != COLUMNS:
        raise InvalidFileError(
            f"Expected the header {','.join(COLUMNS)}, but got "
            f"{','.join(rows[0]) if rows else 'an empty file'}",
            path=str(path),
            hint="give a robustness.csv written by crowdmocap evaluate robustness",
        )
    body = [r for r in rows[1:] if r]
    try:
        columns = list(zip(*body, strict=True)) if body else [()] * len(COLUMNS)
        return RobustnessTable(
            method=np.array(columns[0], dtype=str),
            a=np.array(columns[1], dtype=float),
            tau_s=np.array(columns[2], dtype=float),
            replicate=np.array(columns[3], dtype=np.int64),
            mean_error_m=np.array([float(v) if v else np.nan for v in columns[4]]),
            max_error_m=np.array([float(v) if v else np.nan for v in columns[5]]),
        )
    except ValueError as exc:
        raise InvalidFileError(
            f"Expected numbers in the robustness table, but reading failed: {exc}",
            path=str(path),
        ) from exc


#: A measured table shipped with the package (``evaluate robustness`` defaults).
DEFAULT_TABLE: Final = "robustness_default.csv"


def default_table() -> RobustnessTable | None:
    """The robustness table measured with the default options, or None when absent.

    It was written by ``crowdmocap evaluate robustness`` (default grid and scene) and
    ships beside this module; its facts are in ``robustness_default.json``.
    """
    from importlib import resources

    resource = resources.files("crowdmocap.evaluation").joinpath(DEFAULT_TABLE)
    if not resource.is_file():
        return None
    with resources.as_file(resource) as path:
        return read_robustness_csv(path)


def _interp_grid(x: FloatArray, y: FloatArray, values: FloatArray, qx: float, qy: float) -> float:
    """Bilinear interpolation on a rectangular grid, clipped to its range, NaN-aware."""
    qx = float(np.clip(qx, x[0], x[-1]))
    qy = float(np.clip(qy, y[0], y[-1]))
    along_x = []
    for j in range(y.size):
        ok = np.isfinite(values[:, j])
        along_x.append(np.interp(qx, x[ok], values[ok, j]) if ok.any() else np.nan)
    column = np.asarray(along_x)
    ok = np.isfinite(column)
    return float(np.interp(qy, y[ok], column[ok])) if ok.any() else float("nan")


def expected_error(
    table: RobustnessTable,
    loss_share: float,
    mean_loss_s: float,
    *,
    method: str = "default",
) -> tuple[float, float]:
    """Expected mean and maximum error for a participant's marker loss.

    Interpolates the replicate means of the robustness table bilinearly in ``a`` and
    ``log(tau)``; queries outside the grid take the value at its edge.

    Parameters
    ----------
    table
        A robustness table (:func:`run_robustness_grid` or :func:`read_robustness_csv`).
    loss_share
        Share of the participant's marker samples that are missing, in ``[0, 1]``.
    mean_loss_s
        Mean duration of the participant's gaps in seconds.
    method
        Method whose rows are used.

    Returns
    -------
    mean, max
        Expected mean and maximum horizontal error in metres.
    """
    if not np.isfinite(loss_share) or not np.isfinite(mean_loss_s) or mean_loss_s <= 0:
        raise InvalidDataError(
            "Expected a finite loss share and a positive mean loss duration, but got "
            f"{loss_share} and {mean_loss_s}."
        )
    a_values, tau_values, mean_grid, max_grid = table.cell_means(method)
    log_tau = np.log(tau_values)
    q = float(np.log(mean_loss_s))
    return (
        _interp_grid(a_values, log_tau, mean_grid, loss_share, q),
        _interp_grid(a_values, log_tau, max_grid, loss_share, q),
    )


# --------------------------------------------------------------------------- scene
def synthetic_markers(
    *,
    n_participants: int,
    duration_s: float,
    frame_rate: float,
    noise_m: float,
    radius_m: float = 2.0,
    rng: np.random.Generator,
) -> tuple[MarkerSet, Lane]:
    """Fully visible participants walking a ring, single file, as rigid rigs with gait.

    Everyone follows the same smooth speed profile with a delay, so nobody overtakes;
    the rig sways sideways and bobs at the step frequency, and the shoulders yaw.

    Returns
    -------
    marker_set, lane
        Markers in the lane frame (``H, L, R, N``) and the ring.
    """
    n_frames = round(duration_s * frame_rate)
    t = np.arange(n_frames) / frame_rate
    spacing = 2 * np.pi / n_participants
    lag = rng.uniform(0.5, 1.5, n_participants).cumsum()
    phase = rng.uniform(0, 2 * np.pi)
    # Common speed profile (m/s), delayed for each participant: stop-and-go-ish.
    tt = t[:, None] - lag[None, :]
    speed = 0.7 + 0.4 * np.sin(2 * np.pi * tt / 11.0 + phase) + 0.1 * np.sin(2 * np.pi * tt / 3.7)
    speed = np.clip(speed, 0.05, None)
    theta = spacing * np.arange(n_participants) + np.cumsum(speed, axis=0) / frame_rate / radius_m
    step = 1.8 * np.clip(speed / 1.1, 0.3, 1.2)
    gait = np.cumsum(2 * np.pi * step, axis=0) / frame_rate + rng.uniform(0, 2 * np.pi)
    offset = rng.normal(0, 0.05, n_participants)
    r = radius_m + offset + 0.02 * np.sin(gait / 2)
    height = rng.normal(1.0, 0.04, n_participants)
    centre = np.stack(
        (r * np.cos(theta), r * np.sin(theta), 0.02 * np.sin(gait) * height), axis=-1
    )
    heading = theta + np.pi / 2 + np.deg2rad(6.0) * np.sin(gait / 2)
    # Rig in the body frame (forward, left, up), scaled by each person's size.
    rig = np.array(
        [[0.04, 0.0, 1.72], [-0.01, 0.19, 1.45], [-0.01, -0.19, 1.45], [-0.07, -0.09, 1.48]]
    )
    rig = rig[None, :, :] * height[:, None, None]  # (P, 4, 3)
    cos, sin = np.cos(heading)[..., None], np.sin(heading)[..., None]  # (F, P, 1)
    x = centre[..., 0:1] + cos * rig[None, :, :, 0] - sin * rig[None, :, :, 1]
    y = centre[..., 1:2] + sin * rig[None, :, :, 0] + cos * rig[None, :, :, 1]
    z = centre[..., 2:3] + rig[None, :, :, 2]
    positions = np.stack((x, y, z), axis=-1) + rng.normal(
        0, noise_m, (n_frames, n_participants, 4, 3)
    )
    names = tuple(f"P{i + 1:02d}" for i in range(n_participants))
    return MarkerSet(frame_rate, names, DEFAULT_MARKERS, positions), CircleLane(radius_m)


def _simulated_markers(
    options: RobustnessOptions, rng: np.random.Generator
) -> tuple[MarkerSet, Lane]:
    from crowdmocap.simulation import SceneOptions, simulate_trial

    scene = SceneOptions(
        n_participants=options.n_participants,
        duration_s=options.duration_s,
        frame_rate=options.frame_rate,
        radius_m=options.radius_m,
        noise_m=0.0,
        loss_model="markov",
        markov_a=0.0,
        flicker_a=0.0,
        short_ghost_rate_hz=0.0,
        n_static_ghosts=0,
    )
    trial = simulate_trial(scene, rng=rng)
    true = np.asarray(trial.markers_true, dtype=np.float64)
    positions = true + rng.normal(0, options.noise_m, true.shape)
    names = trial.trajectories.participants
    return MarkerSet(options.frame_rate, names, DEFAULT_MARKERS, positions), trial.lane


def fully_visible_markers(
    options: RobustnessOptions, *, rng: np.random.Generator
) -> tuple[MarkerSet, Lane, str]:
    """Build the fully visible marker set of the experiment.

    Returns
    -------
    marker_set, lane, scene
        The markers (lane frame), the lane and the scene used (``"simulator"`` or
        ``"synthetic"``).
    """
    if options.scene in ("auto", "simulator"):
        try:
            marker_set, lane = _simulated_markers(options, rng)
        except ImportError:
            if options.scene == "simulator":
                raise
        else:
            return marker_set, lane, "simulator"
    marker_set, lane = synthetic_markers(
        n_participants=options.n_participants,
        duration_s=options.duration_s,
        frame_rate=options.frame_rate,
        noise_m=options.noise_m,
        radius_m=options.radius_m,
        rng=rng,
    )
    return marker_set, lane, "synthetic"


# --------------------------------------------------------------------------- cells
def horizontal_error(reference: FloatArray, estimate: Trajectories) -> tuple[float, float]:
    """Mean and maximum horizontal distance between ``(n_frames, n_participants, 3)`` arrays.

    Frames where the estimate is missing are left out of both (NaN when all are).
    """
    distance = np.linalg.norm(estimate.positions[..., :2] - reference[..., :2], axis=-1)
    values = distance[np.isfinite(distance)]
    if values.size == 0:
        return float("nan"), float("nan")
    return float(values.mean()), float(values.max())


def estimate_positions(marker_set: MarkerSet, lane: Lane, method: str) -> Trajectories:
    """The package's position estimation (:mod:`crowdmocap.reconstruction`) by method."""
    from crowdmocap.reconstruction import estimate_trajectories_with_report
    from crowdmocap.reconstruction.options import EstimationOptions

    trajectories, _ = estimate_trajectories_with_report(
        marker_set, lane, options=EstimationOptions(), method=method
    )
    return trajectories


#: Worker state: the full marker set, the lane, the reference (set by ``_init``).
_STATE: dict[str, object] = {}


def _init(
    marker_set: MarkerSet, lane: Lane, methods: tuple[str, ...], estimator: Estimator
) -> None:
    _STATE["estimator"] = estimator
    _STATE["marker_set"] = marker_set
    _STATE["lane"] = lane
    _STATE["methods"] = methods
    _STATE["reference"] = np.nanmean(marker_set.positions, axis=2)


def _run_task(
    task: tuple[float, float, int, int],
) -> list[tuple[str, float, float, int, float, float]]:
    from crowdmocap.simulation.marker_loss import markov_visibility

    a, tau, replicate, seed = task
    marker_set = cast(MarkerSet, _STATE["marker_set"])
    lane = cast(Lane, _STATE["lane"])
    reference = cast(FloatArray, _STATE["reference"])
    methods = cast(tuple[str, ...], _STATE["methods"])
    estimator = cast(Estimator, _STATE["estimator"])
    rng = np.random.default_rng(seed)
    n_frames, n_people, n_markers, _ = marker_set.positions.shape
    visible = markov_visibility(
        n_frames,
        n_people * n_markers,
        a=a,
        tau_s=tau,
        frame_rate=marker_set.frame_rate,
        rng=rng,
    ).reshape(n_frames, n_people, n_markers)
    degraded = marker_set.with_positions(
        np.where(visible[..., None], marker_set.positions, np.nan)
    )
    rows = []
    for method in methods:
        mean, worst = horizontal_error(reference, estimator(degraded, lane, method))
        rows.append((method, a, tau, replicate, mean, worst))
    return rows


def run_robustness_grid(
    options: RobustnessOptions,
    *,
    rng: np.random.Generator,
    marker_set: MarkerSet | None = None,
    lane: Lane | None = None,
    on_progress: ProgressCallback | None = None,
    estimator: Estimator | None = None,
) -> RobustnessTable:
    """Run the robustness experiment over the grid of ``options``.

    Parameters
    ----------
    options
        The grid, the scene and the number of worker processes.
    rng
        Source of randomness (scene and losses).
    marker_set, lane
        A fully visible marker set (lane frame) and its lane to use instead of
        building one from ``options``.
    on_progress
        Called with ``(replicates done, replicates in all)`` after each replicate.
    estimator
        The position estimation to evaluate (default :func:`estimate_positions`); it
        must be a module-level function when ``options.workers > 1``.

    Returns
    -------
    RobustnessTable
        One row per method, cell and replicate, in grid order.
    """
    estimator = estimator or estimate_positions
    scene = "given"
    if marker_set is None or lane is None:
        marker_set, lane, scene = fully_visible_markers(options, rng=rng)
    tasks: list[tuple[float, float, int, int]] = []
    seeds = rng.integers(0, 2**63 - 1, size=options.n_cells * options.n_replicates)
    for a in options.loss_shares:
        for tau in options.mean_losses_s:
            for replicate in range(options.n_replicates):
                tasks.append((float(a), float(tau), replicate, int(seeds[len(tasks)])))
    results: list[list[tuple[str, float, float, int, float, float]]] = []
    workers = min(options.workers, len(tasks), os.cpu_count() or 1)
    if workers <= 1:
        _init(marker_set, lane, options.methods, estimator)
        try:
            for task in tasks:
                results.append(_run_task(task))
                if on_progress is not None:
                    on_progress(len(results), len(tasks))
        finally:
            _STATE.clear()
    else:
        with ProcessPoolExecutor(
            max_workers=workers,
            initializer=_init,
            initargs=(marker_set, lane, options.methods, estimator),
        ) as pool:
            for rows in pool.map(_run_task, tasks, chunksize=1):
                results.append(rows)
                if on_progress is not None:
                    on_progress(len(results), len(tasks))
    flat = [row for rows in results for row in rows]
    order = sorted(range(len(flat)), key=lambda i: options.methods.index(flat[i][0]))
    flat = [flat[i] for i in order]
    columns: Sequence[tuple[object, ...]] = list(zip(*flat, strict=True))
    return RobustnessTable(
        method=np.array(columns[0], dtype=str),
        a=np.array(columns[1], dtype=float),
        tau_s=np.array(columns[2], dtype=float),
        replicate=np.array(columns[3], dtype=np.int64),
        mean_error_m=np.array(columns[4], dtype=float),
        max_error_m=np.array(columns[5], dtype=float),
        info={
            "scene": scene,
            "n_participants": marker_set.n_participants,
            "n_frames": marker_set.n_frames,
            "frame_rate": marker_set.frame_rate,
            "duration_s": marker_set.n_frames / marker_set.frame_rate,
            "n_replicates": options.n_replicates,
            "loss_shares": list(options.loss_shares),
            "mean_losses_s": list(options.mean_losses_s),
            "methods": list(options.methods),
            "workers": workers,
        },
    )
