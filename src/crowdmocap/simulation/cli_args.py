"""Command-line options of ``crowdmocap simulate`` and the function that runs it.

The CLI module wires these in::

    sub = subparsers.add_parser("simulate", help="simulate a crowd capture with truth")
    add_simulate_arguments(sub)
    sub.set_defaults(handler=run_simulate)

``run_simulate`` raises :class:`crowdmocap.errors.CrowdMocapError` subclasses for bad
options or an existing output, for the CLI to report in one line.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from pathlib import Path
from typing import cast

import numpy as np

from crowdmocap.errors import ConfigError, OutputExistsError
from crowdmocap.simulation.options import LANES, LOSS_MODELS, SceneOptions

__all__ = ["add_simulate_arguments", "options_from_args", "run_simulate"]


def add_simulate_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``crowdmocap simulate`` to ``parser``."""
    d = SceneOptions()
    req = parser.add_argument_group("required")
    req.add_argument("--participants", type=int, required=True, help="number of people")
    req.add_argument("--seconds", type=float, required=True, help="duration in seconds")
    req.add_argument("--seed", type=int, required=True, help="random seed")
    req.add_argument("--out", type=Path, required=True, help="TRIAL.c3d to write")
    g = parser.add_argument_group("scene")
    g.add_argument("--lane", choices=LANES, default=d.lane)
    g.add_argument("--radius", type=float, default=d.radius_m, help="circle radius (m)")
    g.add_argument("--straight-length", type=float, default=d.straight_length_m, help="oval (m)")
    g.add_argument("--end-radius", type=float, default=d.end_radius_m, help="oval ends (m)")
    g.add_argument("--lane-width", type=float, default=d.lane_width_m, help="(m)")
    g.add_argument(
        "--overtaking", action="store_true", help="two files side by side (lane >= 1.2 m)"
    )
    g.add_argument("--inner-wall-height", type=float, default=d.inner_wall_height_m)
    g.add_argument("--outer-wall-height", type=float, default=d.outer_wall_height_m)
    g.add_argument("--frame-rate", type=float, default=d.frame_rate, help="(Hz)")
    g.add_argument("--direction", choices=("ccw", "cw"), default="ccw")
    g.add_argument(
        "--body-heading",
        choices=("lane", "walk"),
        default=d.body_heading,
        help="torsos face along the lane or along their own walking direction",
    )
    g.add_argument(
        "--heading-smooth",
        type=float,
        default=d.heading_smooth_s,
        help="(s) averaging of the walking direction with --body-heading walk",
    )
    g.add_argument("--cameras", type=int, default=d.n_cameras, help="cameras on a ring")
    g.add_argument(
        "--camera-positions",
        default=None,
        help="explicit cameras 'x,y,z;x,y,z;...' in metres, lane frame",
    )
    g.add_argument("--min-cameras", type=int, default=d.min_cameras)
    g.add_argument("--noise-mm", type=float, default=d.noise_m * 1000)
    g.add_argument("--tilt-deg", type=float, default=None, help="floor tilt (default random)")
    g.add_argument(
        "--no-tilt", action="store_true", help="input frame = lane frame (identity transform)"
    )
    g.add_argument("--ghost-rate", type=float, default=d.short_ghost_rate_hz, help="per s")
    g.add_argument("--static-ghosts", type=int, default=d.n_static_ghosts)
    g.add_argument("--reuse-points", action="store_true")
    g.add_argument("--jump-fragments", action="store_true")
    g.add_argument("--loss-model", choices=LOSS_MODELS, default=d.loss_model)
    g.add_argument("--markov-a", type=float, default=d.markov_a)
    g.add_argument("--markov-tau", type=float, default=d.markov_tau_s, help="(s)")
    g.add_argument("--flicker-a", type=float, default=d.flicker_a, help="extra short losses")
    g.add_argument("--flicker-tau", type=float, default=d.flicker_tau_s, help="(s)")
    g.add_argument("--dropout-rate", type=float, default=d.dropout_rate_hz, help="per person/s")
    g.add_argument("--dropout-max", type=float, default=d.dropout_max_s, help="(s)")
    g.add_argument("--labeled", action="store_true", help="write P01:H labels")
    g.add_argument("--from-trajectories", type=Path, default=None, help="PeTrack text file")
    g.add_argument(
        "--trajectories-start",
        type=float,
        default=0.0,
        metavar="SECONDS",
        help="start this far into the file's common span (default 0)",
    )
    g.add_argument("--force", action="store_true", help="replace an existing trial")


