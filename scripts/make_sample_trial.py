"""Make the bundled sample trial of ``make demo`` with the project's simulator.

Writes ``examples/sample_trial.c3d`` (a raw, unlabeled capture: 10 people walking single
file on a 2 m ring for 15 s at 120 Hz, points reused for later fragments to keep the
file small) and its ground truth in ``examples/sample_trial.truth/``.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "examples" / "sample_trial.c3d"


def main() -> int:
    """Simulate the sample trial; return the exit status."""
    OUT.parent.mkdir(exist_ok=True)
    command = [
        sys.executable, "-m", "crowdmocap", "simulate",
        "--participants", "10", "--seconds", "15", "--seed", "2026",
        "--reuse-points", "--out", str(OUT), "--force",
    ]  # fmt: skip
    return subprocess.run(command, check=False).returncode


if __name__ == "__main__":
    sys.exit(main())
