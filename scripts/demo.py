"""``make demo``: reconstruct the bundled sample trial and show where the outputs are.

The sample (``examples/sample_trial.c3d``, with its truth in
``examples/sample_trial.truth/``) was made by the project's simulator with
``scripts/make_sample_trial.py``; when it is missing, the simulator makes it again.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO / "examples" / "sample_trial.c3d"
OUT = REPO / "demo_output"


def main() -> int:
    """Run the demo; return the exit status."""
    if not SAMPLE.exists():
        subprocess.run(
            [sys.executable, str(REPO / "scripts" / "make_sample_trial.py")], check=True
        )
    command = [
        sys.executable,
        "-m",
        "crowdmocap",
        "reconstruct",
        str(SAMPLE),
        "--out",
        str(OUT),
        "--force",
    ]
    print("$ crowdmocap reconstruct", SAMPLE.relative_to(REPO), "--out", OUT.relative_to(REPO))
    status = subprocess.run(command, check=False).returncode
    if status != 0:
        return status
    truth = SAMPLE.with_suffix(".truth")
    if truth.is_dir():
        print("\n$ crowdmocap evaluate labeling", truth.relative_to(REPO), OUT.relative_to(REPO))
        cmd = [sys.executable, "-m", "crowdmocap", "evaluate", "labeling", str(truth), str(OUT)]
        proc = subprocess.run(cmd, check=False, capture_output=True, text=True)
        status = proc.returncode
        if status != 0:
            print(proc.stderr, file=sys.stderr)
            return status
        score = json.loads(proc.stdout)
        error = score.get("position_error", {})
        print(f"samples given to the right participant: {score['right_participant_share']:.2%}")
        print(f"samples with the right marker name:     {score['right_name_share']:.2%}")
        print(f"ghost samples taken:                    {score['ghost_taken_share']:.2%}")
        if error:
            print(
                f"position error: mean {1000 * error['mean_m']:.1f} mm, "
                f"max {1000 * error['max_m']:.1f} mm"
            )
    print(f"\nOpen {OUT / 'report.html'} in a browser to see the report.")
    return status


if __name__ == "__main__":
    sys.exit(main())
