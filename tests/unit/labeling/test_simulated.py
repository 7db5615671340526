"""The labeler on the project's realistic simulator, graded against its truth."""

from __future__ import annotations

import importlib
from dataclasses import replace

import numpy as np
import pytest

from crowdmocap.labeling import LabelingOptions, label_capture

from ._metrics import score_truth_labeling

simulation = pytest.importorskip("crowdmocap.simulation")


def _run(rng, n_participants, count_given=True, labeling=None, **options):
    scene = simulation.SceneOptions(n_participants=n_participants, **options)
    trial = simulation.simulate_trial(scene, rng=rng)
    capture = trial.capture.with_samples(trial.alignment.apply(trial.capture.samples))
    result = label_capture(
        capture,
        trial.lane,
        n_participants=n_participants if count_given else None,
        options=labeling,
    )
    return score_truth_labeling(trial.labeling, result), result


@pytest.mark.slow
def test_sixteen_people_light_loss(rng):
    """16 walkers, ~10 % loss, short ghosts and static reflections (acceptance row 1)."""
    scores, _ = _run(rng, 16, duration_s=20.0, loss_model="markov", markov_a=0.1)
    assert scores.right_participant >= 0.999
    assert scores.right_name >= 0.99
    assert scores.ghosts_taken <= 0.01


@pytest.mark.slow
def test_twenty_eight_people_heavy_loss_with_dropouts(rng):
    """28 walkers, ~32 % loss, whole-person dropouts up to 2.5 s, count not given."""
    scores, _ = _run(
        rng,
        28,
        count_given=False,
        duration_s=20.0,
        loss_model="markov",
        markov_a=0.32,
        dropout_rate_hz=0.03,
        dropout_max_s=2.5,
        direction=-1,
    )
    assert scores.n_participants == 28
    assert scores.right_participant >= 0.995
    assert scores.right_name >= 0.98
    assert scores.ghosts_taken <= 0.02


@pytest.mark.slow
def test_oval_lane_dense_and_slow(rng):
    """20 walkers on an oval, slow, ~28 % loss, points reused, jumps between markers."""
    scores, _ = _run(
        rng,
        20,
        duration_s=20.0,
        lane="oval",
        loss_model="markov",
        markov_a=0.28,
        desired_speed_mps=0.6,
        reuse_points=True,
        jump_fragments=True,
    )
    assert scores.right_participant >= 0.995
    assert scores.right_name >= 0.98
    assert scores.ghosts_taken <= 0.02
    assert np.isfinite(scores.right_name_strict)


def _marker_layout(role: int, above: float):
    """The simulator's bodies with marker ``role`` ``above`` metres over ``R``."""
    draw = importlib.import_module("crowdmocap.simulation.trial").draw_bodies

    def drawn(n, *, rng, heights=None):
        bodies = draw(n, rng=rng, heights=heights)
        rig = bodies.rig.copy()
        rig[:, role, 2] = rig[:, 2, 2] + above
        return replace(bodies, rig=rig)

    return drawn


@pytest.mark.slow
@pytest.mark.parametrize(
    ("role", "above", "gap"), [(3, 0.05, (0.06, 0.08, 0.12)), (0, 0.1, (0.05, 0.05, 0.08))]
)
def test_other_marker_layouts_keep_their_bodies_together(rng, monkeypatch, role, above, gap):
    """24 walkers, 20 s, the simulator's bodies but N 5 cm above R (a marker nearer the
    neck) or the head marker only 10 cm above the shoulders. With the fixed height gap
    (no two markers of one body 5-12 cm apart) N, or the head, is never grouped with the
    shoulders and walkers are split and mixed up; the gap measured on the trial's
    bodies keeps them whole (when written: 94.2 and 96.8 % to the right participant
    with the fixed gap, 100 % with the measured (0.067, 0.12) and (0.05, 0.072)). The
    fixed-gap run also leaves the groups' levels out of the links' costs: they now mend
    much of the split by themselves (99.3 % on the first layout's seed)."""
    trial_module = importlib.import_module("crowdmocap.simulation.trial")
    monkeypatch.setattr(trial_module, "draw_bodies", _marker_layout(role, above))
    seed = int(rng.integers(1 << 31))
    scores, result = _run(np.random.default_rng(seed), 24, duration_s=20.0)
    low, high = result.info["height_gap_m"]
    assert gap[0] <= low <= gap[1]
    assert np.isclose(high, gap[2], atol=0.01)
    assert scores.right_participant >= 0.995
    assert scores.right_name >= 0.98
    fixed = LabelingOptions(group_height_gap_from_trial=False, link_level_weight_m_per_m=0.0)
    before, _ = _run(np.random.default_rng(seed), 24, duration_s=20.0, labeling=fixed)
    assert before.right_participant < 0.98
