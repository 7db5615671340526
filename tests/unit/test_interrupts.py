"""An interrupt that Python swallows (in a weak-reference callback) is not lost."""

from __future__ import annotations

import os
import signal
import sys
import weakref
from collections.abc import Iterator
from pathlib import Path

import pytest

from crowdmocap import interrupts
from crowdmocap.staging import staged_output


@pytest.fixture
def python_handler() -> Iterator[None]:
    """Python's own SIGINT handler for the test (a background job starts with SIG_IGN)."""
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    hook = sys.unraisablehook
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, before)
        sys.unraisablehook = hook
        interrupts.install()  # forget the test's interrupt


class _Thing:
    pass


def _interrupt_inside_a_callback() -> None:
    """Send SIGINT while a weakref callback runs: Python prints "Exception ignored"."""
    thing = _Thing()
    ref = weakref.ref(thing, lambda _: os.kill(os.getpid(), signal.SIGINT))
    del thing  # the callback runs here and its KeyboardInterrupt is swallowed
    assert ref() is None


def test_a_swallowed_interrupt_stops_the_move_into_place(
    python_handler: None, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    interrupts.install()
    assert not interrupts.interrupted()
    out = tmp_path / "out"

    def write() -> None:
        with staged_output(out) as staging:
            (staging / "a.csv").write_text("x")
            _interrupt_inside_a_callback()
            (staging / "b.csv").write_text("y")  # the work went on: the interrupt was lost

    with pytest.raises(KeyboardInterrupt):
        write()
    assert interrupts.interrupted()
    assert list(tmp_path.iterdir()) == []
    assert capsys.readouterr().err == ""  # no "Exception ignored" traceback


def test_without_an_interrupt_the_outputs_are_moved(python_handler: None, tmp_path: Path) -> None:
    interrupts.install()
    with staged_output(tmp_path / "out") as staging:
        (staging / "a.csv").write_text("x")
    interrupts.check()
    assert (tmp_path / "out" / "a.csv").read_text() == "x"


def test_install_leaves_an_ignored_sigint_alone() -> None:
    before = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        interrupts.install()
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, before)


def test_a_swallowed_interrupt_stops_a_batch_trial_moving_into_place(
    python_handler: None, tmp_path: Path
) -> None:
    from crowdmocap.batch import _install

    staged = tmp_path / ".trial.partial"
    staged.mkdir()
    (staged / "a.csv").write_text("x")
    interrupts.install()
    _interrupt_inside_a_callback()
    with pytest.raises(KeyboardInterrupt):
        _install(staged, tmp_path / "trial", None)
    assert not (tmp_path / "trial").exists()
    assert (staged / "a.csv").read_text() == "x"  # left for the caller's cleanup
