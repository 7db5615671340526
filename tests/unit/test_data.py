from __future__ import annotations

import numpy as np
import pytest

from crowdmocap.data import STATUS_LABELED, Capture, Labeling, find_runs
from crowdmocap.errors import InvalidDataError


def test_find_runs_on_hand_mask() -> None:
    starts, stops = find_runs(np.array([0, 1, 1, 0, 1, 0, 0, 1], dtype=bool))
    assert starts.tolist() == [1, 4, 7]
    assert stops.tolist() == [3, 5, 8]


def test_from_dense_makes_one_fragment_per_run_and_round_trips(rng: np.random.Generator) -> None:
    dense = rng.normal(size=(10, 3, 3))
    dense[2:4, 0] = np.nan
    dense[:, 1] = np.nan
    dense[5, 2, 1] = np.nan
    cap = Capture.from_dense(dense, ["a", "b", "c"], 100.0)
    assert cap.fragment_point.tolist() == [0, 0, 2, 2]
    assert cap.fragment_start.tolist() == [0, 4, 0, 6]
    assert cap.fragment_length.tolist() == [2, 6, 5, 4]
    back = cap.dense()
    expected = np.where(np.isfinite(dense).all(axis=2, keepdims=True), dense, np.nan)
    np.testing.assert_array_equal(back, expected)


def test_split_and_select_keep_samples() -> None:
    dense = np.arange(30, dtype=float).reshape(10, 1, 3)
    cap = Capture.from_dense(dense, ["a"], 10.0)
    split, parent = cap.split_fragments(np.array([4, 7]))
    assert split.fragment_start.tolist() == [0, 4, 7]
    assert parent.tolist() == [0, 0, 0]
    np.testing.assert_array_equal(split.samples, cap.samples)
    only = split.select_fragments(np.array([False, True, False]))
    np.testing.assert_array_equal(only.samples, dense[4:7, 0])


def test_capture_rejects_fragment_beyond_frames() -> None:
    with pytest.raises(InvalidDataError, match="within"):
        Capture(10.0, 3, ("a",), np.array([0]), np.array([2]), np.array([0, 2]), np.zeros((2, 3)))


def test_labeling_refuses_two_fragments_on_one_marker() -> None:
    dense = np.zeros((4, 2, 3)) + 1.0
    cap = Capture.from_dense(dense, ["a", "b"], 10.0)
    lab = Labeling(
        cap,
        ("P1",),
        ("H", "L", "R", "N"),
        participant=np.array([0, 0]),
        marker=np.array([0, 0]),
        status=np.array([STATUS_LABELED, STATUS_LABELED]),
    )
    with pytest.raises(InvalidDataError, match="Two fragments hold marker H"):
        lab.marker_set()


def test_labeling_accepts_one_marker_over_several_fragments_of_others() -> None:
    """A long fragment of one participant must not make another's fragments clash."""
    dense = np.full((10, 3, 3), np.nan)
    dense[:, 0] = 1.0  # P1:H on every frame
    dense[0:4, 1] = 2.0  # P2:H, first piece
    dense[5:9, 2] = 3.0  # P2:H, second piece (another point)
    cap = Capture.from_dense(dense, ["a", "b", "c"], 10.0)
    lab = Labeling(
        cap,
        ("P1", "P2"),
        ("H", "L", "R", "N"),
        participant=np.array([0, 1, 1]),
        marker=np.array([0, 0, 0]),
        status=np.full(3, STATUS_LABELED),
    )
    positions = lab.marker_set().positions
    assert np.isnan(positions[4, 1, 0]).all()
    assert positions[6, 1, 0, 0] == 3.0
    assert positions[9, 0, 0, 0] == 1.0
