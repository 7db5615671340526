"""Simulated trials: determinism, truth consistency, loss, ghosts, floor, fragments."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

from crowdmocap.data import STATUS_GHOST, STATUS_LABELED, Capture
from crowdmocap.errors import ConfigError, OutputExistsError
from crowdmocap.simulation import SceneOptions, SimulatedTrial, simulate_trial, write_trial
from crowdmocap.simulation.cli_args import add_simulate_arguments, run_simulate


def _trial(seed: int = 7, **options: object) -> SimulatedTrial:
    options.setdefault("duration_s", 3.0)
    return simulate_trial(SceneOptions(**options), rng=np.random.default_rng(seed), seed=seed)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def trial() -> SimulatedTrial:
    return _trial(n_participants=20)


def _measured_in_lane_frame(trial: SimulatedTrial) -> np.ndarray:
    return trial.alignment.apply(trial.labeling.marker_set().positions)


def test_same_seed_same_trial():
    a, b = _trial(seed=3, n_participants=8), _trial(seed=3, n_participants=8)
    np.testing.assert_array_equal(a.capture.samples, b.capture.samples)
    np.testing.assert_array_equal(a.capture.fragment_start, b.capture.fragment_start)
    assert a.capture.labels == b.capture.labels
    c = _trial(seed=4, n_participants=8)
    assert c.capture.n_samples != a.capture.n_samples or not np.array_equal(
        c.capture.samples, a.capture.samples
    )


def test_truth_trajectories_are_the_mean_of_the_measured_markers(trial: SimulatedTrial):
    measured = _measured_in_lane_frame(trial)
    all_four = np.isfinite(measured[..., 0]).all(axis=2)
    assert all_four.mean() > 0.3
    error = np.linalg.norm(measured.mean(axis=2) - trial.trajectories.positions, axis=-1)
    assert error[all_four].max() < 0.005
    # Every measured sample is its true marker plus ~1 mm noise.
    residual = np.linalg.norm(measured - trial.markers_true, axis=-1)
    assert np.nanmedian(residual) < 0.003
    assert np.array_equal(np.isfinite(measured[..., 0]), trial.visible)


def test_loss_share_and_ghosts(trial: SimulatedTrial):
    assert 0.03 < trial.loss_share < 0.6
    ghosts = trial.labeling.status == STATUS_GHOST
    assert ghosts.any()
    assert (trial.labeling.status == STATUS_LABELED).sum() > 80
    stats = trial.scene["statistics"]
    assert isinstance(stats, dict)
    assert stats["n_static_ghosts"] == 3


def test_loss_grows_with_density():
    loss = [_trial(n_participants=n, seed=11).loss_share for n in (16, 22, 28)]
    assert loss[0] < loss[2]
    assert loss[1] < loss[2]
    assert loss[0] < 0.2 < loss[2]


def test_floor_is_tilted_and_the_alignment_maps_input_to_lane_frame(trial: SimulatedTrial):
    assert 0.5 <= trial.alignment.tilt_deg() <= 2.0
    assert not np.allclose(trial.alignment.translation, 0.0)
    raw_z = trial.capture.samples[:, 2]
    lane_z = trial.alignment.apply(trial.capture.samples)[:, 2]
    assert lane_z.min() > -0.05  # nothing below the true floor
    assert np.ptp(raw_z - lane_z) > 0.01  # the input floor is not horizontal


def test_one_fragment_per_run_of_valid_samples(trial: SimulatedTrial):
    cap = trial.capture
    rebuilt = Capture.from_dense(cap.dense(), cap.labels, cap.frame_rate)
    assert rebuilt.n_fragments == cap.n_fragments
    assert cap.n_points == cap.n_fragments  # a new point each time a marker reappears
    assert all(label == f"*{k}" for k, label in enumerate(cap.labels))
    assert trial.labeling.capture.n_fragments == cap.n_fragments  # no jumps by default


def test_reused_points_hold_several_separated_fragments():
    trial = _trial(n_participants=24, reuse_points=True)
    cap = trial.capture
    assert cap.n_points < cap.n_fragments
    rebuilt = Capture.from_dense(cap.dense(), cap.labels, cap.frame_rate)
    assert rebuilt.n_fragments == cap.n_fragments  # fragments of a point never touch
    trial.labeling.marker_set()  # no participant marker twice at a frame


def test_jumping_fragments_are_split_in_the_truth():
    trial = _trial(n_participants=24, jump_fragments=True, jump_distance_m=0.6)
    stats = trial.scene["statistics"]
    assert isinstance(stats, dict)
    assert stats["n_jumps"] > 0
    truth = trial.labeling.capture
    assert truth.n_fragments > trial.capture.n_fragments
    np.testing.assert_array_equal(truth.samples, trial.capture.samples)
    measured = _measured_in_lane_frame(trial)
    residual = np.linalg.norm(measured - trial.markers_true, axis=-1)
    assert np.nanmax(residual) < 0.01  # the split truth names the right marker


def test_labeled_trial_names_points_by_participant_and_marker():
    trial = _trial(n_participants=6, labeled=True)
    labels = trial.capture.labels
    assert labels[:4] == ("P01:H", "P01:L", "P01:R", "P01:N")
    point = trial.capture.fragment_point
    labeled = trial.labeling.status == STATUS_LABELED
    assert np.all(
        point[labeled] == 4 * trial.labeling.participant[labeled] + trial.labeling.marker[labeled]
    )


def test_markov_loss_model_on_visible_markers():
    trial = _trial(
        n_participants=12,
        duration_s=20.0,
        loss_model="markov",
        markov_a=0.5,
        markov_tau_s=1.0,
        n_static_ghosts=0,
        short_ghost_rate_hz=0.0,
    )
    assert trial.loss_share == pytest.approx(0.5, abs=0.08)
    assert not (trial.labeling.status == STATUS_GHOST).any()


@pytest.mark.parametrize("direction", [1, -1])
def test_oval_lane_and_walking_direction(direction: int):
    trial = _trial(n_participants=16, lane="oval", direction=direction)
    assert trial.lane.kind == "oval"
    xy = trial.trajectories.positions[..., :2]
    s, d = trial.lane.to_lane(xy)
    assert np.all(np.abs(d) < 0.4)  # inside the 0.8 m lane
    assert np.ptp(xy[..., 0]) > np.ptp(xy[..., 1])  # straights along x
    ds = np.diff(trial.lane.unwrap(s, axis=0), axis=0)
    assert np.sign(np.median(ds)) == direction
    assert np.all(direction * ds > -1e-3)


def test_body_faces_the_walking_direction(trial: SimulatedTrial):
    markers = trial.markers_true
    left = markers[:, :, 1, :2] - markers[:, :, 2, :2]  # R -> L
    velocity = np.gradient(trial.trajectories.positions[..., :2], axis=0)
    cross = velocity[..., 0] * left[..., 1] - velocity[..., 1] * left[..., 0]
    moving = np.linalg.norm(velocity, axis=-1) * trial.capture.frame_rate > 0.3
    assert (cross[moving] > 0).mean() > 0.99  # L is on the left of the walking direction
    head = markers[:, :, 0, 2]
    assert np.all((head > 1.5) & (head < 2.0))


def _shoulder_angle_from_lane(trial: SimulatedTrial) -> np.ndarray:
    """Angle (degrees) of every torso from the lane's direction (perpendicular of
    R -> L against the lane's tangent), moving frames only."""
    markers = trial.markers_true
    left = markers[:, :, 1, :2] - markers[:, :, 2, :2]
    facing = np.stack((left[..., 1], -left[..., 0]), axis=-1)  # L - R turned by -90
    s, _ = trial.lane.to_lane(trial.trajectories.positions[..., :2])
    tangent = trial.lane.tangent(s)
    angle = np.degrees(
        np.arctan2(
            tangent[..., 0] * facing[..., 1] - tangent[..., 1] * facing[..., 0],
            np.sum(tangent * facing, axis=-1),
        )
    )
    velocity = np.gradient(trial.trajectories.positions[..., :2], axis=0)
    moving = np.linalg.norm(velocity, axis=-1) * trial.capture.frame_rate > 0.3
    return angle[moving]


