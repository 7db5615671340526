"""Print the acceptance table of the position estimation (issue 2).

Labeled 12-person ring trials (radius 2 m, ~1 m/s, gait sway/bob/yaw, 1 mm noise)
from ``tests/unit/reconstruction/_scenes.py``, markers hidden by the paper's Markov
model; error vs the full-data mean of the four markers, horizontal and 3-D.

Usage: .venv/bin/python scripts/tune_estimation.py [--seeds 3] [--seconds 60]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "unit"))

from reconstruction._scenes import make_ring_trial

from crowdmocap.reconstruction import estimate_trajectories_with_report

LEVELS = ((0.0, 1.0, 1.0, 5.0), (0.5, 1.0, 10.0, 150.0), (0.8, 2.0, 30.0, 300.0),
          (0.9, 2.0, 40.0, 400.0))  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--people", type=int, default=12)
    parser.add_argument("--methods", default="default,paper")
    parser.add_argument("--speed-wave", type=float, default=0.2)
    args = parser.parse_args()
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
