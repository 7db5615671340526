"""Messages of the command line for a person at a terminal.

Quiet with ``-q``, stage timings with ``-v``; a progress bar only on a terminal and only
for stages that last more than a second.
"""

from __future__ import annotations

import sys
import threading
import time
from typing import Final, TextIO

__all__ = ["Console"]

PROG: Final = "crowdmocap"
#: A stage's bar appears once it has lasted this long (s).
SHOW_AFTER_S: Final = 1.0
BAR_WIDTH: Final = 24


class Console:
    """Print for a person: info, debug, and a stage progress bar on a terminal.

    Parameters
    ----------
    verbosity
        -1 quiet (errors only), 0 normal, 1 verbose (stage timings).
    stream
        Where to write (standard error by default).
    stages
        The names of the stages expected, for the bar's count.
    """

    def __init__(
        self, verbosity: int, stream: TextIO | None = None, stages: tuple[str, ...] = ()
    ) -> None:
        self.verbosity = verbosity
        self.stream: TextIO = stream if stream is not None else sys.stderr
        self.tty = self.stream.isatty()
        self.stages = stages
        self._stage: str | None = None
        self._start = 0.0
        self._done = 0
        self._lock = threading.Lock()
        self._ticker: threading.Thread | None = None
        self._stop = threading.Event()

    def info(self, text: str) -> None:
        """Print a line unless quiet."""
        if self.verbosity >= 0:
            self.clear()
            print(text, file=self.stream)

    def debug(self, text: str) -> None:
        """Print a line when verbose."""
        if self.verbosity >= 1:
            print(text, file=self.stream)

    def stage(self, name: str) -> None:
        """Start stage ``name``; report how long the previous one took (verbose)."""
        now = time.perf_counter()
        with self._lock:
            if self._stage is not None:
                self._done += 1
                if self.verbosity >= 1:
                    self._erase()
                    print(f"  {self._stage:<10} {now - self._start:7.2f} s", file=self.stream)
            self._stage, self._start = name, now
        if self.tty and self.verbosity >= 0 and self._ticker is None:
            self._ticker = threading.Thread(target=self._tick, daemon=True)
            self._ticker.start()

    def _bar(self, now: float) -> str:
        total = max(len(self.stages), self._done + 1)
        filled = round(BAR_WIDTH * self._done / total)
        bar = "#" * filled + "-" * (BAR_WIDTH - filled)
        return f"{PROG}: [{bar}] {self._done + 1}/{total} {self._stage} {now - self._start:5.1f} s"

    def _tick(self) -> None:
        while not self._stop.wait(0.2):
            with self._lock:
                now = time.perf_counter()
                if self._stage is not None and now - self._start >= SHOW_AFTER_S:
                    self.stream.write("\r\x1b[K" + self._bar(now))
                    self.stream.flush()

    def _erase(self) -> None:
        if self.tty:
            self.stream.write("\r\x1b[K")
            self.stream.flush()

    def clear(self) -> None:
        """Stop the bar and erase its line."""
        self._stop.set()
        if self._ticker is not None:
            self._ticker.join()
            self._ticker = None
        with self._lock:
            self._erase()

    def done(self) -> None:
        """Close the last stage and erase the bar."""
        self.stage("done")
        self.clear()
        self._stage = None
