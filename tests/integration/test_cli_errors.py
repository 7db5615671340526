"""The command line turns bad input into one line and exit 1, and loses nothing."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from crowdmocap.cli import main


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "crowdmocap.cli", *args],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )


def _one_error_line(stderr: str) -> str:
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1, stderr
    assert lines[0].startswith("crowdmocap: error: "), stderr
    assert "Traceback" not in stderr
    return lines[0]


def test_missing_input_gives_one_line_and_exit_1(tmp_path: Path) -> None:
    out = tmp_path / "out"
    proc = _run("reconstruct", str(tmp_path / "absent.c3d"), "--out", str(out))
    assert proc.returncode == 1
    _one_error_line(proc.stderr)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "content",
    [b"", b"not a c3d file at all", np.random.default_rng(3).bytes(4096)],
    ids=["empty", "text", "random"],
)
def test_bad_files_give_one_line_and_leave_nothing(tmp_path: Path, content: bytes) -> None:
    bad = tmp_path / "bad.c3d"
    bad.write_bytes(content)
    out = tmp_path / "out"
    proc = _run("reconstruct", str(bad), "--out", str(out))
    assert proc.returncode == 1, proc.stderr
    _one_error_line(proc.stderr)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.c3d"]
    assert bad.read_bytes() == content


def test_usage_error_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["reconstruct"])
    assert exc.value.code == 2


def test_non_empty_out_is_refused_before_reading(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "mine.txt").write_text("keep me")
    proc = _run("reconstruct", str(tmp_path / "absent.c3d"), "--out", str(out))
    assert proc.returncode == 1
    line = _one_error_line(proc.stderr)
    assert "not empty" in line
    assert [p.name for p in out.iterdir()] == ["mine.txt"]
