"""Vicon Nexus trajectories CSV export."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from crowdmocap.errors import InvalidFileError
from crowdmocap.io import UnitsWarning, labeling_from_labels, read_capture, read_nexus_csv

NEXUS = """Devices
100
,,Force Plate 1
Frame,Sub Frame,Fx
,,N
1,0,0.5

Trajectories
100
,,Alice:H,,,Alice:L,,,*12,,
Frame,Sub Frame,X,Y,Z,X,Y,Z,X,Y,Z
,,mm,mm,mm,mm,mm,mm,mm,mm,mm
10,0,1000,2000,1500,1100,2000,1400,,,
11,0,1001,2001,1501,,,,5,6,7
12,0,1002,2002,1502,1102,2002,1402,0,0,0
13,0,1003,2003,1503,1103,2003,1403,8,9,10

Model Outputs
100
"""


def test_read_nexus_csv(tmp_path: Path) -> None:
    path = tmp_path / "trial.csv"
    path.write_text(NEXUS)
    capture = read_capture(path)
    assert capture.labels == ("Alice:H", "Alice:L", "*12")
    assert capture.frame_rate == 100.0
    assert capture.n_frames == 4
    assert capture.first_frame == 10
    assert capture.units == "mm"
    dense = capture.dense()
    np.testing.assert_allclose(dense[0, 0], [1.0, 2.0, 1.5])
    np.testing.assert_allclose(dense[3, 2], [0.008, 0.009, 0.010])
    missing = np.isnan(dense[..., 0])
    # Empty cells and (0, 0, 0) are missing.
    np.testing.assert_array_equal(
        missing,
        [[False, False, True], [False, True, False], [False, False, True], [False, False, False]],
    )
    # Alice:L has two fragments, *12 two fragments.
    np.testing.assert_array_equal(capture.fragment_point, [0, 1, 1, 2, 2])
    np.testing.assert_array_equal(capture.fragment_start, [0, 0, 2, 1, 3])
    labeling = labeling_from_labels(capture)
    assert labeling is not None
    assert labeling.participants == ("Alice",)


def test_nexus_units_and_override(tmp_path: Path) -> None:
    path = tmp_path / "trial.csv"
    path.write_text(NEXUS.replace("mm", ""))
    with pytest.warns(UnitsWarning):
        assert read_nexus_csv(path).units == "mm"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        capture = read_nexus_csv(path, units="m")
    np.testing.assert_allclose(capture.dense()[0, 0], [1000.0, 2000.0, 1500.0])


def test_nexus_without_section(tmp_path: Path) -> None:
    path = tmp_path / "trial.csv"
    path.write_text("Devices\n100\n")
    with pytest.raises(InvalidFileError, match="Trajectories"):
        read_capture(path)
    path.write_text("Trajectories\nabc\n,,A:H\nFrame,Sub Frame,X,Y,Z\n,,mm,mm,mm\n")
    with pytest.raises(InvalidFileError, match="frame rate"):
        read_capture(path)
