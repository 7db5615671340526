"""Run the acceptance trials of issues 2 and 3 through the command line and print a table.

Every trial is simulated by ``crowdmocap simulate`` at a fixed seed, reconstructed by
``crowdmocap reconstruct`` and graded by ``crowdmocap evaluate labeling`` against the
simulator's truth (positions compared in the true lane frame through both
``alignment.json`` files). Usage::

    .venv/bin/python scripts/acceptance.py [--only NAME ...] [--seeds 1] [--keep DIR]

The recipes are this project's reading of the issues' trial descriptions; the graders'
own generator differs, so margins matter more than passing.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
RING = REPO.parent / "shared" / "data" / "ring" / "croma_female_20_2.txt"

#: name -> (simulate options, reconstruct options, targets: participant, name, ghosts, mean, max)
TRIALS: dict[str, tuple[list[str], list[str], tuple[float, float, float, float, float]]] = {
    # Issue 2: labeled 12-person ring trials, tilted floor, Markov loss on every marker.
    "labeled-no-loss": (
        ["--participants", "12", "--seconds", "60", "--labeled", "--loss-model", "markov",
         "--markov-a", "0"], [], (1, 1, 1, 0.001, 0.005)),
    "labeled-a0.5-tau1": (
        ["--participants", "12", "--seconds", "60", "--labeled", "--loss-model", "markov",
         "--markov-a", "0.5", "--markov-tau", "1"], [], (1, 1, 1, 0.010, 0.150)),
    "labeled-a0.8-tau2": (
        ["--participants", "12", "--seconds", "60", "--labeled", "--loss-model", "markov",
         "--markov-a", "0.8", "--markov-tau", "2"], [], (1, 1, 1, 0.030, 0.300)),
    "labeled-a0.9-tau2": (
        ["--participants", "12", "--seconds", "60", "--labeled", "--loss-model", "markov",
         "--markov-a", "0.9", "--markov-tau", "2"], [], (1, 1, 1, 0.040, 0.400)),
    # Issue 3: raw trials, camera occlusion, ghosts, tilted floor, `*k` points.
    "raw16-circle": (
        ["--participants", "16", "--seconds", "60"], ["--participants", "16"],
        (0.999, 0.99, 0.01, 0.003, 0.060)),
    "raw28-dropouts": (
        ["--participants", "28", "--seconds", "60", "--dropout-rate", "0.02",
         "--dropout-max", "2.5"], ["--participants", "28"], (0.995, 0.98, 0.02, 0.010, 0.300)),
    "raw24-reused": (
        ["--participants", "24", "--seconds", "60", "--reuse-points", "--flicker-a", "0.12",
         "--direction", "cw"], ["--participants", "24"], (0.995, 0.98, 0.02, 0.010, 0.300)),
    "raw20-oval-real": (
        ["--participants", "20", "--seconds", "60", "--lane", "oval", "--from-trajectories",
         str(RING)], ["--participants", "20"], (0.995, 0.98, 0.02, 0.010, 0.300)),
    # The same file 40 s in: the jams of a trial under way (the file starts standing).
    "raw20-oval-late": (
        ["--participants", "20", "--seconds", "60", "--lane", "oval", "--from-trajectories",
         str(RING), "--trajectories-start", "40"], ["--participants", "20"],
        (0.995, 0.98, 0.02, 0.010, 0.300)),
    "raw20-short-fragments": (
        ["--participants", "20", "--seconds", "60", "--flicker-a", "0.25", "--flicker-tau",
         "0.15"], ["--participants", "20"], (0.99, 0.97, 0.02, 0.015, 0.300)),
    # Issue 3: the participant count found without --participants.
    "count-oval-real": (
        ["--participants", "20", "--seconds", "60", "--lane", "oval", "--from-trajectories",
         str(RING)], [], (0.99, 0.0, 1.0, 1.0, 1.0)),
    "count22-dropouts": (
        ["--participants", "22", "--seconds", "60", "--dropout-rate", "0.06",
         "--dropout-max", "2.5"], [], (0.99, 0.0, 1.0, 1.0, 1.0)),
}  # fmt: skip


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "crowdmocap", *args], capture_output=True, text=True, check=False
    )


def run_trial(name: str, seed: int, folder: Path) -> dict[str, object]:
    """Simulate, reconstruct and grade one trial; return its figures."""
    simulate, reconstruct, targets = TRIALS[name]
    trial = folder / f"{name}-{seed}.c3d"
    out = folder / f"{name}-{seed}.out"
    proc = _cli("simulate", "--seed", str(seed), "--out", str(trial), "-q", *simulate)
    if proc.returncode:
        return {"trial": name, "seed": seed, "error": proc.stderr.strip()}
    start = time.perf_counter()
    proc = _cli("reconstruct", str(trial), "--out", str(out), "--no-report", "-q", *reconstruct)
    seconds = time.perf_counter() - start
    if proc.returncode:
        return {"trial": name, "seed": seed, "error": proc.stderr.strip()}
    proc = _cli("evaluate", "labeling", str(trial.with_suffix(".truth")), str(out))
    score = json.loads(proc.stdout)
    scene = json.loads((trial.with_suffix(".truth") / "scene.json").read_text())
    summary = json.loads((out / "summary.json").read_text())
    error = score["position_error"]
    truth_alignment = json.loads((trial.with_suffix(".truth") / "alignment.json").read_text())
    tilt_truth = np.array(truth_alignment["rotation"])
    tilt_ours = np.array(json.loads((out / "alignment.json").read_text())["rotation"])
    level = float(np.degrees(np.arccos(np.clip(tilt_truth[2] @ tilt_ours[2], -1, 1))))
    return {
        "trial": name,
        "seed": seed,
        "loss": scene.get("statistics", {}).get("loss_share"),
        "participant": score["right_participant_share"],
        "name": score["right_name_share"],
        "ghosts": score["ghost_taken_share"],
        "mean_m": error["mean_m"],
        "max_m": error["max_m"],
        "missing": error["n_missing"],
        "found": summary["trial"]["n_participants"],
        "true": score["n_participants_truth"],
        "level_deg": level,
        "seconds": seconds,
        "targets": targets,
    }


def main() -> int:
    """Run the selected trials and print the table."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--only", nargs="*", default=list(TRIALS), choices=list(TRIALS))
    parser.add_argument("--seeds", type=int, default=1)
    parser.add_argument("--keep", type=Path, help="keep the trials in this folder")
    args = parser.parse_args()
    if args.keep is not None:
        args.keep.mkdir(parents=True, exist_ok=True)
        return _run(args, args.keep)
    # Without --keep the trials (up to 0.5 GB each) are removed one by one as they are
    # graded, and the folder at the end.
    with tempfile.TemporaryDirectory(prefix="crowdmocap-acceptance-") as tmp:
        return _run(args, Path(tmp))


