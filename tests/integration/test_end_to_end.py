"""simulate -> write -> read -> reconstruct -> evaluate, through the command line."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

CONTRACT_FILES = {
    "trajectories.csv",
    "markers.csv",
    "alignment.json",
    "summary.json",
    "trajectories.txt",
    "labeled.c3d",
}


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    proc = subprocess.run(
        [sys.executable, "-m", "crowdmocap", *args],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    return proc


@pytest.fixture(scope="module")
def trial(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("trial")
    path = folder / "trial.c3d"
    proc = _cli(
        "simulate", "--participants", "10", "--seconds", "12", "--seed", "7", "--out", str(path)
    )
    assert proc.returncode == 0, proc.stderr
    return path


@pytest.fixture(scope="module")
def reconstructed(trial: Path) -> Path:
    out = trial.parent / "out"
    proc = _cli("reconstruct", str(trial), "--out", str(out), "--no-report", "-q")
    assert proc.returncode == 0, proc.stderr
    return out


def test_simulate_writes_the_truth_beside_the_trial(trial: Path) -> None:
    truth = trial.with_suffix(".truth")
    names = {p.name for p in truth.iterdir()}
    assert {"markers.csv", "trajectories.csv", "alignment.json", "scene.json"} <= names


def test_reconstruct_writes_the_contract_files(reconstructed: Path) -> None:
    assert {p.name for p in reconstructed.iterdir()} >= CONTRACT_FILES
    with (reconstructed / "trajectories.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert list(rows[0])[:8] == [
        "participant",
        "frame",
        "time_s",
        "x",
        "y",
        "z",
        "source",
        "n_markers",
    ]
    frames = {int(r["frame"]) for r in rows}
    participants = {r["participant"] for r in rows}
    assert len(rows) == len(frames) * len(participants)  # one row per participant per frame
    assert all(r["x"] != "" for r in rows)  # every participant-frame estimated
    alignment = json.loads((reconstructed / "alignment.json").read_text())
    rotation = np.array(alignment["rotation"])
    np.testing.assert_allclose(rotation @ rotation.T, np.eye(3), atol=1e-9)


def test_labeling_is_graded_against_the_truth(trial: Path, reconstructed: Path) -> None:
    proc = _cli("evaluate", "labeling", str(trial.with_suffix(".truth")), str(reconstructed))
    assert proc.returncode == 0, proc.stderr
    score = json.loads(proc.stdout)
    assert score["right_participant_share"] >= 0.99
    assert score["ghost_taken_share"] <= 0.05


def test_same_input_gives_byte_identical_outputs(trial: Path, reconstructed: Path) -> None:
    again = trial.parent / "again"
    proc = _cli("reconstruct", str(trial), "--out", str(again), "--no-report", "-q")
    assert proc.returncode == 0, proc.stderr
    for name in sorted(CONTRACT_FILES):
        assert (again / name).read_bytes() == (reconstructed / name).read_bytes(), name


def test_summary_reports_the_labeling_and_the_estimation(reconstructed: Path) -> None:
    summary = json.loads((reconstructed / "summary.json").read_text())
    assert {"trial", "participants", "decisions", "labeling", "estimation"} <= set(summary)
    estimation = summary["estimation"]
    assert estimation["method"] == "default"
    assert set(estimation["marker_check"]) >= {"relabeled_samples", "dropped_samples"}
    assert isinstance(estimation["twisted_frames"], int)
    assert estimation["twisted_frames"] >= 0
    assert "participants" not in estimation  # those are in summary["participants"]


def test_reconstruct_does_not_import_the_optimisers(trial: Path) -> None:
    """``scipy.optimize`` (a third of a second to import) is loaded only on the rare
    paths that need it: a plain reconstruction never does (start-up counts in the
    benchmark's ratio to streaming the file)."""
    out = trial.parent / "out-imports"
    code = (
        "import sys; from crowdmocap.cli import main; "
        f"code = main(['reconstruct', {str(trial)!r}, '--out', {str(out)!r}, '--no-report', "
        "'-q']); print(code, 'scipy.optimize' in sys.modules)"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=False
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["0", "False"]
