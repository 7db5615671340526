"""Make an interrupt (Ctrl-C) impossible to lose.

Python turns SIGINT into :class:`KeyboardInterrupt` wherever the main thread happens to
be. Where that is a weak-reference callback or a finaliser (the import system runs
such callbacks while it imports a module), Python prints "Exception ignored" and goes
on: the interrupt is lost and the command would finish as if nothing happened.
:func:`install` remembers every interrupt (and keeps Python from printing a traceback
for one it swallows), and :func:`check` raises it again before a command moves its
outputs into place, so an interrupted command always ends with the interrupt's status,
its one line and nothing written.
"""

from __future__ import annotations

import signal
import sys
from types import FrameType
from typing import Any

__all__ = ["check", "install", "interrupted"]

_STATE = {"interrupted": False}


def _on_interrupt(signum: int, frame: FrameType | None) -> None:
    _STATE["interrupted"] = True
    raise KeyboardInterrupt


def _quiet_when_remembered(unraisable: Any) -> None:
    if isinstance(unraisable.exc_value, KeyboardInterrupt) and _STATE["interrupted"]:
        return  # remembered: :func:`check` raises it where it counts
    sys.__unraisablehook__(unraisable)


def install() -> None:
    """Remember every SIGINT from now on (and raise it as usual); forget earlier ones.

    Does nothing where SIGINT is ignored (a background job of a shell) or handled by
    someone else: only Python's own handler is replaced, and then an interrupt Python
    swallows is no longer printed as "Exception ignored" with a traceback.
    """
    _STATE["interrupted"] = False
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, _on_interrupt)
        sys.unraisablehook = _quiet_when_remembered


def interrupted() -> bool:
    """Whether an interrupt arrived since :func:`install`."""
    return _STATE["interrupted"]


def check() -> None:
    """Raise :class:`KeyboardInterrupt` if an interrupt arrived, even one Python lost.

    Raises
    ------
    KeyboardInterrupt
        When :func:`install` saw a SIGINT.
    """
    if _STATE["interrupted"]:
        raise KeyboardInterrupt
