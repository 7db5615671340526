from __future__ import annotations

from pathlib import Path

import pytest

from crowdmocap.errors import OutputExistsError
from crowdmocap.staging import staged_output


def test_new_folder_appears_only_when_complete(tmp_path: Path) -> None:
    out = tmp_path / "out"
    with staged_output(out) as staging:
        (staging / "a.csv").write_text("x")
        assert not out.exists()
    assert (out / "a.csv").read_text() == "x"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_failure_leaves_nothing_behind(tmp_path: Path) -> None:
    out = tmp_path / "out"

    def fail() -> None:
        with staged_output(out) as staging:
            (staging / "a.csv").write_text("x")
            raise RuntimeError("boom")

    with pytest.raises(RuntimeError, match="boom"):
        fail()
    assert list(tmp_path.iterdir()) == []


def test_interrupt_leaves_nothing_behind(tmp_path: Path) -> None:
    out = tmp_path / "out"

    def interrupt() -> None:
        with staged_output(out) as staging:
            (staging / "a.csv").write_text("x")
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        interrupt()
    assert list(tmp_path.iterdir()) == []


def test_an_interrupt_just_after_the_folder_is_made_leaves_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Ctrl-C arriving right after the temporary folder is created, before anything is
    written into it (the command-line test that interrupts "while writing" hit this
    moment once in a full run, and left ``.out.*.partial`` behind)."""
    import crowdmocap.staging as staging_module

    real_mkdir = staging_module.os.mkdir

    def mkdir_then_interrupt(path: Path, *args: object) -> None:
        real_mkdir(path)
        raise KeyboardInterrupt

    monkeypatch.setattr(staging_module.os, "mkdir", mkdir_then_interrupt)
    with pytest.raises(KeyboardInterrupt), staged_output(tmp_path / "out"):
        pass
    assert list(tmp_path.iterdir()) == []


def test_the_temporary_folder_follows_the_umask(tmp_path: Path) -> None:
    """Not private (as ``mkdtemp`` makes it): the outputs are moved into place as is."""
    import os

    umask = os.umask(0o022)
    try:
        with staged_output(tmp_path / "out") as staging:
            assert staging.name.startswith(".out.")
            assert staging.name.endswith(".partial")
            assert staging.stat().st_mode & 0o777 == 0o755
    finally:
        os.umask(umask)
    assert (tmp_path / "out").stat().st_mode & 0o777 == 0o755


def test_non_empty_folder_is_refused_and_unchanged(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "mine.txt").write_text("user data")
    with pytest.raises(OutputExistsError, match="not empty"), staged_output(out):
        pass
    assert [p.name for p in out.iterdir()] == ["mine.txt"]


def test_force_replaces_only_our_files(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "mine.txt").write_text("user data")
    (out / "a.csv").write_text("old")
    with staged_output(out, force=True) as staging:
        (staging / "a.csv").write_text("new")
    assert (out / "mine.txt").read_text() == "user data"
    assert (out / "a.csv").read_text() == "new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_empty_existing_folder_is_accepted(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    with staged_output(out) as staging:
        (staging / "a.csv").write_text("x")
    assert (out / "a.csv").exists()


def test_a_file_in_place_of_the_folder_is_refused(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.write_text("not a folder")
    with pytest.raises(OutputExistsError, match="not a folder"), staged_output(out):
        pass