def _cameras(text: str | None) -> tuple[tuple[float, float, float], ...] | None:
    if text is None:
        return None
    try:
        cams = tuple(
            (float(a), float(b), float(c))
            for a, b, c in (item.split(",") for item in text.split(";") if item.strip())
        )
    except ValueError as exc:
        raise ConfigError(
            f"Expected --camera-positions 'x,y,z;x,y,z;...', but got {text!r}",
            hint="give three numbers in metres per camera",
        ) from exc
    return cams


def options_from_args(args: argparse.Namespace) -> SceneOptions:
    """Build :class:`SceneOptions` from parsed ``simulate`` arguments."""
    flat = args.no_tilt
    return SceneOptions(
        lane=args.lane,
        radius_m=args.radius,
        straight_length_m=args.straight_length,
        end_radius_m=args.end_radius,
        lane_width_m=args.lane_width,
        overtaking=args.overtaking,
        inner_wall_height_m=args.inner_wall_height,
        outer_wall_height_m=args.outer_wall_height,
        n_participants=args.participants,
        duration_s=args.seconds,
        frame_rate=args.frame_rate,
        direction=1 if args.direction == "ccw" else -1,
        body_heading=args.body_heading,
        heading_smooth_s=args.heading_smooth,
        n_cameras=args.cameras,
        camera_positions=_cameras(args.camera_positions),
        min_cameras=args.min_cameras,
        noise_m=args.noise_mm / 1000,
        floor_tilt_deg=0.0 if flat else args.tilt_deg,
        floor_rotation_deg=0.0 if flat else None,
        floor_translation_m=(0.0, 0.0, 0.0) if flat else None,
        short_ghost_rate_hz=args.ghost_rate,
        n_static_ghosts=args.static_ghosts,
        reuse_points=args.reuse_points,
        jump_fragments=args.jump_fragments,
        loss_model=args.loss_model,
        markov_a=args.markov_a,
        markov_tau_s=args.markov_tau,
        flicker_a=args.flicker_a,
        flicker_tau_s=args.flicker_tau,
        dropout_rate_hz=args.dropout_rate,
        dropout_max_s=args.dropout_max,
        labeled=args.labeled,
        from_trajectories=None if args.from_trajectories is None else str(args.from_trajectories),
        trajectories_start_s=args.trajectories_start,
    )


def run_simulate(args: argparse.Namespace) -> int:
    """Simulate a trial and write ``--out`` and its ``.truth`` folder; return 0.

    The files are written in a temporary folder beside the output and moved into
    place when complete. An existing output is refused unless ``--force``.
    """
    # Imported here: building the parser of every command must not load the simulator.
    from crowdmocap.simulation.trial import simulate_trial, truth_dir, write_trial

    out = Path(args.out)
    if out.suffix.lower() != ".c3d":
        raise ConfigError(
            f"Expected --out to name a .c3d file, but got {str(out)!r}",
            hint="e.g. --out trial.c3d",
        )
    truth = truth_dir(out)
    exists = out.exists() or (truth.exists() and any(truth.iterdir()))
    if exists and not args.force:
        raise OutputExistsError(
            "Expected the output trial not to exist",
            path=str(out),
            hint="use --force to replace it",
        )
    options = options_from_args(args)
    trial = simulate_trial(options, rng=np.random.default_rng(args.seed), seed=args.seed)
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out.parent, prefix=f".{out.stem}.") as tmp:
        staged = Path(tmp) / out.name
        write_trial(trial, staged)
        if truth.exists():
            shutil.rmtree(truth)
        shutil.move(str(truth_dir(staged)), str(truth))
        shutil.move(str(staged), str(out))
    if not getattr(args, "quiet", False):
        stats = cast("dict[str, object]", trial.scene["statistics"])
        print(
            f"simulated {trial.trajectories.n_participants} participants, "
            f"{trial.capture.n_frames} frames at {trial.capture.frame_rate:g} Hz: "
            f"{stats['n_points']} points, {stats['n_fragments']} fragments, "
            f"{100 * trial.loss_share:.1f} % of marker samples missing, "
            f"{stats['n_ghosts']} ghosts -> {out} and {truth}/",
            file=sys.stdout,
        )
    return 0
