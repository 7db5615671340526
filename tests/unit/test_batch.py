"""``crowdmocap batch``: one folder per trial, batch.csv, resume, failures, processes, Dask.

Most tests use :func:`fake_runner`, a picklable stand-in for the reconstruction that
writes two files (three with the report) and fails on a file that does not start with
``TRIAL``; :func:`test_real_pipeline` runs the real ``reconstruct`` on a simulated trial
once the pipeline's stages exist.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from crowdmocap.batch import (
    BATCH_CSV,
    MARKER_NAME,
    config_sha256,
    file_sha256,
    resolve_inputs,
    run_batch,
    run_batch_command,
    trial_folder_names,
)
from crowdmocap.cli import main
from crowdmocap.config import Config
from crowdmocap.errors import ConfigError, InputNotFoundError, InvalidFileError


def fake_runner(input_path: Path, out: Path, *, config: Config, report: bool) -> dict[str, float]:
    """Write a fake reconstruction of a ``TRIAL...`` text file (module level: picklable)."""
    content = Path(input_path).read_bytes()
    if b"INTERRUPT" in content:
        out.mkdir()
        (out / "trajectories.csv").write_text("half written")
        raise KeyboardInterrupt
    if not content.startswith(b"TRIAL"):
        raise InvalidFileError(
            "Not a C3D file: the header is not valid", path=str(input_path), hint="re-export it"
        )
    out.mkdir()
    (out / "trajectories.csv").write_bytes(content)
    (out / "summary.json").write_text(json.dumps({"method": config.method}))
    if report:
        (out / "report.html").write_text("<html></html>")
    return {"read": 0.0, "write": 0.0}


def _trial(path: Path, text: str = "") -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(f"TRIAL {path.name} {text}")
    return path


def _folder_of_trials(root: Path, rng: np.random.Generator) -> Path:
    trials = root / "trials"
    for name in ("a", "b", "c"):
        _trial(trials / f"{name}.c3d")
    (trials / "broken.c3d").write_bytes(rng.integers(0, 256, 512, dtype=np.uint8).tobytes())
    return trials


def _rows(out: Path) -> dict[str, dict[str, str]]:
    with open(out / BATCH_CSV, newline="", encoding="utf-8") as handle:
        reader = csv.DictReader(handle)
        assert reader.fieldnames is not None
        assert reader.fieldnames[:4] == ["input", "status", "seconds", "message"]
        return {Path(row["input"]).name: row for row in reader}


def _statuses(out: Path) -> dict[str, str]:
    return {name: row["status"] for name, row in _rows(out).items()}


def _hidden(out: Path) -> list[str]:
    return sorted(p.name for p in out.rglob(".*") if p.name != MARKER_NAME)


def _args(inputs: list[Any], out: Path, **changes: Any) -> argparse.Namespace:
    values: dict[str, Any] = {
        "inputs": [str(i) for i in inputs],
        "out": str(out),
        "workers": 1,
        "scheduler": None,
        "config": None,
        "method": None,
        "no_report": False,
    }
    values.update(changes)
    return argparse.Namespace(**values)


def test_broken_trial_fails_alone_and_rerun_skips(
    tmp_path: Path, rng: np.random.Generator
) -> None:
    trials = _folder_of_trials(tmp_path, rng)
    out = tmp_path / "out"
    lines: list[str] = []
    status = run_batch_command(_args([trials / "*.c3d"], out), lines.append, runner=fake_runner)
    assert status == 1
    rows = _rows(out)
    assert {k: r["status"] for k, r in rows.items()} == {
        "a.c3d": "done",
        "b.c3d": "done",
        "c.c3d": "done",
        "broken.c3d": "failed",
    }
    assert "Not a C3D file" in rows["broken.c3d"]["message"]
    assert "\n" not in rows["broken.c3d"]["message"]
    assert rows["a.c3d"]["message"] == ""
    assert float(rows["a.c3d"]["seconds"]) >= 0
    assert sorted(p.name for p in out.iterdir()) == ["a", "b", "batch.csv", "c"]
    assert (out / "a" / "trajectories.csv").read_text() == (trials / "a.c3d").read_text()
    assert sorted(p.name for p in (out / "a").iterdir()) == [
        MARKER_NAME,
        "report.html",
        "summary.json",
        "trajectories.csv",
    ]
    assert _hidden(out) == []
    assert any("1 failed" in line for line in lines)

    again = run_batch_command(_args([trials / "*.c3d"], out), lines.append, runner=fake_runner)
    assert again == 1  # the broken trial still fails
    assert _statuses(out) == {
        "a.c3d": "skipped",
        "b.c3d": "skipped",
        "c.c3d": "skipped",
        "broken.c3d": "failed",
    }

    (trials / "broken.c3d").unlink()
    assert run_batch_command(_args([trials], out), lines.append, runner=fake_runner) == 0
    assert set(_statuses(out).values()) == {"skipped"}
    # the folder of trials as the output tree: its batch.csv is not an input
    inside = trials
    assert run_batch_command(_args([trials], inside), lines.append, runner=fake_runner) == 0
    assert run_batch_command(_args([trials], inside), lines.append, runner=fake_runner) == 0
    assert _statuses(inside) == {"a.c3d": "skipped", "b.c3d": "skipped", "c.c3d": "skipped"}


def test_marker_records_input_config_and_files(tmp_path: Path) -> None:
    source = _trial(tmp_path / "t.c3d")
    config = Config()
    run_batch([source], tmp_path / "out", config=config, report=False, runner=fake_runner)
    marker = json.loads((tmp_path / "out" / "t" / MARKER_NAME).read_text())
    assert marker["complete"] is True
    assert marker["input_sha256"] == file_sha256(source)
    assert marker["config_sha256"] == config_sha256(config)
    assert marker["files"] == {
        "summary.json": (tmp_path / "out" / "t" / "summary.json").stat().st_size,
        "trajectories.csv": source.stat().st_size,
    }
    assert marker["report"] is False


def test_changes_redo_the_trial(tmp_path: Path) -> None:
    source = _trial(tmp_path / "t.c3d")
    out = tmp_path / "out"
    first = run_batch([source], out, config=Config(), runner=fake_runner)
    assert [r.status for r in first] == ["done"]
    assert [r.status for r in run_batch([source], out, config=Config(), runner=fake_runner)] == [
        "skipped"
    ]
    paper = Config.paper()
    assert config_sha256(paper) != config_sha256(Config())
    assert [r.status for r in run_batch([source], out, config=paper, runner=fake_runner)] == [
        "done"
    ]
    assert json.loads((out / "t" / "summary.json").read_text()) == {"method": "paper"}
    # new content of the same file
    _trial(source, "edited")
    assert [r.status for r in run_batch([source], out, config=paper, runner=fake_runner)] == [
        "done"
    ]
    assert "edited" in (out / "t" / "trajectories.csv").read_text()
    # an output removed by hand
    (out / "t" / "summary.json").unlink()
    assert [r.status for r in run_batch([source], out, config=paper, runner=fake_runner)] == [
        "done"
    ]
    assert (out / "t" / "summary.json").is_file()
    # outputs without the report do not satisfy a run that wants it; with it they do
    (out / "t" / "report.html").unlink()
    rows = run_batch([source], out, config=paper, report=False, runner=fake_runner)
    assert [r.status for r in rows] == ["done"]
    assert [r.status for r in run_batch([source], out, config=paper, runner=fake_runner)] == [
        "done"
    ]
    rows = run_batch([source], out, config=paper, report=False, runner=fake_runner)
    assert [r.status for r in rows] == ["skipped"]
    assert _hidden(out) == []


def test_redo_keeps_user_files_and_drops_stale_outputs(tmp_path: Path) -> None:
    source = _trial(tmp_path / "t.c3d")
    out = tmp_path / "out"
    run_batch([source], out, config=Config(), report=True, runner=fake_runner)
    (out / "t" / "notes.txt").write_text("mine")
    run_batch([source], out, config=Config.paper(), report=False, runner=fake_runner)
    names = sorted(p.name for p in (out / "t").iterdir())
    assert names == [MARKER_NAME, "notes.txt", "summary.json", "trajectories.csv"]
    assert (out / "t" / "notes.txt").read_text() == "mine"


def test_foreign_folder_is_not_clobbered(tmp_path: Path) -> None:
    a = _trial(tmp_path / "in" / "a.c3d")
    b = _trial(tmp_path / "in" / "b.c3d")
    out = tmp_path / "out"
    (out / "a").mkdir(parents=True)
    (out / "a" / "trajectories.csv").write_text("the user's own file")
    status = run_batch_command(_args([a, b], out), lambda text: None, runner=fake_runner)
    assert status == 1
    rows = _rows(out)
    assert rows["a.c3d"]["status"] == "failed"
    assert "did not write" in rows["a.c3d"]["message"]
    assert rows["b.c3d"]["status"] == "done"
    assert [p.name for p in (out / "a").iterdir()] == ["trajectories.csv"]
    assert (out / "a" / "trajectories.csv").read_text() == "the user's own file"
    # an empty folder is fine
    (out / "a" / "trajectories.csv").unlink()
    assert run_batch_command(_args([a, b], out), lambda text: None, runner=fake_runner) == 0
    assert _statuses(out) == {"a.c3d": "done", "b.c3d": "skipped"}


def test_name_clashes_are_numbered_by_sorted_path(tmp_path: Path) -> None:
    paths = [_trial(tmp_path / d / "t.c3d") for d in ("c", "a", "b")]
    paths.append(_trial(tmp_path / "a" / "t-2.c3d"))
    names = trial_folder_names(paths)
    assert names == ["t-4", "t", "t-3", "t-2"]
    assert trial_folder_names(list(reversed(paths))) == list(reversed(names))
    out = tmp_path / "out"
    rows = run_batch(paths, out, config=Config(), runner=fake_runner)
    assert [r.status for r in rows] == ["done"] * 4
    for folder, source in (("t", "a/t.c3d"), ("t-3", "b/t.c3d"), ("t-4", "c/t.c3d")):
        expected = (tmp_path / source).read_text()
        assert (out / folder / "trajectories.csv").read_text() == expected
    assert (out / "t-2" / "trajectories.csv").read_text() == paths[3].read_text()
    assert trial_folder_names([Path("x/batch.csv.c3d")]) == ["batch.csv-2"]
    assert trial_folder_names([Path("x/A.c3d"), Path("x/a.csv")]) == ["A", "a-2"]


def test_inputs_are_files_folders_and_globs(tmp_path: Path) -> None:
    a = _trial(tmp_path / "in" / "a.c3d")
    b = _trial(tmp_path / "in" / "b.csv")
    (tmp_path / "in" / "readme.txt").write_text("not a trial")
    files, unmatched = resolve_inputs([tmp_path / "in", a, str(tmp_path / "in" / "*.c3d")])
    assert files == [str(tmp_path / "in" / "a.c3d"), str(b)]
    assert unmatched == []
    files, unmatched = resolve_inputs([str(tmp_path / "none" / "*.c3d"), tmp_path / "x.c3d"])
    assert files == []
    assert unmatched == [str(tmp_path / "none" / "*.c3d"), str(tmp_path / "x.c3d")]
    with pytest.raises(InputNotFoundError, match="No input file matches"):
        run_batch([tmp_path / "x.c3d"], tmp_path / "out", config=Config(), runner=fake_runner)
    out = tmp_path / "out"
    rows = run_batch([a, tmp_path / "x.c3d"], out, config=Config(), runner=fake_runner)
    assert [(Path(r.input).name, r.status) for r in rows] == [
        ("x.c3d", "failed"),
        ("a.c3d", "done"),
    ]
    assert "no file matches" in rows[0].message


def test_bad_options_are_refused(tmp_path: Path) -> None:
    source = _trial(tmp_path / "t.c3d")
    with pytest.raises(ConfigError, match="workers >= 1"):
        run_batch([source], tmp_path / "out", config=Config(), workers=0)
    (tmp_path / "file").write_text("")
    with pytest.raises(FileExistsError, match="not a folder"):
        run_batch([source], tmp_path / "file", config=Config())


def test_interrupt_then_resume(tmp_path: Path) -> None:
    paths = [_trial(tmp_path / "in" / f"{k}.c3d") for k in "abcd"]
    out = tmp_path / "out"
    calls: list[Path] = []

    def interrupted(input_path: Path, out: Path, *, config: Config, report: bool) -> Any:
        calls.append(input_path)
        if len(calls) == 2:
            out.mkdir()
            (out / "trajectories.csv").write_text("half written")
            raise KeyboardInterrupt
        return fake_runner(input_path, out, config=config, report=report)

    with pytest.raises(KeyboardInterrupt):
        run_batch(paths, out, config=Config(), runner=interrupted)
    assert _statuses(out) == {"a.c3d": "done"}
    assert sorted(p.name for p in out.iterdir()) == ["a", "batch.csv"]
    assert _hidden(out) == []

    status = run_batch_command(_args(paths, out), lambda text: None, runner=fake_runner)
    assert status == 0
    assert _statuses(out) == {
        "a.c3d": "skipped",
        "b.c3d": "done",
        "c.c3d": "done",
        "d.c3d": "done",
    }


def test_interrupt_exit_status(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    source = _trial(tmp_path / "t.c3d")

    def interrupt(input_path: Path, out: Path, *, config: Config, report: bool) -> Any:
        raise KeyboardInterrupt

    status = run_batch_command(_args([source], tmp_path / "out"), print, runner=interrupt)
    assert status == 130
    assert "rerun the same command to resume" in capsys.readouterr().err


def test_worker_processes_interrupt_and_resume(tmp_path: Path, rng: np.random.Generator) -> None:
    """Two worker processes: an interrupt in one, then the resume with a broken trial."""
    trials = _folder_of_trials(tmp_path, rng)
    for name in ("d", "e"):
        _trial(trials / f"{name}.c3d")
    _trial(trials / "b.c3d", "INTERRUPT")
    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        run_batch([trials], out, config=Config(), workers=2, runner=fake_runner)
    before = _statuses(out)
    assert "b.c3d" not in before
    assert all(v == ("failed" if k == "broken.c3d" else "done") for k, v in before.items())
    folders = {p.name for p in out.iterdir() if p.is_dir()}
    # A worker may finish a trial while the interrupt stops the parent before it records
    # the row: that folder is complete (it holds its completion marker) and is skipped on
    # resume; no folder is partial.
    assert folders >= {Path(k).stem for k, v in before.items() if v == "done"}
    assert all((out / name / MARKER_NAME).is_file() for name in folders)
    assert _hidden(out) == []

    _trial(trials / "b.c3d")
    args = _args([trials], out, workers=2)
    assert run_batch_command(args, lambda text: None, runner=fake_runner) == 1
    after = _statuses(out)
    assert after == {
        "broken.c3d": "failed",
        **{f"{k}.c3d": "skipped" if k in folders else "done" for k in "abcde"},
    }
    assert {p.parts[-2] for p in out.glob("*/trajectories.csv")} == set("abcde")
    assert (out / "b" / "trajectories.csv").read_text() == (trials / "b.c3d").read_text()
    assert _hidden(out) == []


def test_dask_scheduler(tmp_path: Path, rng: np.random.Generator) -> None:
    distributed = pytest.importorskip("dask.distributed")
    trials = _folder_of_trials(tmp_path, rng)
    out = tmp_path / "out"
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None
    ) as cluster:
        args = _args([trials], out, scheduler=cluster.scheduler_address, workers=3)
        assert run_batch_command(args, lambda text: None, runner=fake_runner) == 1
        assert _statuses(out) == {
            "a.c3d": "done",
            "b.c3d": "done",
            "c.c3d": "done",
            "broken.c3d": "failed",
        }
        assert run_batch_command(args, lambda text: None, runner=fake_runner) == 1
        assert _statuses(out)["a.c3d"] == "skipped"
    assert _hidden(out) == []


def test_dask_missing_names_the_extra(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    source = _trial(tmp_path / "t.c3d")
    monkeypatch.setitem(sys.modules, "dask.distributed", None)
    with pytest.raises(ConfigError, match=r"crowdmocap\[dask\]"):
        run_batch([source], tmp_path / "out", config=Config(), scheduler="tcp://127.0.0.1:1")


def test_cli_batch_reports_a_broken_file(
    tmp_path: Path, rng: np.random.Generator, capsys: pytest.CaptureFixture[str]
) -> None:
    broken = tmp_path / "broken.c3d"
    broken.write_bytes(rng.integers(0, 256, 256, dtype=np.uint8).tobytes())
    out = tmp_path / "out"
    assert main(["batch", str(broken), "--out", str(out), "--no-report", "-q"]) == 1
    assert _statuses(out) == {"broken.c3d": "failed"}
    assert list(out.iterdir()) == [out / BATCH_CSV]
    assert "Traceback" not in capsys.readouterr().err


def test_real_pipeline(tmp_path: Path, rng: np.random.Generator) -> None:
    """The acceptance scenario on the real command: a good trial and a broken one."""
    from crowdmocap.simulation import SceneOptions, simulate_trial, write_trial

    scene = SceneOptions(n_participants=4, duration_s=6.0, n_static_ghosts=1)
    trial = simulate_trial(scene, rng=np.random.default_rng(7))
    trials = tmp_path / "in"
    trials.mkdir()
    write_trial(trial, trials / "small.c3d")
    (trials / "broken.c3d").write_bytes(rng.integers(0, 256, 300, dtype=np.uint8).tobytes())
    out = tmp_path / "out"
    command = ["batch", str(trials / "*.c3d"), "--out", str(out), "--no-report", "-q"]
    assert main(command) == 1
    rows = _rows(out)
    assert {k: r["status"] for k, r in rows.items()} == {
        "small.c3d": "done",
        "broken.c3d": "failed",
    }
    assert rows["small.c3d"]["message"] == ""
    written = {p.name for p in (out / "small").iterdir()}
    assert {"trajectories.csv", "markers.csv", "alignment.json", "summary.json"} <= written
    assert sorted(p.name for p in out.iterdir()) == ["batch.csv", "small"]
    assert main(command) == 1
    assert _statuses(out) == {"small.c3d": "skipped", "broken.c3d": "failed"}


def test_bad_scheduler_address_is_one_clear_error(tmp_path: Path) -> None:
    pytest.importorskip("dask.distributed")
    source = _trial(tmp_path / "t.c3d")
    with pytest.raises(ConfigError, match="Could not connect to the Dask scheduler"):
        run_batch([source], tmp_path / "out", config=Config(), scheduler="nonsense:::")


def test_config_file_and_method_reach_the_runner(tmp_path: Path) -> None:
    source = _trial(tmp_path / "t.c3d")
    settings = tmp_path / "settings.toml"
    settings.write_text('method = "paper"\n')
    out = tmp_path / "out"
    args = _args([source], out, config=str(settings))
    assert run_batch_command(args, lambda text: None, runner=fake_runner) == 0
    assert json.loads((out / "t" / "summary.json").read_text()) == {"method": "paper"}
    # --method paper starts from Config.paper(): another configuration, then skipped
    args = _args([source], out, method="paper")
    assert run_batch_command(args, lambda text: None, runner=fake_runner) == 0
    assert _statuses(out) == {"t.c3d": "done"}
    assert run_batch_command(args, lambda text: None, runner=fake_runner) == 0
    assert _statuses(out) == {"t.c3d": "skipped"}
    assert run_batch_command(_args([source], out), lambda text: None, runner=fake_runner) == 0
    assert _statuses(out) == {"t.c3d": "done"}
    settings.write_text("unknown_key = 1\n")
    with pytest.raises(ConfigError, match="unknown_key"):
        run_batch_command(_args([source], out, config=str(settings)), print, runner=fake_runner)
