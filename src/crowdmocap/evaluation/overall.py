"""Evaluation of the overall method (paper section 4.2).

A trial with good tracking conditions is degraded so that it has the missing share
and the fragment-duration distribution of a trial with bad conditions; both the good
trial and its degraded copy are reconstructed (labeling included) and their
trajectories compared in polar coordinates ``theta`` and ``r`` about the lane centre,
per participant and frame, participants matched up to relabelling. The paper reports
mean differences of 1.13e-2 rad and 6.73e-2 m.

The degradation works on the good trial's labeled marker series: each series gets an
alternating pattern of visible runs, drawn from the bad trial's fragment durations,
and lost runs, drawn from the bad trial's gap durations scaled by one factor (found by
bisection) so that the missing share matches. The pattern is intersected with what
the good trial already misses, which shortens a few fragments; the report gives the
Kolmogorov-Smirnov distance between the degraded and the bad fragment durations.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable
from dataclasses import replace
from typing import Any, Final

import numpy as np
from numpy.typing import NDArray
from scipy.stats import ks_2samp

from crowdmocap.data import STATUS_LABELED, Capture, Labeling, Trajectories
from crowdmocap.errors import InvalidDataError
from crowdmocap.evaluation.metrics import match_by_distance, theta_r_statistics
from crowdmocap.geometry.lane import Alignment

__all__ = [
    "PAPER_OVERALL",
    "compare_theta_r",
    "degrade_capture",
    "degrade_visibility",
    "run_lengths",
    "run_overall_evaluation",
    "simulate_good_and_bad",
]

BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]

#: The figures of the paper's section 4.2, for comparison.
PAPER_OVERALL: Final = {
    "theta_mean_diff_rad": 1.13e-2,
    "theta_std_rad": 7.30e-3,
    "theta_max_rad": 5.02e-2,
    "r_mean_diff_m": 6.73e-2,
    "r_std_m": 6.78e-2,
    "r_max_m": 4.93e-1,
}


def _run_bounds(series: BoolArray) -> tuple[IntArray, IntArray, IntArray]:
    """Series index, start and stop (exclusive) of the True runs of ``(n_series, n)``."""
    n_series, n_frames = series.shape
    padded = np.zeros((n_series, n_frames + 2), dtype=np.int8)
    padded[:, 1:-1] = series
    change = np.diff(padded, axis=1)
    row, start = np.nonzero(change == 1)
    _, stop = np.nonzero(change == -1)
    return row, start, stop


def run_lengths(mask: BoolArray, *, value: bool = True, inner: bool = False) -> IntArray:
    """Lengths of the runs of ``value`` along the first axis of every column.

    Parameters
    ----------
    mask
        ``(n_frames, ...)`` boolean; every trailing index is one series.
    value
        Runs of True (visible fragments) or of False (gaps).
    inner
        Keep only runs that touch neither end of their series (complete runs).

    Returns
    -------
    numpy.ndarray
        Run lengths in frames, series after series.
    """
    mask = np.asarray(mask, dtype=bool)
    series = mask.reshape(mask.shape[0], -1).T  # (n_series, n_frames)
    _, start, stop = _run_bounds(series if value else ~series)
    lengths = (stop - start).astype(np.int64)
    if inner:
        lengths = lengths[(start > 0) & (stop < mask.shape[0])]
    return lengths


def _series_runs(flat: BoolArray) -> list[tuple[IntArray, IntArray]]:
    """Start and stop of the visible runs of every column of ``(n_frames, n_series)``."""
    row, start, stop = _run_bounds(flat.T)
    bounds = np.searchsorted(row, np.arange(flat.shape[1] + 1))
    return [(start[a:b], stop[a:b]) for a, b in itertools.pairwise(bounds)]


def _pattern(
    shape: tuple[int, int],
    runs: list[tuple[IntArray, IntArray]],
    fragments: IntArray,
    gaps: IntArray,
    scale: float,
) -> BoolArray:
    """Cut every visible run into fragments separated by gaps.

    Walking along each run, the next fragment takes the next length of ``fragments``
    (cut short at the end of the run) and is followed by a gap of the next length of
    ``gaps`` times ``scale``; the run's own end is a gap already.
    """
    out = np.zeros(shape, dtype=bool)
    n_draws = fragments.shape[1]
    lost = np.maximum(1, np.rint(scale * gaps)).astype(np.int64)
    for column, (starts, stops) in enumerate(runs):
        frag, gap = fragments[column], lost[column]
        draw = 0
        for start, stop in zip(starts.tolist(), stops.tolist(), strict=True):
            position = start
            while position < stop:
                end = min(position + int(frag[draw]), stop)
                out[position:end, column] = True
                position = end + int(gap[draw])
                draw = (draw + 1) % n_draws
    return out


def degrade_visibility(
    visible: BoolArray,
    fragment_lengths: IntArray,
    gap_lengths: IntArray,
    missing_share: float,
    *,
    rng: np.random.Generator,
    n_corrections: int = 4,
) -> tuple[BoolArray, dict[str, float]]:
    """Remove samples so that the missing share and the fragment durations match a target.

    Every visible run of the good trial is cut into fragments whose lengths are drawn
    from the target's, separated by gaps drawn from the target's and scaled by one
    factor (bisection) so that the missing share matches. Fragments cut short by the
    end of a run bias the durations low; the lengths drawn are corrected by quantile
    mapping (``n_corrections`` rounds) so that the result's durations match.

    Parameters
    ----------
    visible
        ``(n_frames, ...)`` True where the good trial measured a marker; every
        trailing index is one marker series.
    fragment_lengths
        Durations (frames) of the target's fragments (runs of visible samples).
    gap_lengths
        Durations (frames) of the target's gaps (their scale is adjusted).
    missing_share
        Target share of missing samples, in ``[0, 1)``.
    rng
        Source of randomness.
    n_corrections
        Rounds of quantile correction of the fragment lengths drawn.

    Returns
    -------
    keep
        Same shape as ``visible``: True where the degraded trial keeps a sample
        (always within ``visible``).
    info
        ``gap_scale`` (the factor applied to the gap durations), ``missing_share``
        reached and ``fragment_duration_ks`` (Kolmogorov-Smirnov distance between the
        result's fragment durations and the target's).
    """
    visible = np.asarray(visible, dtype=bool)
    target = np.sort(np.asarray(fragment_lengths, dtype=np.int64))
    gaps = np.asarray(gap_lengths, dtype=np.int64)
    if not 0 <= missing_share < 1:
        raise InvalidDataError(f"Expected a missing share in [0, 1), but got {missing_share}.")
    if target.size == 0 or target.min() < 1:
        raise InvalidDataError(
            "Expected at least one target fragment, each of at least one frame."
        )
    if gaps.size == 0:
        gaps = np.ones(1, dtype=np.int64)
    n_frames = visible.shape[0]
    flat = visible.reshape(n_frames, -1)
    own_missing = 1 - float(flat.mean()) if flat.size else 0.0
    if flat.size == 0 or own_missing >= missing_share:
        return visible.copy(), {
            "gap_scale": 0.0,
            "missing_share": own_missing,
            "fragment_duration_ks": float("nan"),
        }
    n_series = flat.shape[1]
    runs = _series_runs(flat)
    n_draws = int(np.ceil(2 * n_frames / (target.mean() + 1))) + 50
    ranks = rng.integers(0, target.size, size=(n_series, n_draws))  # into the sorted pool
    gap_draws = rng.choice(gaps, size=(n_series, n_draws))
    ladder = np.linspace(0, 1, target.size)

    def solve(pool: IntArray) -> tuple[BoolArray, float, float]:
        fragments = pool[ranks]

        def missing(scale: float) -> tuple[float, BoolArray]:
            keep = _pattern(flat.shape, runs, fragments, gap_draws, scale)
            return 1 - float(keep.mean()), keep

        low, high = 0.0, 1.0
        reached, keep = missing(high)
        while reached < missing_share and high < 1e4:
            low, high = high, high * 2
            reached, keep = missing(high)
        for _ in range(30):
            if high - low < 1e-3 * high:
                break
            middle = 0.5 * (low + high)
            share, candidate = missing(middle)
            if share < missing_share:
                low = middle
            else:
                high, reached, keep = middle, share, candidate
        return keep, high, reached

    pool = target.copy()
    best: tuple[tuple[float, float], BoolArray, float, float] | None = None
    for _ in range(n_corrections + 1):
        keep, scale, reached = solve(pool)
        produced = run_lengths(keep)
        distance = float(ks_2samp(produced, target).statistic) if produced.size else 1.0
        # The missing share must match (within half a percent); then the durations.
        rank = (max(abs(reached - missing_share), 0.005), distance)
        if best is None or rank < best[0]:
            best = (rank, keep, scale, reached)
        if produced.size == 0:
            break
        quantiles = np.quantile(produced, ladder)
        pool = np.maximum(1, np.rint(pool * target / np.maximum(quantiles, 1))).astype(np.int64)
        pool = np.sort(pool)
    (_, distance), keep, scale, reached = best  # type: ignore[misc]
    return keep.reshape(visible.shape), {
        "gap_scale": scale,
        "missing_share": reached,
        "fragment_duration_ks": distance,
    }


def degrade_capture(
    labeling: Labeling,
    alignment: Alignment,
    keep: BoolArray,
    *,
    source: str = "degraded",
) -> Capture:
    """A raw capture holding only the kept labeled samples (and every other sample).

    Parameters
    ----------
    labeling
        The good trial's labeling, on its aligned capture (lane frame).
    alignment
        The good trial's alignment, to put the samples back in the input frame.
    keep
        ``(n_frames, n_participants, n_markers)``: True where a labeled sample is kept.
        Ghost and unassigned samples are all kept.
    source
        Description of the capture.

    Returns
    -------
    Capture
        Input-frame samples, one unlabeled point ``*k`` per fragment (a new point each
        time a marker reappears, as Vicon does).
    """
    cap = labeling.capture
    shape = (cap.n_frames, len(labeling.participants), len(labeling.markers))
    keep = np.asarray(keep, dtype=bool)
    if keep.shape != shape:
        raise InvalidDataError(f"Expected keep of shape {shape}, but got {keep.shape}.")
    fragment = cap.sample_fragment()
    frame = cap.sample_frame()
    labeled = labeling.status[fragment] == STATUS_LABELED
    kept = np.ones(cap.n_samples, dtype=bool)
    kept[labeled] = keep[
        frame[labeled], labeling.participant[fragment[labeled]], labeling.marker[fragment[labeled]]
    ]
    first_of_fragment = np.zeros(cap.n_samples, dtype=bool)
    first_of_fragment[cap.fragment_offset[:-1]] = True
    previous_kept = np.concatenate(([False], kept[:-1]))
    starts = kept & (first_of_fragment | ~previous_kept)
    rows = np.flatnonzero(kept)
    new_start = starts[rows]
    if rows.size == 0:
        raise InvalidDataError("The degradation removed every sample.")
    start_rows = np.flatnonzero(new_start)
    offset = np.concatenate((start_rows, [rows.size])).astype(np.int64)
    n_new = start_rows.size
    return Capture(
        frame_rate=cap.frame_rate,
        n_frames=cap.n_frames,
        labels=tuple(f"*{i}" for i in range(n_new)),
        fragment_point=np.arange(n_new, dtype=np.int64),
        fragment_start=frame[rows[start_rows]],
        fragment_offset=offset,
        samples=alignment.invert(cap.samples[rows]),
        first_frame=cap.first_frame,
        units=cap.units,
        software=cap.software,
        source=source,
    )


def compare_theta_r(reference: Trajectories, estimate: Trajectories) -> dict[str, Any]:
    """Differences of ``theta`` and ``r`` about the lane centre, per participant-frame.

    Both trajectories must be in the same frame (the reference's lane frame); only
    their common first frames are compared. Participants are matched up to
    relabelling by :func:`~crowdmocap.evaluation.metrics.match_by_distance` (two
    reconstructions name their participants independently); frames where either is
    missing are left out.

    Returns
    -------
    dict
        ``theta_mean_diff_rad``, ``theta_std_rad``, ``theta_max_rad`` (of the absolute
        wrapped angle difference), ``r_mean_diff_m``, ``r_std_m``, ``r_max_m`` (of the
        absolute radius difference), the signed means (when anything was compared),
        counts and ``participant_match``.
    """
    n = min(reference.n_frames, estimate.n_frames)
    match = match_by_distance(reference.positions[:n], estimate.positions[:n])
    matched = np.flatnonzero(match >= 0)
    ref = reference.positions[:n, matched, :2]
    est = estimate.positions[:n, match[matched], :2]
    theta_ref = np.arctan2(ref[..., 1], ref[..., 0])
    theta_est = np.arctan2(est[..., 1], est[..., 0])
    d_theta = np.angle(np.exp(1j * (theta_est - theta_ref)))
    d_r = np.hypot(est[..., 0], est[..., 1]) - np.hypot(ref[..., 0], ref[..., 1])
    ok = np.isfinite(d_theta) & np.isfinite(d_r)
    out: dict[str, Any] = {
        "n_participants_reference": reference.n_participants,
        "n_participants_estimate": estimate.n_participants,
        "n_matched": int(matched.size),
        "n_compared": int(ok.sum()),
        "participant_match": {
            reference.participants[i]: estimate.participants[int(match[i])] for i in matched
        },
        **theta_r_statistics(d_theta[ok], d_r[ok]),
    }
    if ok.any():
        out["theta_signed_mean_rad"] = float(d_theta[ok].mean())
        out["r_signed_mean_m"] = float(d_r[ok].mean())
    return out


def _in_frame(trajectories: Trajectories, source: Alignment, target: Alignment) -> Trajectories:
    """Move trajectories from ``source``'s lane frame to ``target``'s (same input frame)."""
    positions = target.apply(source.invert(trajectories.positions.reshape(-1, 3)))
    return replace(trajectories, positions=positions.reshape(trajectories.positions.shape))


def _durations(lengths: IntArray, frame_rate: float) -> dict[str, float]:
    if lengths.size == 0:
        return {"n": 0}
    seconds = lengths / frame_rate
    return {
        "n": int(lengths.size),
        "mean_s": float(seconds.mean()),
        "median_s": float(np.median(seconds)),
        "p90_s": float(np.percentile(seconds, 90)),
    }


def run_overall_evaluation(
    good: Capture,
    bad: Capture,
    *,
    rng: np.random.Generator,
    config: Any = None,
    good_participants: int | None = None,
    bad_participants: int | None = None,
    on_step: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Run the paper's overall evaluation on a good and a bad trial.

    Parameters
    ----------
    good, bad
        The captures as read (input frame, metres), raw or labeled.
    rng
        Source of randomness (the degradation).
    config
        Reconstruction settings (``crowdmocap.config.Config``; default ``Config()``).
    good_participants, bad_participants
        Exact participant counts of raw trials, when known.
    on_step
        Called with a plain-words description of each step as it starts.

    Returns
    -------
    dict
        JSON-ready: the figures of :data:`PAPER_OVERALL`, the paper's values, the
        missing shares and fragment durations of the three trials, counts and timings.
    """
    from crowdmocap.config import Config
    from crowdmocap.pipeline import run_reconstruction

    config = config or Config()

    def step(text: str) -> None:
        if on_step is not None:
            on_step(text)

    timings: dict[str, float] = {}
    start = time.perf_counter()
    step("reconstructing the good trial")
    good_result = run_reconstruction(good, config=replace(config, participants=good_participants))
    timings["good_s"] = time.perf_counter() - start
    start = time.perf_counter()
    step("reconstructing the bad trial")
    bad_result = run_reconstruction(bad, config=replace(config, participants=bad_participants))
    timings["bad_s"] = time.perf_counter() - start

    good_visible = good_result.labeling.marker_set().visible
    bad_visible = bad_result.labeling.marker_set().visible
    fragments = run_lengths(bad_visible)
    gaps = run_lengths(bad_visible, value=False, inner=True)
    if gaps.size == 0:
        gaps = run_lengths(bad_visible, value=False)
    target = 1 - float(bad_visible.mean())
    step(f"degrading the good trial to {100 * target:.1f} % missing")
    keep, info = degrade_visibility(good_visible, fragments, gaps, target, rng=rng)
    degraded = degrade_capture(
        good_result.labeling, good_result.alignment, keep, source=f"{good.source} (degraded)"
    )
    start = time.perf_counter()
    step("reconstructing the degraded trial")
    n_good = len(good_result.labeling.participants)
    degraded_result = run_reconstruction(degraded, config=replace(config, participants=n_good))
    timings["degraded_s"] = time.perf_counter() - start

    moved = _in_frame(
        degraded_result.trajectories, degraded_result.alignment, good_result.alignment
    )
    comparison = compare_theta_r(good_result.trajectories, moved)
    degraded_fragments = run_lengths(keep)
    rate = good.frame_rate
    return {
        **{k: comparison.pop(k) for k in PAPER_OVERALL},
        "paper": dict(PAPER_OVERALL),
        **comparison,
        "missing_share_good": 1 - float(good_visible.mean()),
        "missing_share_bad": target,
        "missing_share_degraded": info["missing_share"],
        "gap_scale": info["gap_scale"],
        "fragment_durations_good": _durations(run_lengths(good_visible), rate),
        "fragment_durations_bad": _durations(fragments, bad.frame_rate),
        "fragment_durations_degraded": _durations(degraded_fragments, rate),
        "fragment_duration_ks": info["fragment_duration_ks"],
        "n_participants_good": n_good,
        "n_participants_bad": len(bad_result.labeling.participants),
        "n_frames_good": good.n_frames,
        "n_frames_bad": bad.n_frames,
        "good": good.source,
        "bad": bad.source,
        "timings": timings,
    }


def simulate_good_and_bad(
    *,
    rng: np.random.Generator,
    good_participants: int = 16,
    bad_participants: int = 28,
    duration_s: float = 30.0,
) -> tuple[Capture, Capture]:
    """Simulate a trial with good tracking conditions and one with bad conditions.

    Both use the simulator's camera occlusion model; the bad one is denser.
    """
    from crowdmocap.simulation import SceneOptions, simulate_trial

    good = simulate_trial(
        SceneOptions(n_participants=good_participants, duration_s=duration_s), rng=rng
    )
    bad = simulate_trial(
        SceneOptions(n_participants=bad_participants, duration_s=duration_s), rng=rng
    )
    return (
        replace(good.capture, source=f"simulated {good_participants} participants"),
        replace(bad.capture, source=f"simulated {bad_participants} participants"),
    )