def test_torsos_face_their_walk_with_body_heading_walk():
    """Replayed real walking drifts across the lane: with ``body_heading="walk"`` the
    torsos turn with it (far more spread from the lane's direction than the gait's
    few degrees of yaw), and stay facing forwards (within 90 degrees)."""
    along = _trial(n_participants=12, duration_s=20.0, lane="oval")
    turned = _trial(n_participants=12, duration_s=20.0, lane="oval", body_heading="walk")
    spread_along = float(np.std(_shoulder_angle_from_lane(along)))
    spread_turned = float(np.std(_shoulder_angle_from_lane(turned)))
    assert spread_along < 6.0
    assert spread_turned > spread_along + 1.0
    assert np.all(np.abs(_shoulder_angle_from_lane(turned)) < 90.0)
    with pytest.raises(ConfigError, match="body_heading"):
        SceneOptions(body_heading="sideways")


def test_order_along_the_lane_is_kept(trial: SimulatedTrial):
    s, _ = trial.lane.to_lane(trial.trajectories.positions[..., :2])
    unwrapped = trial.lane.unwrap(s, axis=0)
    order = np.argsort(unwrapped, axis=1)
    assert np.all(order == order[0])


def test_options_are_validated():
    with pytest.raises(ConfigError, match="lane to be one of"):
        SceneOptions(lane="square")
    with pytest.raises(ConfigError, match="direction"):
        SceneOptions(direction=0)
    with pytest.raises(ConfigError, match="at most"):
        SceneOptions(n_participants=60)
    with pytest.raises(ConfigError, match="loss_model"):
        SceneOptions(loss_model="random")


