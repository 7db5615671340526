"""The ``evaluate`` commands: files written, JSON printed, refusals."""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import numpy as np
import pytest

from crowdmocap.errors import OutputExistsError
from crowdmocap.evaluation import commands, robustness

HEADER = "point,first_frame,last_frame,label,participant,marker,status\n"


def _lines(*rows: str) -> str:
    return HEADER + "".join(row + "\n" for row in rows)


def test_labeling_prints_one_json_object(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    truth, result = tmp_path / "truth", tmp_path / "result"
    truth.mkdir()
    result.mkdir()
    # A:H on point 0 frames 0-9; a ghost on point 1 frames 0-4.
    (truth / "markers.csv").write_text(
        _lines("0,0,9,*0,A,H,labeled", "1,0,4,*1,,,ghost"), encoding="utf-8"
    )
    # The result splits point 0 into P1 (frames 0-6) and P2 (frames 7-9), takes the ghost.
    (result / "markers.csv").write_text(
        _lines("0,0,6,*0,P1,H,labeled", "0,7,9,*0,P2,H,labeled", "1,0,4,*1,P2,L,labeled"),
        encoding="utf-8",
    )
    args = argparse.Namespace(truth=str(truth), result=str(result))
    assert commands.run_labeling(args, lambda text: None) == 0
    scores = json.loads(capsys.readouterr().out)
    # By hand: P1 -> A (7 samples); IDTP 7, IDFN 3, IDFP 15 - 7 = 8; IDF1 = 14 / 25.
    assert scores["right_participant_share"] == pytest.approx(0.7)
    assert scores["ghost_taken_share"] == 1.0
    assert scores["idf1"] == pytest.approx(14 / 25)
    assert scores["identity_switches"] == 1


def test_labeling_needs_markers_csv(tmp_path: Path) -> None:
    args = argparse.Namespace(truth=str(tmp_path), result=str(tmp_path))
    with pytest.raises(FileNotFoundError, match=r"markers\.csv"):
        commands.run_labeling(args, lambda text: None)


def test_overall_refuses_one_trial(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    args = argparse.Namespace(trials=["good.c3d"], out=str(tmp_path / "o"), force=False, seed=0)
    assert commands.run_overall(args, lambda text: None) == 2
    assert "expected no trial or two" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_robustness_refuses_a_non_empty_folder(tmp_path: Path) -> None:
    (tmp_path / "keep.txt").write_text("mine")
    args = argparse.Namespace(quick=True, out=str(tmp_path), force=False, seed=0)
    with pytest.raises(OutputExistsError):
        commands.run_robustness(args, lambda text: None)
    assert [p.name for p in tmp_path.iterdir()] == ["keep.txt"]


def test_robustness_command_writes_csv_and_figure(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def tiny(**changes: object) -> robustness.RobustnessOptions:
        return robustness.RobustnessOptions(
            loss_shares=(0.05, 0.9),
            mean_losses_s=(0.1, 2.0),
            n_replicates=3,
            n_participants=3,
            duration_s=4.0,
            scene="synthetic",
            workers=1,
        )

    monkeypatch.setattr(robustness.RobustnessOptions, "quick", staticmethod(tiny))
    out = tmp_path / "rob"
    lines: list[str] = []
    args = argparse.Namespace(quick=True, out=str(out), force=False, seed=1)
    assert commands.run_robustness(args, lines.append) == 0
    with (out / "robustness.csv").open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert list(rows[0]) == list(robustness.COLUMNS)
    assert len(rows) == 2 * 2 * 2 * 3
    assert {r["method"] for r in rows} == {"default", "paper"}
    assert (out / "robustness.png").read_bytes()[:4] == b"\x89PNG"
    summary = json.loads((out / "robustness.json").read_text())
    assert summary["quick"] is True
    assert lines  # progress was reported
    for method in ("default", "paper"):
        cells = {(c["a"], c["tau_s"]): c["mean_error_m"] for c in summary["cells"][method]}
        assert cells[(0.9, 2.0)] > cells[(0.05, 0.1)]  # error grows with loss


def test_labeling_end_to_end_on_a_simulated_trial(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    from crowdmocap import io
    from crowdmocap.config import Config
    from crowdmocap.pipeline import run_reconstruction
    from crowdmocap.simulation import SceneOptions, simulate_trial, truth_dir, write_trial

    trial = simulate_trial(
        SceneOptions(n_participants=4, duration_s=5.0), rng=np.random.default_rng(2)
    )
    write_trial(trial, tmp_path / "t.c3d")
    result = run_reconstruction(io.read_capture(tmp_path / "t.c3d"), config=Config(participants=4))
    out = tmp_path / "out"
    out.mkdir()
    io.write_markers_csv(out / "markers.csv", result.labeling)
    io.write_trajectories_csv(out / "trajectories.csv", result.trajectories, lane=result.lane)
    (out / "alignment.json").write_text(json.dumps(result.alignment.to_dict()))
    args = argparse.Namespace(truth=str(truth_dir(tmp_path / "t.c3d")), result=str(out))
    assert commands.run_labeling(args, lambda text: None) == 0
    scores = json.loads(capsys.readouterr().out)
    assert scores["n_participants_truth"] == 4
    assert scores["right_participant_share"] > 0.9  # 4 people: an easy scene
    assert scores["trajectories_in_truth_frame"] is True
    assert scores["position_error"]["mean_m"] < 0.05
