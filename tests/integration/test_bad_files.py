"""Bad files through the command line (issue 7, acceptance).

Each bad input (truncated or corrupted copies of a real simulated C3D, a folder, an
unreadable file) gives exit 1 and one ``crowdmocap: error:`` line from both
``reconstruct`` and ``inspect --json``, no traceback, no signal, nothing in or beside
``--out`` and the input unchanged. A non-empty ``--out`` is refused, and with
``--force`` the user's files are kept. An interrupt leaves nothing partial.

The lead's ``test_cli_errors.py`` covers ``reconstruct`` on an empty, a text and a
random file and a missing input; here they are only run through ``inspect``.
``reconstruct`` runs in real processes (a crash must show as a signal, not take pytest
down), all the bad inputs at once; ``inspect`` runs in this process.
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from crowdmocap.cli import main
from crowdmocap.simulation import SceneOptions, simulate_trial, write_trial

BLOCK = 512


def _popen(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "crowdmocap", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _finish(proc: subprocess.Popen[str], timeout: float = 120) -> tuple[int, str, str]:
    out, err = proc.communicate(timeout=timeout)
    return proc.returncode, out, err


def _one_error_line(stderr: str) -> str:
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1, stderr
    assert lines[0].startswith("crowdmocap: error: "), stderr
    assert "Traceback" not in stderr
    return lines[0]


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _listing(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


@pytest.fixture(scope="module")
def good_c3d(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    """The bytes of a real simulated raw trial (4 people, 3 s at 60 Hz)."""
    folder = tmp_path_factory.mktemp("good")
    trial = simulate_trial(SceneOptions(n_participants=4, duration_s=3.0, frame_rate=60.0), seed=1)
    write_trial(trial, folder / "good.c3d")
    return (folder / "good.c3d").read_bytes()


def _flip(data: bytes, *positions: int) -> bytes:
    out = bytearray(data)
    for i in positions:
        out[i] ^= 0xFF
    return bytes(out)


def _bad(name: str, good: bytes) -> bytes:
    """A bad copy of ``good``; the parameter section is block 2 (bytes 512-1023)."""
    assert good[:2] == bytes([2, 0x50])  # the layout the cuts below assume
    data_start = (int.from_bytes(good[16:18], "little") - 1) * BLOCK
    cases = {
        "random with a C3D signature": bytes([2, 0x50]) + np.random.default_rng(5).bytes(8190),
        "cut in half": good[: len(good) // 2],
        "cut in the header": good[:300],
        "cut after the header": good[:BLOCK],
        "cut in the parameters": good[: BLOCK + 90],
        "cut at the end of the parameters": good[: BLOCK + 300],
        "cut in the first frame": good[: data_start + 100],
        "flipped signature": _flip(good, 1),
        "flipped data start": _flip(good, 16, 17),
        "flipped processor type": _flip(good, BLOCK + 3),
        "flipped parameter block count": _flip(good, 0),
        "zeroed parameters": good[:BLOCK] + bytes(BLOCK) + good[2 * BLOCK :],
        "0xFF parameters": good[:BLOCK] + b"\xff" * BLOCK + good[2 * BLOCK :],
        "NaN in every sample": good[:data_start] + b"\xff" * (len(good) - data_start),
    }
    return cases[name]


BAD_NAMES = [
    "random with a C3D signature",
    "cut in half",
    "cut in the header",
    "cut after the header",
    "cut in the parameters",
    "cut at the end of the parameters",
    "cut in the first frame",
    "flipped signature",
    "flipped data start",
    "flipped processor type",
    "flipped parameter block count",
    "zeroed parameters",
    "0xFF parameters",
    "NaN in every sample",
]
#: Bad files that are still C3D files holding nothing usable: ``inspect`` describes them.
INSPECTABLE = {"NaN in every sample"}


@dataclass
class _Run:
    """One ``reconstruct`` run on a bad input, and what surrounded it."""

    folder: Path
    input: Path
    digest: str | None
    before: list[str]
    code: int = -1
    stdout: str = ""
    stderr: str = ""


def _start_all(runs: dict[str, _Run]) -> dict[str, _Run]:
    """Run ``reconstruct`` on every input at once (real processes: a crash shows)."""
    procs = {
        name: _popen("reconstruct", str(run.input), "--out", str(run.folder / "out"))
        for name, run in runs.items()
    }
    for name, proc in procs.items():
        runs[name].code, runs[name].stdout, runs[name].stderr = _finish(proc)
    return runs


def _prepare(folder: Path, name: str, content: bytes | None) -> _Run:
    folder.mkdir()
    path = folder / "trial.c3d"
    if content is None:
        path.mkdir()  # a folder given as input
    else:
        path.write_bytes(content)
    digest = _sha256(path) if content is not None else None
    return _Run(folder, path, digest, _listing(folder))


@pytest.fixture(scope="module")
def refused(good_c3d: bytes, tmp_path_factory: pytest.TempPathFactory) -> dict[str, _Run]:
    """``reconstruct`` run on every bad input, all at once."""
    root = tmp_path_factory.mktemp("bad")
    runs = {
        name: _prepare(root / f"case{i}", name, _bad(name, good_c3d))
        for i, name in enumerate(BAD_NAMES)
    }
    runs["folder as input"] = _prepare(root / "folder", "folder as input", None)
    return _start_all(runs)


def _inspect(path: Path, capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    """``inspect --json`` in this process (our readers are numpy only: no crash risk)."""
    code = main(["inspect", str(path), "--json"])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


@pytest.mark.parametrize("name", [*BAD_NAMES, "folder as input"])
def test_bad_inputs_are_refused_cleanly(
    name: str, refused: dict[str, _Run], capsys: pytest.CaptureFixture[str]
) -> None:
    run = refused[name]
    assert run.code == 1, (run.code, run.stderr)  # not a crash, not a signal
    _one_error_line(run.stderr)
    assert run.stdout == ""
    assert _listing(run.folder) == run.before  # nothing in or beside --out
    if run.digest is not None:
        assert _sha256(run.input) == run.digest
    if name in INSPECTABLE:
        return
    code, stdout, stderr = _inspect(run.input, capsys)
    assert code == 1, stderr
    _one_error_line(stderr)
    assert stdout == ""


def test_a_file_without_samples_is_inspected_but_not_reconstructed(
    refused: dict[str, _Run], capsys: pytest.CaptureFixture[str]
) -> None:
    code, stdout, stderr = _inspect(refused["NaN in every sample"].input, capsys)
    assert code == 0, stderr
    assert json.loads(stdout)["valid_share"] == 0.0


@pytest.mark.parametrize(
    "content", [b"", np.random.default_rng(3).bytes(4096)], ids=["empty", "random"]
)
def test_inspect_refuses_empty_and_random_files(
    content: bytes, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "bad.c3d"
    path.write_bytes(content)
    code, stdout, stderr = _inspect(path, capsys)
    assert code == 1
    _one_error_line(stderr)
    assert stdout == ""
    assert path.read_bytes() == content


def test_inspect_refuses_a_missing_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, _, stderr = _inspect(tmp_path / "absent.c3d", capsys)
    assert code == 1
    assert "not found" in _one_error_line(stderr)
    assert _listing(tmp_path) == []


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads files whatever their mode")
def test_an_unreadable_file(
    good_c3d: bytes, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = _prepare(tmp_path / "case", "unreadable", good_c3d)
    run.input.chmod(0)
    try:
        run = _start_all({"unreadable": run})["unreadable"]
        assert run.code == 1, run.stderr
        _one_error_line(run.stderr)
        assert _listing(run.folder) == run.before
        code, _, stderr = _inspect(run.input, capsys)
        assert code == 1
        _one_error_line(stderr)
    finally:
        run.input.chmod(0o644)
    assert _sha256(run.input) == run.digest


# ----------------------------------------------------------------- --out and --force
def test_a_non_empty_out_is_refused_then_forced_keeping_the_users_file(
    good_c3d: bytes, tmp_path: Path
) -> None:
    path = tmp_path / "trial.c3d"
    path.write_bytes(good_c3d)
    digest = _sha256(path)
    out = tmp_path / "out"
    out.mkdir()
    mine = out / "my notes.txt"
    mine.write_text("the only copy")
    stamp = mine.stat().st_mtime_ns
    code, stdout, stderr = _finish(_popen("reconstruct", str(path), "--out", str(out)))
    assert code == 1
    assert "not empty" in _one_error_line(stderr)
    assert stdout == ""
    assert _listing(out) == ["my notes.txt"]
    assert _listing(tmp_path) == ["out", "trial.c3d"]
    # A bad input with --force changes nothing either.
    bad = tmp_path / "bad.c3d"
    bad.write_bytes(good_c3d[: len(good_c3d) // 2])
    code, _, stderr = _finish(_popen("reconstruct", str(bad), "--out", str(out), "--force"))
    assert code == 1
    _one_error_line(stderr)
    assert _listing(out) == ["my notes.txt"]
    bad.unlink()
    # --force writes ours and keeps the user's file untouched.
    code, _, stderr = _finish(
        _popen("reconstruct", str(path), "--out", str(out), "--force", "--no-report", "-q")
    )
    assert code == 0, stderr
    names = set(_listing(out))
    assert {"my notes.txt", "trajectories.csv", "summary.json", "labeled.c3d"} <= names
    assert mine.read_text() == "the only copy"
    assert mine.stat().st_mtime_ns == stamp
    assert _listing(tmp_path) == ["out", "trial.c3d"]
    assert _sha256(path) == digest


def test_an_out_that_is_a_file_is_refused(good_c3d: bytes, tmp_path: Path) -> None:
    path = tmp_path / "trial.c3d"
    path.write_bytes(good_c3d)
    out = tmp_path / "out"
    out.write_text("not a folder")
    code, _, stderr = _finish(_popen("reconstruct", str(path), "--out", str(out), "--force"))
    assert code == 1
    _one_error_line(stderr)
    assert out.read_text() == "not a folder"
    assert _listing(tmp_path) == ["out", "trial.c3d"]


# ---------------------------------------------------------------------- interrupts
@pytest.fixture(scope="module")
def larger_trial(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """12 people for 15 s at 120 Hz: ``reconstruct`` runs for a few seconds."""
    folder = tmp_path_factory.mktemp("larger")
    options = SceneOptions(n_participants=12, duration_s=15.0, frame_rate=120.0)
    write_trial(simulate_trial(options, seed=9), folder / "larger.c3d")
    return folder / "larger.c3d"


def _interrupt(trial: Path, folder: Path, *, when: str) -> tuple[int, str]:
    out = folder / "out"
    proc = _popen("reconstruct", str(trial), "--out", str(out))
    try:
        if when == "after 1 s":
            time.sleep(1.0)
        else:  # as soon as the outputs are being written beside --out
            deadline = time.monotonic() + 60
            while not any(p.name.startswith(".out.") for p in folder.iterdir()):
                assert proc.poll() is None, "finished before writing was seen"
                assert time.monotonic() < deadline
                time.sleep(0.005)
        assert proc.poll() is None, "finished before the interrupt"
        proc.send_signal(signal.SIGINT)
        code, _, stderr = _finish(proc, timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    return code, stderr


@pytest.mark.parametrize("when", ["after 1 s", "while writing"])
def test_an_interrupt_leaves_nothing_partial(
    larger_trial: Path, tmp_path: Path, when: str
) -> None:
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        # A background job of a non-interactive shell ignores SIGINT, and so does every
        # child it starts (as it should): there is no interrupt to test.
        pytest.skip("SIGINT is ignored in this process (started as a background job)")
    digest = _sha256(larger_trial)
    code, stderr = _interrupt(larger_trial, tmp_path, when=when)
    assert code > 0, (code, stderr)  # an exit status, not killed by the signal
    assert "Traceback" not in stderr
    assert "interrupted" in _one_error_line(stderr)
    assert _listing(tmp_path) == []
    assert _sha256(larger_trial) == digest


def test_inspect_reports_a_missing_unit_in_one_line(good_c3d: bytes, tmp_path: Path) -> None:
    at = good_c3d.index(b"UNITS")
    path = tmp_path / "nounits.c3d"
    path.write_bytes(good_c3d[:at] + b"UNITX" + good_c3d[at + 5 :])
    code, stdout, stderr = _finish(_popen("inspect", str(path), "--json"))
    assert code == 0, stderr
    assert json.loads(stdout)["units"] == "mm"
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1, stderr
    assert lines[0].startswith("crowdmocap: warning: "), stderr


def test_the_command_line_starts_without_loading_the_simulator() -> None:
    """A short start-up: every command builds the ``simulate`` options, not the simulator.

    (An interrupt during the imports, before ``main`` runs, gives Python's traceback.)
    """
    code = "import sys; from crowdmocap.cli import build_parser; build_parser(); "
    code += "print(sorted(m for m in ('scipy', 'matplotlib') if m in sys.modules))"
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=False
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"


def test_a_new_out_folder_gets_the_usual_permissions(good_c3d: bytes, tmp_path: Path) -> None:
    path = tmp_path / "trial.c3d"
    path.write_bytes(good_c3d)
    (tmp_path / "reference").mkdir()
    expected = (tmp_path / "reference").stat().st_mode & 0o777
    out = tmp_path / "out"
    code, _, stderr = _finish(
        _popen("reconstruct", str(path), "--out", str(out), "-q", "--no-report")
    )
    assert code == 0, stderr
    assert out.stat().st_mode & 0o777 == expected