def test_write_trial_and_read_it_back(trial: SimulatedTrial, tmp_path: Path):
    from crowdmocap.io import read_capture

    write_trial(trial, tmp_path / "trial.c3d")
    back = read_capture(tmp_path / "trial.c3d")
    assert back.n_fragments == trial.capture.n_fragments
    np.testing.assert_allclose(back.samples, trial.capture.samples, atol=1e-5)
    truth = tmp_path / "trial.truth"
    names = {p.name for p in truth.iterdir()}
    assert names >= {"markers.csv", "trajectories.csv", "alignment.json", "scene.json"}
    alignment = json.loads((truth / "alignment.json").read_text())
    np.testing.assert_allclose(alignment["rotation"], trial.alignment.rotation)
    rows = (truth / "markers.csv").read_text().splitlines()
    assert len(rows) == 1 + trial.labeling.capture.n_fragments
    scene = json.loads((truth / "scene.json").read_text())
    assert scene["seed"] == 7


def test_run_simulate_refuses_an_existing_output(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
):
    parser = argparse.ArgumentParser()
    add_simulate_arguments(parser)
    out = tmp_path / "t.c3d"
    argv = ["--participants", "4", "--seconds", "1", "--seed", "2", "--out", str(out)]
    assert run_simulate(parser.parse_args(argv)) == 0
    assert out.is_file()
    assert (tmp_path / "t.truth" / "scene.json").is_file()
    assert "participants" in capsys.readouterr().out
    with pytest.raises(OutputExistsError, match="--force"):
        run_simulate(parser.parse_args(argv))
    assert run_simulate(parser.parse_args([*argv, "--force", "--no-tilt"])) == 0
    alignment = json.loads((tmp_path / "t.truth" / "alignment.json").read_text())
    np.testing.assert_allclose(alignment["rotation"], np.eye(3), atol=1e-12)
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_overtaking_in_a_wide_lane_changes_the_order_without_collisions():
    """Two files side by side in a 1.4 m lane: the faster outer file passes the inner one."""
    trial = _trial(n_participants=8, lane_width_m=1.4, overtaking=True, duration_s=15.0)
    s, d = trial.lane.to_lane(trial.trajectories.positions[..., :2])
    unwrapped = trial.lane.unwrap(s, axis=0)
    ranks = np.argsort(np.argsort(unwrapped - unwrapped[:, :1], axis=1), axis=1)
    assert np.any(ranks != ranks[0])  # someone passed someone
    xy = trial.trajectories.positions[::12, :, :2]
    gaps = np.linalg.norm(xy[:, :, None] - xy[:, None], axis=-1)
    gaps[:, np.arange(8), np.arange(8)] = np.inf
    assert gaps.min() > 0.2
    assert np.all(np.abs(d) < 0.7)
    assert 0.0 < trial.loss_share < 0.6
    with pytest.raises(ConfigError, match="overtaking"):
        SceneOptions(overtaking=True)
