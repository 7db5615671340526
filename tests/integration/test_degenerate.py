"""Degenerate data (issue 7, item 5): a clear error, or a warning and sensible output.

Every input is built here: simulated trials (``simulate_trial``, whose truth is known),
hand-built scenes (``Capture.from_dense``) and C3D files written with ``write_c3d``.
Trials are a few seconds long so that the whole module runs in about 20 s.
"""

from __future__ import annotations

import csv
import json
from dataclasses import replace
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from crowdmocap.cli import main
from crowdmocap.config import Config
from crowdmocap.data import (
    SOURCE_ABSENT,
    SOURCE_MARKERS,
    STATUS_GHOST,
    STATUS_LABELED,
    Capture,
)
from crowdmocap.errors import CrowdMocapError, InvalidDataError
from crowdmocap.io import write_c3d
from crowdmocap.pipeline import Reconstruction, run_reconstruction
from crowdmocap.simulation import SceneOptions, SimulatedTrial, simulate_trial, write_trial


@cache
def _trial(
    n: int, seconds: float, rate: float, seed: int, labeled: bool = False
) -> SimulatedTrial:
    options = SceneOptions(n_participants=n, duration_s=seconds, frame_rate=rate, labeled=labeled)
    return simulate_trial(options, seed=seed)


def _cli(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    code = main(list(args))
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def _one_error_line(stderr: str, *words: str) -> str:
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1, stderr
    assert lines[0].startswith("crowdmocap: error: "), stderr
    assert "Traceback" not in stderr
    for word in words:
        assert word in lines[0], lines[0]
    return lines[0]


def _listing(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def _rebuild(trial: SimulatedTrial, dense: np.ndarray, labels: tuple[str, ...] | None = None):
    """A capture from a dense array, with the trial's rate and labels."""
    return Capture.from_dense(
        dense, labels or trial.capture.labels, trial.capture.frame_rate, source="built"
    )


# ----------------------------------------------------- zero, one frame, no sample
def _degenerate(kind: str) -> tuple[Capture, str]:
    trial = _trial(3, 2.0, 60.0, 1)
    dense = trial.capture.dense()
    if kind == "zero frames":
        return _rebuild(trial, dense[:0]), "at least 2 frames, but got 0"
    if kind == "one frame":
        return _rebuild(trial, dense[:1]), "at least 2 frames, but got 1"
    if kind == "all samples missing":
        return _rebuild(trial, np.full_like(dense, np.nan)), "no valid marker sample"
    return Capture.from_dense(dense[:, :0], [], 60.0), "no valid marker sample"


KINDS = ["zero frames", "one frame", "all samples missing", "no points"]


@pytest.mark.parametrize("kind", KINDS)
def test_empty_captures_are_refused_by_the_api(kind: str) -> None:
    capture, message = _degenerate(kind)
    with pytest.raises(InvalidDataError, match=message):
        run_reconstruction(capture)


@pytest.mark.parametrize("kind", KINDS)
def test_empty_capture_files_give_one_line(
    kind: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    capture, message = _degenerate(kind)
    path = tmp_path / "trial.c3d"
    write_c3d(path, capture)
    before = path.read_bytes()
    code, _, err = _cli(capsys, "reconstruct", str(path), "--out", str(tmp_path / "out"))
    assert code == 1
    _one_error_line(err, message, "trial.c3d")
    assert _listing(tmp_path) == ["trial.c3d"]
    assert path.read_bytes() == before
    # inspect still describes the file: it is a valid, empty capture.
    code, out, _ = _cli(capsys, "inspect", str(path), "--json")
    assert code == 0
    assert json.loads(out)["n_points"] == capture.n_points


# ------------------------------------------------------------ a single participant
def test_a_single_participant_is_reconstructed() -> None:
    trial = _trial(1, 12.0, 60.0, 4)  # one lap: the lane is fitted to one person's markers
    result = run_reconstruction(trial.capture)
    assert result.trajectories.participants == ("P01",)
    assert result.warnings == []
    assert (result.trajectories.source == SOURCE_MARKERS).mean() > 0.95
    # The lane frame is known up to a turn about z, and z = 0 only up to the assumed
    # head height: compare the radius, and the height up to a constant.
    est = result.trajectories.positions[:, 0]
    true = trial.trajectories.positions[:, 0]
    np.testing.assert_allclose(np.hypot(*est[:, :2].T), np.hypot(*true[:, :2].T), atol=0.05)
    dz = est[:, 2] - true[:, 2]
    np.testing.assert_allclose(dz, np.median(dz), atol=0.05)


# ------------------------------------------- more participants asked than present
def test_more_participants_than_present_are_reported_absent(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    trial = _trial(10, 6.0, 60.0, 3)
    path = tmp_path / "ten.c3d"
    write_trial(trial, path)
    out = tmp_path / "out"
    code, _, err = _cli(
        capsys, "reconstruct", str(path), "--out", str(out), "--participants", "12", "--no-report"
    )
    assert code == 0, err
    with (out / "trajectories.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    people = sorted({r["participant"] for r in rows})
    assert people == [f"P{i:02d}" for i in range(1, 13)]
    absent = {
        p for p in people if all(r["source"] == "absent" for r in rows if r["participant"] == p)
    }
    assert len(absent) == 2
    assert all(r["x"] == "" for r in rows if r["participant"] in absent)
    assert all(r["x"] != "" for r in rows if r["participant"] not in absent)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["trial"]["n_participants"] == 12
    assert summary["trial"]["absent_participant_frames"] == 2 * trial.capture.n_frames
    assert any("only 10 of 12" in d["detail"] for d in summary["decisions"])


def test_more_participants_than_present_give_a_warning() -> None:
    trial = _trial(10, 6.0, 60.0, 3)
    result = run_reconstruction(trial.capture, config=replace(Config(), participants=12))
    assert any("12" in w for w in result.warnings), result.warnings


def test_more_participants_than_present_on_a_short_trial() -> None:
    trial = _trial(10, 3.0, 60.0, 3)
    result = run_reconstruction(trial.capture, config=replace(Config(), participants=12))
    absent = (result.trajectories.source == SOURCE_ABSENT).all(axis=0)
    assert absent.sum() == 2


# ------------------------------------------------------------ a crowd standing still
def _standing_crowd(n_people: int, *, keep: int | None = None, tilt_deg: float = 1.5) -> Capture:
    """``n_people`` evenly around a ring of 2 m radius, standing still (1 mm noise).

    Body frame as the simulator's: facing counter-clockwise, L on the left (inwards),
    R outer right shoulder, N 8 cm from R towards the neck.
    """
    rng = np.random.default_rng(7)
    body = np.array(
        [[0.0, 0.0, 1.70], [0.0, 0.18, 1.45], [0.0, -0.18, 1.45], [-0.03, -0.10, 1.44]]
    )
    n_frames = 180
    positions = np.zeros((n_frames, 4 * n_people, 3))
    for i, angle in enumerate(np.arange(n_people) * 2 * np.pi / n_people):
        centre = 2.0 * np.array([np.cos(angle), np.sin(angle), 0.0])
        forward = np.array([-np.sin(angle), np.cos(angle), 0.0])
        left = -centre / 2.0
        for k, (f, lat, z) in enumerate(body):
            positions[:, 4 * i + k] = centre + f * forward + lat * left + [0.0, 0.0, z]
    positions += rng.normal(0.0, 0.001, positions.shape)
    t = np.radians(tilt_deg)
    tilt = np.array([[1, 0, 0], [0, np.cos(t), -np.sin(t)], [0, np.sin(t), np.cos(t)]])
    positions = positions @ tilt.T + [1.0, -0.5, 0.05]
    keep = keep or 4 * n_people
    labels = [f"*{j}" for j in range(keep)]
    return Capture.from_dense(positions[:, :keep], labels, 60.0, source="standing")


def test_a_crowd_standing_still_is_levelled_and_grouped() -> None:
    result = run_reconstruction(_standing_crowd(5))
    assert any("barely move" in w for w in result.warnings), result.warnings
    assert abs(result.alignment.tilt_deg() - 1.5) < 0.1
    assert result.lane.to_dict()["kind"] == "circle"
    # Mean of the four markers of each person: 2.0 m from the centre, forward offset aside.
    radius = np.hypot(*result.trajectories.positions[..., :2].reshape(-1, 2).T)
    np.testing.assert_allclose(radius, 2.0, atol=0.05)
    assert len(result.trajectories.participants) == 5
    assert (result.trajectories.source == SOURCE_MARKERS).all()
    lab = result.labeling
    person = lab.capture.fragment_point // 4
    assert (lab.status == STATUS_LABELED).all()
    for p in range(5):  # each participant holds the four markers of one person
        assert np.unique(person[lab.participant == p]).size == 1


def test_a_crowd_standing_still_gets_left_and_right_right() -> None:
    result = run_reconstruction(_standing_crowd(5))
    lab = result.labeling
    true_marker = lab.capture.fragment_point % 4  # H, L, R, N
    np.testing.assert_array_equal(lab.marker, true_marker)


def test_two_people_standing_still_fail_clearly(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Two still people 72 degrees apart: neither the floor nor the lane can be found."""
    path = tmp_path / "two.c3d"
    write_c3d(path, _standing_crowd(5, keep=8))
    code, _, err = _cli(capsys, "reconstruct", str(path), "--out", str(tmp_path / "out"))
    assert code == 1
    _one_error_line(err, "Cannot level the floor", "two.c3d")
    assert _listing(tmp_path) == ["two.c3d"]


# --------------------------------------------------- a 10 s gap for everyone
def _gap_trial() -> tuple[SimulatedTrial, Capture, slice]:
    trial = _trial(3, 14.0, 30.0, 2)
    gap = slice(60, 360)  # 2 s to 12 s
    dense = trial.capture.dense()
    dense[gap] = np.nan
    return trial, _rebuild(trial, dense), gap


def _share_labeled_after(result: Reconstruction, frame: int) -> float:
    lab = result.labeling
    frames = lab.capture.sample_frame()
    status = lab.status[lab.capture.sample_fragment()]
    after = frames >= frame
    return float(np.mean(status[after] == STATUS_LABELED))


def test_a_ten_second_gap_for_everyone_gives_positions_without_markers() -> None:
    _, capture, gap = _gap_trial()
    result = run_reconstruction(capture, config=replace(Config(), participants=3))
    traj = result.trajectories
    assert traj.participants == ("P01", "P02", "P03")
    assert not (traj.source[gap] == SOURCE_MARKERS).any()
    assert (traj.n_markers[gap] == 0).all()


def test_a_ten_second_gap_keeps_the_participant_count() -> None:
    _, capture, _ = _gap_trial()
    result = run_reconstruction(capture)
    assert len(result.trajectories.participants) == 3


def test_a_ten_second_gap_keeps_the_samples_after_it() -> None:
    _, capture, gap = _gap_trial()
    result = run_reconstruction(capture, config=replace(Config(), participants=3))
    measured = result.trajectories.source == SOURCE_MARKERS
    assert measured[: gap.start].mean() > 0.9
    assert measured[gap.stop :].mean() > 0.9
    assert _share_labeled_after(result, gap.stop) > 0.9
    ghosts = result.labeling.status == STATUS_GHOST
    assert ghosts.sum() < 0.3 * ghosts.size


# --------------------------------------------------- absurd coordinates, wrong units
def test_a_file_in_millimetres_labelled_metres_is_refused_with_the_fix(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    trial = _trial(3, 3.0, 60.0, 1)
    # Numbers in millimetres, file says metres: a lane of 13 km, people 1700 m tall.
    wrong = trial.capture.with_samples(trial.capture.samples * 1000.0)
    path = tmp_path / "metres.c3d"
    write_c3d(path, wrong, units="m")
    out = tmp_path / "out"
    code, _, err = _cli(capsys, "reconstruct", str(path), "--out", str(out), "--no-report")
    assert code == 1
    _one_error_line(err, "metres.c3d", "--units mm")
    assert _listing(tmp_path) == ["metres.c3d"]
    # The fix the message gives works.
    code, _, err = _cli(
        capsys, "reconstruct", str(path), "--out", str(out), "--no-report", "--units", "mm"
    )
    assert code == 0, err
    assert len(json.loads((out / "summary.json").read_text())["participants"]) == 3


@pytest.mark.parametrize(("units", "fix"), [("m", "--units mm"), ("cm", "--units mm")])
def test_a_wrong_units_option_is_refused(
    units: str, fix: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "trial.c3d"
    write_c3d(path, _trial(3, 3.0, 60.0, 1).capture, units="mm")
    args = ("reconstruct", str(path), "--out", str(tmp_path / "out"), "--units", units)
    code, _, err = _cli(capsys, *args)
    assert code == 1
    _one_error_line(err, "trial.c3d", fix)
    assert _listing(tmp_path) == ["trial.c3d"]


@pytest.mark.parametrize("factor", [1000.0, 100.0, 10.0, 0.1])
def test_absurd_scales_are_refused_by_the_api(factor: float) -> None:
    capture = _trial(3, 3.0, 60.0, 1).capture
    with pytest.raises(CrowdMocapError, match=r"lane|floor"):
        run_reconstruction(capture.with_samples(capture.samples * factor))


def test_one_absurd_sample_is_refused_not_a_crash() -> None:
    capture = _trial(3, 3.0, 60.0, 1).capture
    samples = capture.samples.copy()
    samples[5] = 1e30
    with pytest.raises(InvalidDataError, match=r"1 of \d+ samples lie farther.*corrupted"):
        run_reconstruction(capture.with_samples(samples))


def test_infinite_coordinates_in_a_file_are_missing_with_a_warning(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    trial = _trial(3, 3.0, 60.0, 1)
    path = tmp_path / "inf.c3d"
    write_c3d(path, trial.capture)
    raw = bytearray(path.read_bytes())
    start = (int.from_bytes(raw[16:18], "little") - 1) * 512
    n_points = int.from_bytes(raw[2:4], "little")
    words = np.frombuffer(
        raw, dtype="<f4", count=trial.capture.n_frames * n_points * 4, offset=start
    ).copy()
    words = words.reshape(trial.capture.n_frames, n_points, 4)
    valid = words[:30, :12, 3] >= 0
    words[:30, :12, 0] = np.inf
    raw[start : start + words.nbytes] = words.tobytes()
    path.write_bytes(bytes(raw))
    code, _, err = _cli(capsys, "reconstruct", str(path), "--out", str(tmp_path / "out"))
    assert code == 0, err
    assert f"{int(valid.sum())} samples marked valid have infinite coordinates" in err
    assert "Traceback" not in err


# ------------------------------------------------------------ duplicated labels
def _duplicated(overlap: bool) -> tuple[Capture, np.ndarray]:
    trial = _trial(3, 3.0, 60.0, 5, labeled=True)
    dense = trial.capture.dense()
    labels = list(trial.capture.labels)
    head = labels.index("P01:H")
    if overlap:  # a second P01:H point overlapping the first in time
        extra = dense[:, head : head + 1] + 0.01
        return _rebuild(trial, np.concatenate([dense, extra], axis=1), (*labels, "P01:H")), dense
    first, second = dense[:, head].copy(), dense[:, head].copy()
    first[90:], second[:90] = np.nan, np.nan
    dense2 = dense.copy()
    dense2[:, head] = first
    return _rebuild(
        trial, np.concatenate([dense2, second[:, None]], axis=1), (*labels, "P01:H")
    ), dense


def test_overlapping_duplicated_labels_are_refused_naming_them(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    capture, _ = _duplicated(overlap=True)
    path = tmp_path / "dup.c3d"
    write_c3d(path, capture)
    code, _, err = _cli(capsys, "reconstruct", str(path), "--out", str(tmp_path / "out"))
    assert code == 1
    head = capture.labels.index("P01:H")
    _one_error_line(err, f"Points {head} and {capture.n_points - 1}", "'P01:H'", "dup.c3d")
    assert _listing(tmp_path) == ["dup.c3d"]


def test_duplicated_labels_that_do_not_overlap_are_merged() -> None:
    capture, dense = _duplicated(overlap=False)
    result = run_reconstruction(capture)
    assert result.labeled_input
    assert result.trajectories.participants == ("P01", "P02", "P03")
    visible = result.labeling.marker_set().visible[:, 0, 0]  # P01:H
    head = capture.labels.index("P01:H")
    np.testing.assert_array_equal(visible, np.isfinite(dense[:, head, 0]))
