"""The robustness experiment (paper 4.1, Fig. 6) on tiny grids."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from crowdmocap.data import MarkerSet, Trajectories
from crowdmocap.errors import InvalidFileError
from crowdmocap.evaluation.robustness import (
    COLUMNS,
    RobustnessOptions,
    RobustnessTable,
    expected_error,
    read_robustness_csv,
    run_robustness_grid,
    synthetic_markers,
)
from crowdmocap.geometry.lane import Lane


def mean_marker_estimate(marker_set: MarkerSet, lane: Lane, method: str) -> Trajectories:
    """Baseline: mean of the visible markers, linear across gaps (constant at the ends)."""
    seen = marker_set.visible[..., None]
    total = np.where(seen, marker_set.positions, 0.0).sum(axis=2)
    count = seen.sum(axis=2)
    mean = np.where(count > 0, total / np.maximum(count, 1), np.nan)
    t = np.arange(marker_set.n_frames)
    out = np.empty_like(mean)
    for p in range(marker_set.n_participants):
        seen = np.isfinite(mean[:, p, 0])
        for k in range(3):
            out[:, p, k] = np.interp(t, t[seen], mean[seen, p, k])
    shape = out.shape[:2]
    count = marker_set.visible.sum(axis=2).astype(np.int8)
    return Trajectories(
        marker_set.frame_rate, marker_set.participants, out, np.zeros(shape), count
    )


TINY = RobustnessOptions(
    loss_shares=(0.1, 0.7),
    mean_losses_s=(0.1, 1.0),
    n_replicates=3,
    n_participants=3,
    duration_s=6.0,
    scene="synthetic",
)


@pytest.fixture(scope="module")
def tiny_table() -> RobustnessTable:
    rng = np.random.default_rng(7)
    return run_robustness_grid(TINY, rng=rng, estimator=mean_marker_estimate)


def test_synthetic_markers_are_rigid(rng: np.random.Generator) -> None:
    markers, _lane = synthetic_markers(
        n_participants=4, duration_s=5.0, frame_rate=120.0, noise_m=0.0, rng=rng
    )
    assert markers.positions.shape == (600, 4, 4, 3)
    assert markers.visible.all()
    h_l = np.linalg.norm(markers.positions[:, :, 0] - markers.positions[:, :, 1], axis=-1)
    np.testing.assert_allclose(h_l, np.broadcast_to(h_l[0], h_l.shape), atol=1e-9)  # a rigid rig
    r = np.hypot(*np.moveaxis(markers.positions.mean(axis=2)[..., :2], -1, 0))
    assert np.all(np.abs(r - 2.0) < 0.4)  # on the ring


def test_grid_shape_columns_and_methods(tiny_table: RobustnessTable, tmp_path: Path) -> None:
    table = tiny_table
    assert len(table) == 2 * 2 * 2 * 3  # methods x a x tau x replicates
    assert set(table.method.tolist()) == {"default", "paper"}
    assert sorted(set(table.replicate.tolist())) == [0, 1, 2]
    assert table.info["scene"] == "synthetic"
    path = tmp_path / "robustness.csv"
    table.write_csv(path)
    assert path.read_text().splitlines()[0] == ",".join(COLUMNS)
    again = read_robustness_csv(path)
    np.testing.assert_allclose(again.mean_error_m, table.mean_error_m, rtol=1e-6)
    assert again.method.tolist() == table.method.tolist()


def test_error_grows_with_loss(tiny_table: RobustnessTable) -> None:
    _a, _tau, mean, worst = tiny_table.cell_means("default")
    assert np.all(mean[1] > mean[0])  # a = 0.7 worse than a = 0.1, for each tau
    assert np.all(worst[1] > worst[0])
    assert mean[1, 1] > mean[1, 0]  # longer losses are worse
    assert np.all(worst >= mean)


def test_paired_losses_give_equal_rows_for_equal_methods(tiny_table: RobustnessTable) -> None:
    # The baseline ignores the method: both methods see the same losses, so same errors.
    first = tiny_table.method == "default"
    np.testing.assert_array_equal(tiny_table.mean_error_m[first], tiny_table.mean_error_m[~first])


def test_expected_error_interpolates_by_hand() -> None:
    # Cells (a, tau): (0.1, 0.1) 1, (0.5, 0.1) 3, (0.1, 1) 5, (0.5, 1) 7 (max = 10 x mean).
    # At a = 0.3 and tau = sqrt(0.1) (the middle in log tau) the bilinear value is 4.
    a = np.array([0.1, 0.5, 0.1, 0.5])
    tau = np.array([0.1, 0.1, 1.0, 1.0])
    mean = np.array([1.0, 3.0, 5.0, 7.0])
    table = RobustnessTable(np.full(4, "default"), a, tau, np.zeros(4, int), mean, 10 * mean)
    assert expected_error(table, 0.3, np.sqrt(0.1)) == pytest.approx((4.0, 40.0))
    assert expected_error(table, 0.1, 1.0) == pytest.approx((5.0, 50.0))
    assert expected_error(table, 0.95, 5.0) == pytest.approx((7.0, 70.0))  # clipped


def test_bad_csv_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "r.csv"
    path.write_text("a,b\n1,2\n")
    with pytest.raises(InvalidFileError, match="Expected the header"):
        read_robustness_csv(path)


def test_quick_spans_the_paper_range() -> None:
    quick = RobustnessOptions.quick()
    assert min(quick.loss_shares) == 0.05
    assert max(quick.loss_shares) == 0.9
    assert min(quick.mean_losses_s) == 0.1
    assert max(quick.mean_losses_s) == 2.0
    assert quick.n_replicates >= 3


def test_figure_is_written(tiny_table: RobustnessTable, tmp_path: Path) -> None:
    from crowdmocap.plotting.robustness import plot_robustness

    path = tmp_path / "robustness.png"
    figure = plot_robustness(tiny_table, path)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(figure.axes) == 2
    assert len(figure.axes[0].lines) == 2 * 2  # methods x tau


def test_real_estimation_on_a_tiny_grid() -> None:
    options = RobustnessOptions(
        loss_shares=(0.05, 0.8),
        mean_losses_s=(0.5,),
        n_replicates=2,
        n_participants=4,
        duration_s=6.0,
        scene="synthetic",
    )
    table = run_robustness_grid(options, rng=np.random.default_rng(3))
    assert set(table.method.tolist()) == {"default", "paper"}
    assert np.isfinite(table.mean_error_m).all()
    for method in ("default", "paper"):
        _, _, mean, _ = table.cell_means(method)
        assert mean[1, 0] > mean[0, 0]
        assert mean[0, 0] < 0.02  # 5 % short losses: close to the marker mean


def test_default_table_is_a_full_grid_when_shipped() -> None:
    from crowdmocap.evaluation.robustness import default_table

    table = default_table()
    if table is None:
        pytest.skip("no robustness_default.csv shipped")
    for method in ("default", "paper"):
        a, tau, mean, worst = table.cell_means(method)
        assert a[0] == pytest.approx(0.05)
        assert a[-1] == pytest.approx(0.9)
        assert tau[0] == pytest.approx(0.1)
        assert tau[-1] == pytest.approx(2.0)
        assert np.isfinite(mean).all()
        assert np.all(worst >= mean)
        assert mean[-1, -1] > mean[0, 0]  # more and longer losses, larger errors
    low, high = expected_error(table, 0.05, 0.1), expected_error(table, 0.9, 2.0)
    assert high[0] > low[0]
    assert high[1] > low[1]
