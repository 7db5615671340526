"""Print the acceptance table of the position estimation (issue 2).

Labeled 12-person ring trials (radius 2 m, ~1 m/s, gait sway/bob/yaw, 1 mm noise)
from ``tests/unit/reconstruction/_scenes.py``, markers hidden by the paper's Markov
model; error vs the full-data mean of the four markers, horizontal and 3-D.

Usage: .venv/bin/python scripts/tune_estimation.py [--seeds 3] [--seconds 60]

With ``--trial TRIAL.c3d`` (a ``crowdmocap simulate`` output, its ``TRIAL.truth/``
beside it; repeatable), the trial is labeled once by the pipeline and estimated with
the marker checks off (``outlier_tolerance=0``, the estimation before them) and on,
and the horizontal error against the truth is printed with the worst
participant-frames and how they were estimated:

    .venv/bin/python scripts/tune_estimation.py --trial /tmp/acc/raw24-reused-1.c3d \
        --participants 24
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "unit"))

from reconstruction._scenes import make_ring_trial

from crowdmocap.reconstruction import EstimationOptions, estimate_trajectories_with_report

LEVELS = ((0.0, 1.0, 1.0, 5.0), (0.5, 1.0, 10.0, 150.0), (0.8, 2.0, 30.0, 300.0),
          (0.9, 2.0, 40.0, 400.0))  # fmt: skip


def _truth_in_our_frame(trial: Path, reconstruction: object) -> np.ndarray:
    """The truth's positions, mapped into the reconstruction's lane frame and participants."""
    import json
    from dataclasses import replace

    from crowdmocap.evaluation.metrics import match_participants
    from crowdmocap.geometry.lane import Alignment
    from crowdmocap.io import read_trajectories_csv

    truth_dir = trial.with_suffix(".truth")
    truth = read_trajectories_csv(truth_dir / "trajectories.csv")
    given = json.loads((truth_dir / "alignment.json").read_text())
    true_alignment = Alignment(np.array(given["rotation"]), np.array(given["translation"]))
    ours = reconstruction.trajectories  # type: ignore[attr-defined]
    positions = reconstruction.alignment.apply(true_alignment.invert(truth.positions))  # type: ignore[attr-defined]
    renamed = replace(
        truth, positions=positions, participants=tuple("T" + p for p in truth.participants)
    )
    mapping = match_participants(renamed, ours)
    out = np.full(ours.positions.shape, np.nan)
    for true_id, our_id in mapping.items():
        out[:, ours.participants.index(our_id)] = positions[
            :, truth.participants.index(true_id[1:])
        ]
    return out


def run_trial(trial: Path, participants: int | None, worst: int) -> None:
    """Label a simulated trial once, estimate with the marker checks off and on."""
    from crowdmocap.config import Config
    from crowdmocap.data import SOURCES
    from crowdmocap.io import read_capture
    from crowdmocap.pipeline import run_reconstruction

    config = Config(participants=participants)
    reconstruction = run_reconstruction(read_capture(trial), config=config)
    truth = _truth_in_our_frame(trial, reconstruction)
    marker_set = reconstruction.labeling.marker_set()
    base = config.estimation or EstimationOptions()
    for name, options in (("checks off", replace_options(base, 0.0)), ("checks on", base)):
        start = time.process_time()
        traj, _ = estimate_trajectories_with_report(
            marker_set, reconstruction.lane, options=options
        )
        seconds = time.process_time() - start
        error = np.hypot(*(traj.positions[..., :2] - truth[..., :2]).transpose(2, 0, 1))
        print(
            f"{trial.stem} {name:>10}: mean {1e3 * np.nanmean(error):6.2f} mm, max "
            f"{1e3 * np.nanmax(error):6.1f} mm, "
            f"p99.9 {1e3 * np.nanpercentile(error, 99.9):6.1f} mm, cpu {seconds:.2f} s"
        )
        flat = np.argsort(np.nan_to_num(error, nan=-1.0), axis=None)[::-1]
        shown: set[int] = set()
        for k in flat:
            f, p = np.unravel_index(k, error.shape)
            if p in shown:
                continue
            shown.add(int(p))
            print(
                f"    {1e3 * error[f, p]:7.1f} mm  {traj.participants[p]} frame {f:5d} "
                f"{SOURCES[traj.source[f, p]]:>12} markers {traj.n_markers[f, p]}"
            )
            if len(shown) >= worst:
                break


def replace_options(options: EstimationOptions, tolerance: float) -> EstimationOptions:
    """The options with another ``outlier_tolerance``."""
    from dataclasses import replace

    return replace(options, outlier_tolerance=tolerance)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--trial", type=Path, action="append", default=[])
    parser.add_argument("--participants", type=int, default=None)
    parser.add_argument("--worst", type=int, default=5)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--people", type=int, default=12)
    parser.add_argument("--methods", default="default,paper")
    parser.add_argument("--speed-wave", type=float, default=0.2)
    args = parser.parse_args()
    if args.trial:
        for trial in args.trial:
            run_trial(trial, args.participants, args.worst)
        return
    print(f"{'a':>4} {'tau':>4} {'method':>8} {'mean_h':>7} {'max_h':>7} {'mean_3d':>7} "
          f"{'max_3d':>7} {'target':>11} {'cpu_s':>6}  (mm)")  # fmt: skip
    for a, tau, t_mean, t_max in LEVELS:
        for method in args.methods.split(","):
            hs, h3, tmax, tmax3, secs = [], [], [], [], []
            for seed in range(args.seeds):
                rng = np.random.default_rng(1000 + seed)
                trial = make_ring_trial(
                    rng, n_people=args.people, seconds=args.seconds, a=a, tau=tau,
                    speed_wave=args.speed_wave,
                )  # fmt: skip
                start = time.process_time()
                traj, _ = estimate_trajectories_with_report(
                    trial.markers, trial.lane, method=method
                )
                secs.append(time.process_time() - start)
                diff = traj.positions - trial.truth
                eh = np.hypot(diff[..., 0], diff[..., 1])
                e3 = np.linalg.norm(diff, axis=-1)
                hs.append(np.nanmean(eh))
                h3.append(np.nanmean(e3))
                tmax.append(np.nanmax(eh) if np.isfinite(eh).all() else np.inf)
                tmax3.append(np.nanmax(e3) if np.isfinite(e3).all() else np.inf)
            print(
                f"{a:4.1f} {tau:4.1f} {method:>8} "
                f"{1e3 * np.mean(hs):7.2f} {1e3 * np.max(tmax):7.1f} "
                f"{1e3 * np.mean(h3):7.2f} {1e3 * np.max(tmax3):7.1f} "
                f"{f'<={t_mean:g}/<={t_max:g}':>11} {np.mean(secs):6.3f}"
            )


if __name__ == "__main__":
    main()
