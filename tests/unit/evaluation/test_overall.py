"""The overall evaluation (paper 4.2): degradation and theta/r comparison."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import ks_2samp

from crowdmocap.data import STATUS_GHOST, STATUS_LABELED, Capture, Labeling, Trajectories
from crowdmocap.evaluation.overall import (
    compare_theta_r,
    degrade_capture,
    degrade_visibility,
    run_lengths,
)
from crowdmocap.geometry.lane import Alignment


def test_run_lengths_by_hand() -> None:
    mask = np.array([[1, 0], [1, 1], [0, 1], [1, 1], [1, 0]], dtype=bool)
    # column 0: runs 2, 2 (gaps: 1 inner); column 1: runs 3 (gaps: 1 at each end)
    assert run_lengths(mask).tolist() == [2, 2, 3]
    assert run_lengths(mask, value=False).tolist() == [1, 1, 1]
    assert run_lengths(mask, value=False, inner=True).tolist() == [1]


def test_degradation_matches_missing_share_and_fragment_durations(
    rng: np.random.Generator,
) -> None:
    # Target: fragments lognormal around 0.5 s, gaps around 0.3 s at 120 Hz.
    fragments = np.maximum(1, rng.lognormal(np.log(60), 0.8, 3000)).astype(np.int64)
    gaps = np.maximum(1, rng.lognormal(np.log(36), 0.6, 3000)).astype(np.int64)
    full = np.ones((7200, 16, 4), dtype=bool)  # a fully visible good trial, 60 s
    keep, info = degrade_visibility(full, fragments, gaps, 0.32, rng=rng)
    assert keep.shape == full.shape
    assert 1 - keep.mean() == pytest.approx(0.32, abs=0.005)
    assert info["missing_share"] == pytest.approx(1 - keep.mean())
    inner = run_lengths(keep)
    assert ks_2samp(inner, fragments).statistic < 0.05  # same durations


def test_degradation_stays_within_the_good_visibility(rng: np.random.Generator) -> None:
    # The good trial misses about 8 %: runs of about 4 s, gaps of about 0.3 s.
    visible = np.ones((7200, 32), dtype=bool)
    for column in range(32):
        for start in rng.integers(0, 7200, 14):
            visible[start : start + rng.integers(10, 60), column] = False
    fragments = np.maximum(1, rng.lognormal(np.log(80), 0.7, 2000)).astype(np.int64)
    gaps = np.maximum(1, rng.lognormal(np.log(40), 0.6, 2000)).astype(np.int64)
    keep, info = degrade_visibility(visible, fragments, gaps, 0.35, rng=rng)
    assert not np.any(keep & ~visible)
    assert 1 - keep.mean() == pytest.approx(0.35, abs=0.006)
    # Runs cut short by the good trial's own gaps are compensated: same durations.
    assert info["fragment_duration_ks"] < 0.08
    assert ks_2samp(run_lengths(keep), fragments).statistic == pytest.approx(
        info["fragment_duration_ks"]
    )
    # A target below what the good trial already misses leaves it as it is.
    same, info = degrade_visibility(visible, fragments, gaps, 0.01, rng=rng)
    np.testing.assert_array_equal(same, visible)
    assert info["gap_scale"] == 0.0


def test_degrade_capture_splits_fragments_and_keeps_ghosts() -> None:
    # Fragment 0: participant 0 marker 0, frames 0-5; fragment 1: a ghost, frames 2-3.
    samples = np.arange(8 * 3, dtype=float).reshape(8, 3)
    cap = Capture(
        frame_rate=100.0,
        n_frames=6,
        labels=("*0", "*1"),
        fragment_point=np.array([0, 1]),
        fragment_start=np.array([0, 2]),
        fragment_offset=np.array([0, 6, 8]),
        samples=samples,
    )
    labeling = Labeling(
        cap,
        ("A",),
        ("H", "L", "R", "N"),
        np.array([0, -1]),
        np.array([0, -1]),
        np.array([STATUS_LABELED, STATUS_GHOST], dtype=np.int8),
    )
    keep = np.ones((6, 1, 4), dtype=bool)
    keep[2:4, 0, 0] = False  # remove frames 2 and 3 of the labeled marker
    shift = Alignment(np.eye(3), np.array([1.0, 0.0, 0.0]))  # lane = input + (1, 0, 0)
    out = degrade_capture(labeling, shift, keep)
    # Expected fragments: frames 0-1 (rows 0, 1), frames 4-5 (rows 4, 5), the ghost (6, 7).
    assert out.n_fragments == 3
    assert out.fragment_start.tolist() == [0, 4, 2]
    assert out.fragment_length.tolist() == [2, 2, 2]
    assert out.labels == ("*0", "*1", "*2")
    np.testing.assert_allclose(out.samples, samples[[0, 1, 4, 5, 6, 7]] - [1.0, 0.0, 0.0])


def _trajectories(positions: np.ndarray, names: tuple[str, ...]) -> Trajectories:
    shape = positions.shape[:2]
    return Trajectories(
        120.0, names, positions, np.zeros(shape, np.int8), np.full(shape, 4, np.int8)
    )


def test_theta_r_differences_by_hand() -> None:
    # Two participants on a 2 m ring; the estimate is 0.01 rad ahead and 5 cm outside,
    # with the participants listed in the other order.
    n = 50
    theta = np.stack((np.linspace(0, 1, n), np.linspace(3, 4, n)), axis=1)
    ref = np.stack((2 * np.cos(theta), 2 * np.sin(theta), np.zeros_like(theta)), axis=-1)
    moved = theta + 0.01
    est = np.stack((2.05 * np.cos(moved), 2.05 * np.sin(moved), np.zeros_like(theta)), axis=-1)
    est = est[:, ::-1]
    est[10, 0] = np.nan  # a missing frame is left out
    result = compare_theta_r(_trajectories(ref, ("A", "B")), _trajectories(est, ("Y", "X")))
    assert result["participant_match"] == {"A": "X", "B": "Y"}
    assert result["n_compared"] == 2 * n - 1
    assert result["theta_mean_diff_rad"] == pytest.approx(0.01)
    assert result["theta_max_rad"] == pytest.approx(0.01)
    assert result["theta_std_rad"] == pytest.approx(0.0, abs=1e-9)
    assert result["r_mean_diff_m"] == pytest.approx(0.05)
    assert result["r_signed_mean_m"] == pytest.approx(0.05)


def test_theta_difference_wraps_around() -> None:
    ref = np.array([[[2.0 * np.cos(-0.005), 2.0 * np.sin(-0.005), 0.0]]])
    est = np.array([[[2.0 * np.cos(0.005), 2.0 * np.sin(0.005), 0.0]]])
    result = compare_theta_r(_trajectories(ref, ("A",)), _trajectories(est, ("B",)))
    assert result["theta_mean_diff_rad"] == pytest.approx(0.01)


def test_overall_end_to_end_on_small_simulated_trials() -> None:
    from crowdmocap.evaluation.overall import run_overall_evaluation, simulate_good_and_bad

    rng = np.random.default_rng(0)
    good, bad = simulate_good_and_bad(
        rng=rng, good_participants=6, bad_participants=14, duration_s=8.0
    )
    steps: list[str] = []
    result = run_overall_evaluation(
        good, bad, rng=rng, good_participants=6, bad_participants=14, on_step=steps.append
    )
    assert len(steps) == 4
    assert result["n_matched"] == 6
    assert result["missing_share_degraded"] == pytest.approx(
        max(result["missing_share_bad"], result["missing_share_good"]), abs=0.006
    )
    for key in ("theta_mean_diff_rad", "theta_std_rad", "theta_max_rad"):
        assert 0 <= result[key] < 0.1
    assert 0 <= result["r_mean_diff_m"] <= result["r_max_m"] < 0.5
