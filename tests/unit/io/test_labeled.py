"""Labeled input (``Subject:Marker``) and the labeled C3D export."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from crowdmocap.data import STATUS_LABELED, STATUS_UNASSIGNED, Capture, Labeling
from crowdmocap.errors import InvalidDataError
from crowdmocap.io import (
    is_unlabeled_name,
    labeling_from_labels,
    read_c3d,
    write_c3d,
    write_labeled_c3d,
)


def _capture(labels: list[str], runs: list[list[tuple[int, int]]], n_frames: int = 20) -> Capture:
    positions = np.full((n_frames, len(labels), 3), np.nan)
    for point, point_runs in enumerate(runs):
        for start, stop in point_runs:
            positions[start:stop, point] = [point + 1.0, 0.5, 1.5]
    return Capture.from_dense(positions, labels, 50.0)


def test_unlabeled_names() -> None:
    assert all(is_unlabeled_name(n) for n in ("*12", "U7", "", "  ", "*0", "Unlabeled 3"))
    assert not any(is_unlabeled_name(n) for n in ("Alice:H", "LASI", "U", "*a"))


def test_labeled_capture_merges_points_that_do_not_overlap() -> None:
    labels = ["Bob:H", "Alice:H", "*3", "Bob:L", "Bob:H"]
    runs = [[(0, 5)], [(0, 20)], [(2, 4)], [(0, 20)], [(5, 9), (12, 20)]]
    labeling = labeling_from_labels(_capture(labels, runs))
    assert labeling is not None
    assert labeling.participants == ("Bob", "Alice")
    status = dict(
        zip(labeling.capture.fragment_point.tolist(), labeling.status.tolist(), strict=True)
    )
    assert status[2] == STATUS_UNASSIGNED
    assert status[0] == STATUS_LABELED
    markers = labeling.marker_set()
    # Bob's head: points 0 and 4 together cover frames 0-8 and 12-19.
    bob_head = ~np.isnan(markers.positions[:, 0, 0, 0])
    np.testing.assert_array_equal(np.flatnonzero(~bob_head), [9, 10, 11])


def test_overlapping_points_raise_naming_both() -> None:
    labels = ["Bob:H", "Bob:H"]
    runs = [[(0, 10)], [(7, 15)]]
    with pytest.raises(InvalidDataError, match=r"Points 0 and 1, both labeled 'Bob:H',.*frame 7"):
        labeling_from_labels(_capture(labels, runs))


def test_raw_or_foreign_labels_give_none() -> None:
    assert labeling_from_labels(_capture(["*0", "*1"], [[(0, 5)], [(0, 5)]])) is None
    assert labeling_from_labels(_capture(["Bob:H", "LASI"], [[(0, 5)], [(0, 5)]])) is None
    assert labeling_from_labels(_capture(["Bob:H", "Bob:X"], [[(0, 5)], [(0, 5)]])) is None
    custom = labeling_from_labels(_capture(["Bob:X"], [[(0, 5)]]), markers=("X",))
    assert custom is not None


def test_write_labeled_c3d(tmp_path: Path, rng: np.random.Generator) -> None:
    labels = ["*0", "*1", "*2"]
    capture = _capture(labels, [[(0, 8), (10, 20)], [(0, 20)], [(3, 6)]], n_frames=20)
    capture = capture.with_samples(capture.samples + rng.normal(size=capture.samples.shape))
    capture = Capture(
        capture.frame_rate,
        capture.n_frames,
        capture.labels,
        capture.fragment_point,
        capture.fragment_start,
        capture.fragment_offset,
        capture.samples,
        first_frame=33,
        units="cm",
    )
    # Split fragment 1 (point 1) at its 6th sample: both halves go to different markers.
    split, _ = capture.split_fragments(np.array([int(capture.fragment_offset[2]) + 6]))
    assert split.n_fragments == 5
    # fragments: p0 [0,8), p0 [10,20), p1 [0,6), p1 [6,20), p2 [3,6)
    labeling = Labeling(
        capture=split.with_samples(split.samples * 0),  # aligned samples are not written
        participants=("P01",),
        markers=("H", "L", "R", "N"),
        participant=np.array([0, 0, 0, 0, -1]),
        marker=np.array([0, 0, 1, 2, -1]),
        status=np.array([0, 0, 0, 0, 2], dtype=np.int8),
    )
    path = tmp_path / "labeled.c3d"
    write_labeled_c3d(path, labeling, capture)
    back = read_c3d(path)
    assert back.labels == ("P01:H", "P01:L", "P01:R", "P01:N")
    assert back.units == "cm"
    assert back.first_frame == 33
    assert back.frame_rate == 50.0
    dense, source = back.dense(), capture.dense()
    np.testing.assert_allclose(dense[:, 0], source[:, 0], rtol=1e-6)  # H = point 0
    np.testing.assert_allclose(dense[:6, 1], source[:6, 1], rtol=1e-6)
    assert np.isnan(dense[6:, 1]).all()
    np.testing.assert_allclose(dense[6:, 2], source[6:, 1], rtol=1e-6)
    assert np.isnan(dense[:, 3]).all()
    assert back.n_samples == 18 + 20


def test_write_c3d_rejects_wrong_labels(tmp_path: Path) -> None:
    capture = _capture(["*0"], [[(0, 5)]])
    with pytest.raises(InvalidDataError, match="labels"):
        write_c3d(tmp_path / "x.c3d", capture, labels=["a", "b"])
    with pytest.raises(InvalidDataError, match="units"):
        write_c3d(tmp_path / "x.c3d", capture, units="inch")
