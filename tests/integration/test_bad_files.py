"""Bad files through the command line (issue 7, acceptance).

Each bad input (truncated or corrupted copies of a real simulated C3D, a folder, an
unreadable file) gives exit 1 and one ``crowdmocap: error:`` line from both
``reconstruct`` and ``inspect --json``, no traceback, no signal, nothing in or beside
``--out`` and the input unchanged. A non-empty ``--out`` is refused, and with
``--force`` the user's files are kept. An interrupt leaves nothing partial.

The lead's ``test_cli_errors.py`` covers ``reconstruct`` on an empty, a text and a
random file and a missing input; here they are only run through ``inspect``.
Each case runs real processes (a crash of a reader must not take pytest down); the
two commands of a case run at the same time.
"""

from __future__ import annotations

import hashlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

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
    assert good[0] == 2 and good[1] == 0x50  # the layout the cuts below assume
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


def _check_refused(input_path: Path, folder: Path, before: list[str], *, inspect: bool) -> None:
    """Run both commands on ``input_path``; check exit 1, one line, nothing written."""
    digest = _sha256(input_path) if input_path.is_file() else None
    out = folder / "out"
    rec = _popen("reconstruct", str(input_path), "--out", str(out))
    ins = _popen("inspect", str(input_path), "--json") if inspect else None
    code, stdout, stderr = _finish(rec)
    assert code == 1, (code, stderr)
    _one_error_line(stderr)
    assert stdout == ""
    if ins is not None:
        code, stdout, stderr = _finish(ins)
        assert code == 1, (code, stderr)
        _one_error_line(stderr)
        assert stdout == ""
    assert _listing(folder) == before
    if digest is not None:
        assert _sha256(input_path) == digest


@pytest.mark.parametrize("name", BAD_NAMES)
def test_bad_c3d_files_are_refused_cleanly(name: str, good_c3d: bytes, tmp_path: Path) -> None:
    path = tmp_path / "trial.c3d"
    path.write_bytes(_bad(name, good_c3d))
    _check_refused(path, tmp_path, ["trial.c3d"], inspect=name not in INSPECTABLE)


def test_a_file_without_samples_is_inspected_but_not_reconstructed(
    good_c3d: bytes, tmp_path: Path
) -> None:
    path = tmp_path / "trial.c3d"
    path.write_bytes(_bad("NaN in every sample", good_c3d))
    code, stdout, stderr = _finish(_popen("inspect", str(path), "--json"))
    assert code == 0, stderr
    assert '"valid_share": 0.0' in stdout


@pytest.mark.parametrize(
    "content", [b"", np.random.default_rng(3).bytes(4096)], ids=["empty", "random"]
)
def test_inspect_refuses_empty_and_random_files(content: bytes, tmp_path: Path) -> None:
    path = tmp_path / "bad.c3d"
    path.write_bytes(content)
    code, stdout, stderr = _finish(_popen("inspect", str(path), "--json"))
    assert code == 1
    _one_error_line(stderr)
    assert stdout == ""
    assert path.read_bytes() == content


def test_a_missing_file(tmp_path: Path) -> None:
    code, _, stderr = _finish(_popen("inspect", str(tmp_path / "absent.c3d"), "--json"))
    assert code == 1
    assert "not found" in _one_error_line(stderr)
    assert _listing(tmp_path) == []


def test_a_folder_given_as_input(tmp_path: Path) -> None:
    (tmp_path / "trial.c3d").mkdir()
    _check_refused(tmp_path / "trial.c3d", tmp_path, ["trial.c3d"], inspect=True)


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads files whatever their mode")
def test_an_unreadable_file(good_c3d: bytes, tmp_path: Path) -> None:
    path = tmp_path / "trial.c3d"
    path.write_bytes(good_c3d)
    path.chmod(0)
    try:
        _check_refused(path, tmp_path, ["trial.c3d"], inspect=True)
    finally:
        path.chmod(0o644)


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
    return code, stderr


@pytest.mark.parametrize("when", ["after 1 s", "while writing"])
def test_an_interrupt_leaves_nothing_partial(
    larger_trial: Path, tmp_path: Path, when: str
) -> None:
    digest = _sha256(larger_trial)
    code, stderr = _interrupt(larger_trial, tmp_path, when=when)
    assert code > 0, (code, stderr)  # an exit status, not killed by the signal
    assert "Traceback" not in stderr
    assert "interrupted" in _one_error_line(stderr)
    assert _listing(tmp_path) == []
    assert _sha256(larger_trial) == digest
