"""A simulated crowd capture with its ground truth (:func:`simulate_trial`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from crowdmocap.data import DEFAULT_MARKERS, SOURCE_MARKERS, Capture, Labeling, Trajectories
from crowdmocap.geometry.lane import Alignment, Lane
from crowdmocap.simulation.bodies import draw_bodies, place_bodies
from crowdmocap.simulation.cameras import camera_visibility, place_cameras
from crowdmocap.simulation.fragments import build_fragments, participant_ids
from crowdmocap.simulation.ghosts import simulate_ghosts
from crowdmocap.simulation.lanes import make_lane
from crowdmocap.simulation.marker_loss import markov_visibility
from crowdmocap.simulation.options import SceneOptions
from crowdmocap.simulation.walking import simulate_walk, walk_from_trajectories

__all__ = ["SimulatedTrial", "draw_alignment", "simulate_trial", "truth_dir", "write_trial"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class SimulatedTrial:
    """A simulated capture and the truth behind it.

    Parameters
    ----------
    capture
        The raw (or labeled) capture in the input frame, metres.
    alignment
        True transform from the input frame to the lane frame.
    lane
        True lane in the lane frame.
    labeling
        True participant and marker of every fragment (ghosts have status ``ghost``);
        its capture is ``capture`` split where a point jumps between markers.
    markers_true
        ``(n_frames, n_participants, 4, 3)`` noise-free markers H, L, R, N in the lane frame.
    visible
        ``(n_frames, n_participants, 4)`` True where the marker was reconstructed.
    trajectories
        Mean of each participant's four noise-free markers (lane frame).
    scene
        Every parameter of the simulation, the seed and what was drawn.
    """

    capture: Capture
    alignment: Alignment
    lane: Lane
    labeling: Labeling
    markers_true: FloatArray
    visible: NDArray[np.bool_]
    trajectories: Trajectories
    scene: dict[str, object] = field(default_factory=dict)

    @property
    def loss_share(self) -> float:
        """Share of participant-marker samples that are missing."""
        return float(1.0 - self.visible.mean()) if self.visible.size else 0.0


def _rotation(axis: FloatArray, angle: float) -> FloatArray:
    axis = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * (k @ k)


def draw_alignment(
    options: SceneOptions, *, rng: np.random.Generator
) -> tuple[Alignment, dict[str, object]]:
    """Draw the true input-to-lane transform (tilt, rotation about z, translation)."""
    tilt = options.floor_tilt_deg if options.floor_tilt_deg is not None else rng.uniform(0.5, 2.0)
    tilt_axis_deg = rng.uniform(0, 360)
    yaw = (
        options.floor_rotation_deg
        if options.floor_rotation_deg is not None
        else rng.uniform(0, 360)
    )
    shift = (
        np.asarray(options.floor_translation_m, dtype=np.float64)
        if options.floor_translation_m is not None
        else np.array([rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-0.2, 0.2)])
    )
    a = math.radians(tilt_axis_deg)
    to_input = _rotation(np.array([0.0, 0.0, 1.0]), math.radians(yaw)) @ _rotation(
        np.array([math.cos(a), math.sin(a), 0.0]), math.radians(tilt)
    )
    alignment = Alignment(to_input.T, -to_input.T @ shift)
    drawn = {
        "tilt_deg": float(tilt),
        "tilt_axis_deg": float(tilt_axis_deg),
        "rotation_about_z_deg": float(yaw),
        "lane_centre_in_input_m": shift.tolist(),
    }
    return alignment, drawn


def _dropouts(visible: NDArray[np.bool_], options: SceneOptions, rng: np.random.Generator) -> int:
    """Hide all four markers of a participant for random spells; return their number."""
    n_frames, n = visible.shape[:2]
    duration = n_frames / options.frame_rate
    count = 0
    for p in range(n):
        for _ in range(int(rng.poisson(options.dropout_rate_hz * duration))):
            length = int(rng.uniform(0.2, options.dropout_max_s) * options.frame_rate)
            start = int(rng.integers(0, max(1, n_frames - length)))
            visible[start : start + length, p] = False
            count += 1
    return count


def simulate_trial(
    options: SceneOptions,
    *,
    rng: np.random.Generator | None = None,
    seed: int | None = None,
) -> SimulatedTrial:
    """Simulate a crowd capture and its ground truth.

    Parameters
    ----------
    options
        The scene.
    rng
        Source of randomness; when None, ``numpy.random.default_rng(seed)``.
    seed
        Recorded in ``scene["seed"]`` (and used when ``rng`` is None).

    Returns
    -------
    SimulatedTrial
        The capture in the input frame and the truth in the lane frame.
    """
    if rng is None:
        rng = np.random.default_rng(seed)
    lane = make_lane(
        options.lane,
        radius=options.radius_m,
        straight_length=options.straight_length_m,
        end_radius=options.end_radius_m,
    )
    if options.from_trajectories is not None:
        walk = walk_from_trajectories(options, lane, rng=rng)
    else:
        walk = simulate_walk(
            options, lane, round(options.duration_s * options.frame_rate), rng=rng
        )
    n_frames, n = walk.s.shape
    bodies = draw_bodies(n, rng=rng, heights=walk.heights)
    markers, centre, forward = place_bodies(
        bodies,
        lane,
        walk.s,
        walk.d,
        walk.speed,
        direction=options.direction,
        frame_rate=options.frame_rate,
        heading_smooth_s=options.heading_smooth_s if options.body_heading == "walk" else None,
    )
    cameras = place_cameras(options, lane)
    n_dropouts = 0
    if options.loss_model == "cameras":
        visible, _ = camera_visibility(
            markers,
            centre,
            forward,
            bodies,
            cameras,
            options,
            order_key=np.mod(walk.s, lane.length),
        )
        if options.flicker_a > 0:
            flicker = markov_visibility(
                n_frames,
                4 * n,
                a=options.flicker_a,
                tau_s=max(options.flicker_tau_s, 1.0 / options.frame_rate),
                frame_rate=options.frame_rate,
                rng=rng,
            )
            visible &= flicker.reshape(n_frames, n, 4)
    else:
        visible = markov_visibility(
            n_frames,
            4 * n,
            a=options.markov_a,
            tau_s=max(options.markov_tau_s, 1.0 / options.frame_rate),
            frame_rate=options.frame_rate,
            rng=rng,
        ).reshape(n_frames, n, 4)
    if options.dropout_rate_hz > 0:
        n_dropouts = _dropouts(visible, options, rng)
    noisy = markers + rng.normal(0.0, options.noise_m, size=markers.shape)
    ghosts = simulate_ghosts(options, lane, markers, rng=rng)
    ghost_samples = ghosts.samples + rng.normal(0.0, options.noise_m, size=ghosts.samples.shape)
    alignment, drawn = draw_alignment(options, rng=rng)
    participants = participant_ids(n)
    fragments = build_fragments(
        noisy,
        markers,
        visible,
        ghosts,
        ghost_samples,
        alignment,
        options,
        participants=participants,
        rng=rng,
    )
    labeling = Labeling(
        capture=fragments.truth_capture,
        participants=participants,
        markers=DEFAULT_MARKERS,
        participant=fragments.participant,
        marker=fragments.marker,
        status=fragments.status,
        info={"truth": True},
    )
    trajectories = Trajectories(
        frame_rate=options.frame_rate,
        participants=participants,
        positions=markers.mean(axis=2),
        source=np.full((n_frames, n), SOURCE_MARKERS, dtype=np.int8),
        n_markers=visible.sum(axis=2).astype(np.int8),
    )
    capture = fragments.capture
    scene: dict[str, object] = {
        "options": options.to_dict(),
        "seed": seed,
        "n_frames": n_frames,
        "n_participants": n,
        "participants": list(participants),
        "markers": list(DEFAULT_MARKERS),
        "lane": lane.to_dict(),
        "alignment": {**alignment.to_dict(), **drawn},
        "cameras_m": np.round(cameras, 4).tolist(),
        "bodies": bodies.to_dict(),
        "walk": walk.info,
        "statistics": {
            "loss_share": float(1.0 - visible.mean()) if visible.size else 0.0,
            "n_points": capture.n_points,
            "n_fragments": capture.n_fragments,
            "n_truth_fragments": labeling.capture.n_fragments,
            "n_ghosts": ghosts.n_ghosts,
            "n_static_ghosts": int(ghosts.static.sum()),
            "n_jumps": fragments.n_jumps,
            "n_dropouts": n_dropouts,
            "mean_speed_mps": float(walk.speed.mean()) if walk.speed.size else 0.0,
        },
    }
    return SimulatedTrial(
        capture=capture,
        alignment=alignment,
        lane=lane,
        labeling=labeling,
        markers_true=markers,
        visible=visible,
        trajectories=trajectories,
        scene=scene,
    )


def truth_dir(path: str | Path) -> Path:
    """Return the truth folder ``TRIAL.truth`` beside ``TRIAL.c3d``."""
    path = Path(path)
    return path.with_name(path.stem + ".truth")


def write_trial(trial: SimulatedTrial, path: str | Path) -> None:
    """Write ``TRIAL.c3d`` and the truth folder ``TRIAL.truth/`` beside it.

    The truth holds ``markers.csv`` (every truth fragment's participant, marker and
    status), ``trajectories.csv`` (lane frame), ``alignment.json`` (the true transform
    and lane) and ``scene.json`` (every parameter).

    Parameters
    ----------
    trial
        The simulated trial.
    path
        Path of the C3D file to write (``.c3d``).
    """
    from crowdmocap.io import (
        write_c3d,
        write_json,
        write_markers_csv,
        write_trajectories_csv,
    )

    path = Path(path)
    truth = truth_dir(path)
    truth.mkdir(parents=True, exist_ok=True)
    write_c3d(path, trial.capture, units="mm")
    write_markers_csv(truth / "markers.csv", trial.labeling)
    write_trajectories_csv(truth / "trajectories.csv", trial.trajectories, lane=trial.lane)
    alignment = {
        **trial.alignment.to_dict(),
        "lane": trial.lane.to_dict(),
        "tilt_deg": trial.alignment.tilt_deg(),
    }
    write_json(truth / "alignment.json", alignment)
    write_json(truth / "scene.json", trial.scene)