def _remove_trial(folder: Path, name: str, seed: int) -> None:
    stem = folder / f"{name}-{seed}"
    stem.with_suffix(".c3d").unlink(missing_ok=True)
    for suffix in (".truth", ".out"):
        shutil.rmtree(stem.with_suffix(suffix), ignore_errors=True)


def _run(args: argparse.Namespace, folder: Path) -> int:
    print(
        f"{'trial':<22} {'seed':>4} {'loss':>5} {'part.':>7} {'name':>7} {'ghosts':>6} "
        f"{'mean mm':>8} {'max mm':>7} {'found':>6} {'level':>6} {'time':>6}  verdict"
    )
    failed = 0
    for name in args.only:
        for seed in range(1, args.seeds + 1):
            row = run_trial(name, seed, folder)
            if args.keep is None:
                _remove_trial(folder, name, seed)
            if "error" in row:
                print(f"{name:<22} {seed:>4} ERROR {row['error']}")
                failed += 1
                continue
            part, nam, ghost, mean, worst = row["targets"]  # type: ignore[misc]
            ok = (
                row["participant"] >= part  # type: ignore[operator]
                and row["name"] >= nam  # type: ignore[operator]
                and row["ghosts"] <= ghost  # type: ignore[operator]
                and row["mean_m"] <= mean  # type: ignore[operator]
                and row["max_m"] <= worst  # type: ignore[operator]
                and row["found"] == row["true"]
                and row["missing"] == 0
                and row["level_deg"] <= 0.05  # type: ignore[operator]
            )
            failed += not ok
            loss = "-" if row["loss"] is None else f"{row['loss']:.2f}"
            print(
                f"{name:<22} {seed:>4} {loss:>5} "
                f"{row['participant']:7.2%} {row['name']:7.2%} {row['ghosts']:6.2%} "
                f"{1000 * row['mean_m']:8.2f} {1000 * row['max_m']:7.1f} "  # type: ignore[operator]
                f"{row['found']:>3}/{row['true']:<2} {row['level_deg']:6.3f} "
                f"{row['seconds']:5.1f}s  {'ok' if ok else 'SHORT'}",
                flush=True,
            )
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
