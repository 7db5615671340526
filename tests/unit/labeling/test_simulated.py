"""The labeler on the project's realistic simulator, graded against its truth."""

from __future__ import annotations

import numpy as np
import pytest

from crowdmocap.labeling import label_capture

from ._metrics import score_truth_labeling

simulation = pytest.importorskip("crowdmocap.simulation")


def _run(rng, n_participants, count_given=True, **options):
    scene = simulation.SceneOptions(n_participants=n_participants, **options)
    trial = simulation.simulate_trial(scene, rng=rng)
    capture = trial.capture.with_samples(trial.alignment.apply(trial.capture.samples))
    result = label_capture(
        capture, trial.lane, n_participants=n_participants if count_given else None
    )
    return score_truth_labeling(trial.labeling, result)


@pytest.mark.slow
def test_sixteen_people_light_loss(rng):
    """16 walkers, ~10 % loss, short ghosts and static reflections (acceptance row 1)."""
    scores = _run(rng, 16, duration_s=20.0, loss_model="markov", markov_a=0.1)
    assert scores.right_participant >= 0.999
    assert scores.right_name >= 0.99
    assert scores.ghosts_taken <= 0.01


@pytest.mark.slow
def test_twenty_eight_people_heavy_loss_with_dropouts(rng):
    """28 walkers, ~32 % loss, whole-person dropouts up to 2.5 s, count not given."""
    scores = _run(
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
    scores = _run(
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
