"""The ``crowdmocap evaluate`` commands: robustness, overall and labeling.

Each ``run_*`` takes the parsed arguments and a print-like ``info`` callable for
progress lines (stderr), and returns the exit status. Output folders are written
through :func:`crowdmocap.staging.staged_output`: nothing partial is left behind.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from crowdmocap.errors import InputNotFoundError, InvalidFileError

__all__ = ["run_labeling", "run_overall", "run_robustness"]

Info = Callable[[str], None]


def _strict(value: Any) -> Any:
    """Make a value strict-JSON ready: numpy scalars to Python, non-finite to None."""
    if isinstance(value, dict):
        return {str(k): _strict(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_strict(v) for v in value]
    if isinstance(value, np.ndarray):
        return _strict(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value


def _dumps(content: Any) -> str:
    return json.dumps(_strict(content), indent=2, allow_nan=False)


def _workers() -> int:
    return max(1, min(2, os.cpu_count() or 1))


def run_robustness(args: argparse.Namespace, info: Info) -> int:
    """``crowdmocap evaluate robustness [--quick] --out DIR``.

    Writes ``robustness.csv`` (``method,a,tau_s,replicate,mean_error_m,max_error_m``),
    ``robustness.png`` (paper Fig. 6, both methods) and ``robustness.json`` (the run's
    settings, its duration and the mean error of every cell).
    """
    from crowdmocap.evaluation.robustness import RobustnessOptions, run_robustness_grid
    from crowdmocap.plotting.robustness import plot_robustness
    from crowdmocap.staging import check_output_dir, staged_output

    out = Path(args.out)
    force = bool(getattr(args, "force", False))
    check_output_dir(out, force=force)
    workers = _workers()
    quick = bool(getattr(args, "quick", False))
    options = (
        RobustnessOptions.quick(workers=workers) if quick else RobustnessOptions(workers=workers)
    )
    rng = np.random.default_rng(int(getattr(args, "seed", 0) or 0))
    info(
        f"robustness: {options.n_cells} cells x {options.n_replicates} replicates x "
        f"{len(options.methods)} methods, {options.n_participants} participants, "
        f"{options.duration_s:g} s, {workers} worker(s)"
    )
    start = time.perf_counter()
    shown = [0]

    def progress(done: int, total: int) -> None:
        tenth = (10 * done) // total
        if tenth > shown[0] or done == total:
            shown[0] = tenth
            info(f"robustness: {done}/{total} replicates ({time.perf_counter() - start:.0f} s)")

    table = run_robustness_grid(options, rng=rng, on_progress=progress)
    seconds = time.perf_counter() - start
    cells: dict[str, Any] = {}
    for method in options.methods:
        a, tau, mean, worst = table.cell_means(method)
        cells[method] = [
            {
                "a": float(a[i]),
                "tau_s": float(tau[j]),
                "mean_error_m": float(mean[i, j]),
                "max_error_m": float(worst[i, j]),
            }
            for i in range(a.size)
            for j in range(tau.size)
        ]
    with staged_output(out, force=force) as folder:
        table.write_csv(folder / "robustness.csv")
        plot_robustness(table, folder / "robustness.png")
        summary = {
            "quick": quick,
            "seed": int(getattr(args, "seed", 0) or 0),
            "seconds": seconds,
            **table.info,
            "cells": cells,
        }
        (folder / "robustness.json").write_text(_dumps(summary) + "\n", encoding="utf-8")
    info(f"robustness: wrote {out} in {seconds:.1f} s")
    return 0


def run_overall(args: argparse.Namespace, info: Info) -> int:
    """``crowdmocap evaluate overall [GOOD BAD] --out DIR``: writes ``overall.json``.

    Without trials, a good (16 participants) and a bad (28 participants) trial are
    simulated.
    """
    from crowdmocap.evaluation.overall import run_overall_evaluation, simulate_good_and_bad
    from crowdmocap.staging import check_output_dir, staged_output

    trials = list(getattr(args, "trials", None) or [])
    if len(trials) not in (0, 2):
        print(
            f"crowdmocap: error: expected no trial or two (GOOD BAD), but got {len(trials)}: "
            "give a good and a bad trial, or none to simulate them",
            file=sys.stderr,
        )
        return 2
    out = Path(args.out)
    force = bool(getattr(args, "force", False))
    check_output_dir(out, force=force)
    seed = int(getattr(args, "seed", 0) or 0)
    rng = np.random.default_rng(seed)
    start = time.perf_counter()
    counts: tuple[int | None, int | None] = (None, None)
    if trials:
        from crowdmocap.io import read_capture

        for path in trials:
            if not Path(path).is_file():
                raise InputNotFoundError(
                    "The trial does not exist", path=str(path), hint="check the path"
                )
        info(f"overall: reading {trials[0]} and {trials[1]}")
        good, bad = read_capture(trials[0]), read_capture(trials[1])
    else:
        info("overall: simulating a good (16 participants) and a bad (28 participants) trial")
        good, bad = simulate_good_and_bad(rng=rng, good_participants=16, bad_participants=28)
        counts = (16, 28)
    result = run_overall_evaluation(
        good,
        bad,
        rng=rng,
        good_participants=counts[0],
        bad_participants=counts[1],
        on_step=lambda text: info(f"overall: {text}"),
    )
    result["seed"] = seed
    result["seconds"] = time.perf_counter() - start
    with staged_output(out, force=force) as folder:
        (folder / "overall.json").write_text(_dumps(result) + "\n", encoding="utf-8")
    info(
        f"overall: theta mean difference {result['theta_mean_diff_rad']:.3g} rad "
        f"(paper 1.13e-2), r {result['r_mean_diff_m']:.3g} m (paper 6.73e-2); wrote {out}"
    )
    return 0


def _read_alignment(path: Path) -> Any:
    from crowdmocap.geometry.lane import Alignment

    try:
        content = json.loads(path.read_text(encoding="utf-8"))
        return Alignment(np.asarray(content["rotation"]), np.asarray(content["translation"]))
    except (KeyError, TypeError, ValueError) as exc:
        raise InvalidFileError(
            f"Expected rotation and translation in alignment.json, but reading failed: {exc}",
            path=str(path),
        ) from exc


def run_labeling(args: argparse.Namespace, info: Info) -> int:
    """``crowdmocap evaluate labeling TRUTH_DIR RESULT_DIR``: one JSON object on stdout.

    Both folders hold ``markers.csv``; when both also hold ``trajectories.csv``, the
    position errors are added, the result moved into the truth's lane frame through
    the two ``alignment.json`` when both exist.
    """
    from dataclasses import replace

    from crowdmocap.evaluation.labeling_score import score_labeling
    from crowdmocap.io import read_markers_csv, read_trajectories_csv

    truth_dir, result_dir = Path(args.truth), Path(args.result)
    for folder in (truth_dir, result_dir):
        if not (folder / "markers.csv").is_file():
            raise InputNotFoundError(
                "Expected a folder holding markers.csv",
                path=str(folder),
                hint="give a TRIAL.truth folder and a reconstruct output folder",
            )
    truth = read_markers_csv(truth_dir / "markers.csv")
    result = read_markers_csv(result_dir / "markers.csv")
    truth_traj = result_traj = None
    moved = False
    if (truth_dir / "trajectories.csv").is_file() and (result_dir / "trajectories.csv").is_file():
        truth_traj = read_trajectories_csv(truth_dir / "trajectories.csv")
        result_traj = read_trajectories_csv(result_dir / "trajectories.csv")
        a_truth, a_result = truth_dir / "alignment.json", result_dir / "alignment.json"
        if a_truth.is_file() and a_result.is_file():
            true_alignment, result_alignment = _read_alignment(a_truth), _read_alignment(a_result)
            positions = true_alignment.apply(result_alignment.invert(result_traj.positions))
            result_traj = replace(result_traj, positions=positions)
            moved = True
    info(f"labeling: scoring {result_dir} against {truth_dir}")
    scores = score_labeling(
        truth, result, truth_trajectories=truth_traj, result_trajectories=result_traj
    )
    scores["truth"] = str(truth_dir)
    scores["result"] = str(result_dir)
    if truth_traj is not None:
        scores["trajectories_in_truth_frame"] = moved
    print(_dumps(scores))
    return 0
