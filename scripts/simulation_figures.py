"""Make the figures of docs/simulation.md (run from the repository root).

    .venv/bin/python scripts/simulation_figures.py [--seconds 30] [--out docs/figures]

Writes simulation_loss_density.png, simulation_fragment_durations.png,
simulation_speed_density.png and simulation_theta.png, and prints the numbers shown.
The real speed-density data is read from ../shared/data/fundamental_diagrams when present.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from crowdmocap.simulation import SceneOptions, simulate_trial
from crowdmocap.simulation.lanes import make_lane
from crowdmocap.simulation.walking import simulate_walk

REPO = Path(__file__).resolve().parents[1]
REAL = REPO.parent / "shared" / "data" / "fundamental_diagrams"
REAL_FILES = (
    "01_FD_germany_seyfried2005_all.txt",
    "21_stopAndGoWavesCaserne_germany_seyfried2010_all.txt",
    "09_gender_mixed_palestine_subaih2019_all.txt",
    "07_motivation_without_germany_lukowski2009_all.txt",
)


def loss_against_density(out: Path, seconds: float) -> None:
    counts = (8, 12, 16, 20, 24, 28)
    lane_length = 2 * np.pi * 2.0
    loss = []
    for n in counts:
        shares = [
            simulate_trial(SceneOptions(n_participants=n, duration_s=seconds), seed=s).loss_share
            for s in range(2)
        ]
        loss.append(shares)
        print(f"loss n={n}: {np.round(shares, 3)} mean {np.mean(shares):.3f}")
    loss_arr = np.asarray(loss)
    fig, ax = plt.subplots(figsize=(5, 3.5))
    density = np.asarray(counts) / lane_length
    ax.plot(density, 100 * loss_arr.mean(axis=1), "o-", label="simulated (mean of 2 seeds)")
    ax.plot(
        [16 / lane_length, 28 / lane_length], [10, 33], "s", color="C3", label="paper (approx.)"
    )
    ax.set_xlabel("density (people per metre of lane)")
    ax.set_ylabel("missing marker samples (%)")
    ax.set_title("Loss against density, 2 m ring, 12 cameras")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "simulation_loss_density.png", dpi=120)
    plt.close(fig)


def fragment_durations(out: Path, seconds: float) -> None:
    fig, axes = plt.subplots(1, 2, figsize=(8, 3.2), sharey=True)
    bins = np.logspace(np.log10(1 / 120), np.log10(seconds), 25)
    for ax, n, title in zip(axes, (16, 28), ("16 people (good)", "28 people (bad)"), strict=True):
        trial = simulate_trial(SceneOptions(n_participants=n, duration_s=seconds), seed=1)
        cap = trial.capture
        duration = cap.fragment_length / cap.frame_rate
        weights = cap.fragment_length / cap.n_samples
        ax.hist(duration, bins=bins, weights=100 * weights, color="C0")
        ax.set_xscale("log")
        ax.set_xlabel("fragment duration (s)")
        short = weights[duration < 1].sum()
        ax.set_title(f"{title}: {100 * trial.loss_share:.0f} % lost")
        print(
            f"fragments n={n}: {cap.n_fragments} fragments, {100 * short:.1f} % of samples "
            f"in fragments under 1 s"
        )
    axes[0].set_ylabel("share of samples (%)")
    fig.tight_layout()
    fig.savefig(out / "simulation_fragment_durations.png", dpi=120)
    plt.close(fig)


def speed_against_density(out: Path) -> None:
    lane = make_lane("circle", radius=2.0, straight_length=0.0, end_radius=1.0)
    counts = np.arange(4, 34, 2)
    speeds = []
    for n in counts:
        options = SceneOptions(n_participants=int(n), duration_s=120.0)
        walk = simulate_walk(options, lane, 120 * 120, rng=np.random.default_rng(int(n)))
        speeds.append(walk.speed.mean())
    density = counts / lane.length
    fig, ax = plt.subplots(figsize=(5, 3.5))
    if REAL.is_dir():
        real = np.concatenate([np.loadtxt(REAL / name, comments="#") for name in REAL_FILES])
        pick = np.random.default_rng(0).choice(real.shape[0], min(4000, real.shape[0]), False)
        ax.plot(real[pick, 0], real[pick, 1], ".", ms=2, alpha=0.3, color="0.5", label="real")
        for rho, v in zip(density, speeds, strict=True):
            near = np.abs(real[:, 0] - rho) < 0.1
            if near.sum() > 20:
                print(
                    f"speed rho={rho:.2f}: sim {v:.2f} real median {np.median(real[near, 1]):.2f}"
                )
    ax.plot(density, speeds, "o-", color="C3", label="simulated (mean speed)")
    ax.set_xlabel("density (1/m)")
    ax.set_ylabel("speed (m/s)")
    ax.set_xlim(0, 3.2)
    ax.set_title("Speed-density, single file")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "simulation_speed_density.png", dpi=120)
    plt.close(fig)


def theta_plot(out: Path) -> None:
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.2), sharey=True)
    for ax, n in zip(axes, (16, 28), strict=True):
        trial = simulate_trial(SceneOptions(n_participants=n, duration_s=20.0), seed=2)
        cap = trial.capture
        xy = trial.alignment.apply(cap.samples)[:, :2]
        theta = np.mod(np.arctan2(xy[:, 1], xy[:, 0]), 2 * np.pi)
        frag = cap.sample_fragment()
        ax.scatter(
            cap.sample_frame() / cap.frame_rate, theta, c=frag % 10, cmap="tab10", s=0.1, lw=0
        )
        ax.set_xlabel("time (s)")
        ax.set_title(f"{n} people: {cap.n_fragments} fragments")
    axes[0].set_ylabel("theta (rad)")
    fig.tight_layout()
    fig.savefig(out / "simulation_theta.png", dpi=120)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--out", type=Path, default=REPO / "docs" / "figures")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    speed_against_density(args.out)
    fragment_durations(args.out, args.seconds)
    theta_plot(args.out)
    loss_against_density(args.out, args.seconds)


if __name__ == "__main__":
    main()
