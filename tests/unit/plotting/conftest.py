"""A hand-built reconstruction of walkers on a 2 m ring, with known losses and ghosts."""

from __future__ import annotations

import numpy as np
import pytest

from crowdmocap.config import Config
from crowdmocap.data import (
    SOURCE_FIT,
    SOURCE_INTERPOLATED,
    SOURCE_MARKERS,
    SOURCE_NEIGHBOURS,
    STATUS_GHOST,
    STATUS_LABELED,
    Capture,
    Decision,
    Labeling,
    Trajectories,
)
from crowdmocap.geometry.lane import Alignment, CircleLane
from crowdmocap.pipeline import Reconstruction

RADIUS = 2.0
#: Marker offsets (forward, left, up) from the participant's mean marker, before centring.
BODY = np.array([[0.02, 0.0, 0.22], [0.0, 0.19, -0.07], [0.0, -0.21, -0.07], [0.03, -0.12, -0.08]])
BODY = BODY - BODY.mean(axis=0)


def _visibility(
    n_frames: int, n_series: int, loss: float, tau_frames: float, rng: np.random.Generator
) -> np.ndarray:
    """Alternating visible / lost runs: mean lost run ``tau_frames``, lost share ``loss``."""
    visible = np.ones((n_frames, n_series), dtype=bool)
    if loss <= 0:
        return visible
    seen_mean = tau_frames * (1 - loss) / loss
    for series in range(n_series):
        runs = []
        total = 0
        state = rng.random() > loss
        while total < n_frames:
            mean = seen_mean if state else tau_frames
            length = int(rng.geometric(1 / max(mean, 1.0)))
            runs.append((state, length))
            total += length
            state = not state
        values = np.concatenate([np.full(length, state) for state, length in runs])
        visible[:, series] = values[:n_frames]
    return visible


def build_reconstruction(
    rng: np.random.Generator,
    *,
    n_people: int = 3,
    seconds: float = 8.0,
    rate: float = 100.0,
    loss: tuple[float, ...] = (0.1, 0.3, 0.85),
    tau_s: tuple[float, ...] = (0.2, 0.5, 2.5),
    speed: float = -1.0,
    n_ghosts: int = 6,
    warnings: tuple[str, ...] = ("The floor is tilted by <3°> & was levelled.",),
) -> Reconstruction:
    """Walkers equally spaced on a ring, marker losses per participant, a few ghosts."""
    n_frames = int(seconds * rate)
    t = np.arange(n_frames) / rate
    s = (np.arange(n_people) / n_people * 2 * np.pi * RADIUS)[None, :] + speed * t[:, None]
    s = s + 0.05 * np.sin(2 * np.pi * 0.3 * t[:, None] + np.arange(n_people))
    lane = CircleLane(RADIUS)
    d = 0.1 * np.sin(2 * np.pi * 0.1 * t[:, None] + 2 * np.arange(n_people))
    xy = lane.from_lane(s, d)
    centre = np.concatenate((xy, np.full((n_frames, n_people, 1), 1.45)), axis=-1)
    forward = np.sign(speed) * lane.tangent(s)
    left = np.stack((-forward[..., 1], forward[..., 0]), axis=-1)
    markers = np.empty((n_frames, n_people, 4, 3))
    markers[..., :2] = (
        centre[:, :, None, :2]
        + BODY[None, None, :, 0, None] * forward[:, :, None, :]
        + BODY[None, None, :, 1, None] * left[:, :, None, :]
    )
    markers[..., 2] = centre[:, :, None, 2] + BODY[None, None, :, 2]
    markers += 0.002 * rng.standard_normal(markers.shape)
    visible = np.ones((n_frames, n_people, 4), dtype=bool)
    for p in range(n_people):
        visible[:, p] = _visibility(
            n_frames, 4, loss[p % len(loss)], tau_s[p % len(tau_s)] * rate, rng
        )
    dense = np.where(visible[..., None], markers, np.nan).reshape(n_frames, n_people * 4, 3)
    ghosts = np.full((n_frames, n_ghosts, 3), np.nan)
    for g in range(n_ghosts):
        start = int(rng.integers(0, n_frames - 50))
        length = int(rng.integers(3, 50))
        angle = rng.uniform(0, 2 * np.pi)
        ghosts[start : start + length, g] = [
            (RADIUS + 0.3) * np.cos(angle),
            (RADIUS + 0.3) * np.sin(angle),
            0.4,
        ]
    labels = [f"*{i}" for i in range(n_people * 4 + n_ghosts)]
    capture = Capture.from_dense(
        np.concatenate((dense, ghosts), axis=1), labels, rate, source="/data/ring <test>.c3d"
    )
    point = capture.fragment_point
    is_marker = point < n_people * 4
    participants = tuple(f"P{i + 1:02d}" for i in range(n_people))
    labeling = Labeling(
        capture,
        participants,
        ("H", "L", "R", "N"),
        np.where(is_marker, point // 4, -1),
        np.where(is_marker, point % 4, -1),
        np.where(is_marker, STATUS_LABELED, STATUS_GHOST).astype(np.int8),
        decisions=(
            Decision("link", (0, 1), 0.12, 0.9, "P01", "linked <b>across</b> a 1.2 s gap"),
            Decision("group", (2,), 0.05, None, "P02", "grouped with H"),
        ),
        info={"participant_count": {"estimated": n_people, "how": "test"}},
    )
    any_seen = visible.any(axis=2)
    source = np.full((n_frames, n_people), SOURCE_MARKERS, dtype=np.int8)
    source[~any_seen] = SOURCE_FIT
    # Long gaps are "interpolated" for the first, "neighbours" for the others.
    for p in range(n_people):
        starts = np.flatnonzero(np.diff(np.r_[0, (~any_seen[:, p]).astype(int)]) == 1)
        stops = np.flatnonzero(np.diff(np.r_[(~any_seen[:, p]).astype(int), 0]) == -1) + 1
        for a, b in zip(starts, stops, strict=True):
            if b - a > 0.5 * rate:
                source[a:b, p] = SOURCE_INTERPOLATED if p == 0 else SOURCE_NEIGHBOURS
    trajectories = Trajectories(
        rate, participants, centre, source, visible.sum(axis=2).astype(np.int8)
    )
    return Reconstruction(
        capture=capture,
        alignment=Alignment.identity(),
        lane=lane,
        labeling=labeling,
        trajectories=trajectories,
        config=Config(),
        labeled_input=False,
        estimation={},
        warnings=list(warnings),
        timings={"align": 0.1, "label": 0.5, "estimate": 0.7},
    )


@pytest.fixture
def small_reconstruction(rng: np.random.Generator) -> Reconstruction:
    """Three walkers on a 2 m ring: one well seen, one fair, one too poor to trust."""
    return build_reconstruction(rng)


@pytest.fixture(scope="session")
def shared_reconstruction() -> Reconstruction:
    """The same scene as ``small_reconstruction`` (same seed), built once per session."""
    return build_reconstruction(np.random.default_rng(12345))


@pytest.fixture(scope="session")
def report_dir(shared_reconstruction: Reconstruction, tmp_path_factory: pytest.TempPathFactory):
    """A folder holding the report of ``shared_reconstruction``, written once (read only)."""
    from crowdmocap.plotting.report import write_report

    folder = tmp_path_factory.mktemp("report")
    written = write_report(shared_reconstruction, folder)
    return folder, written
