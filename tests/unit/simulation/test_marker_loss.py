"""The paper's two-state Markov loss model: steady share a, mean loss duration tau."""

from __future__ import annotations

import numpy as np
import pytest

from crowdmocap.data import find_runs
from crowdmocap.errors import InvalidDataError
from crowdmocap.simulation import markov_visibility


@pytest.mark.parametrize(("a", "tau_s"), [(0.3, 0.5), (0.8, 2.0), (0.05, 0.1)])
def test_steady_share_and_mean_loss_duration(rng: np.random.Generator, a: float, tau_s: float):
    frame_rate = 100.0
    visible = markov_visibility(60_000, 8, a=a, tau_s=tau_s, frame_rate=frame_rate, rng=rng)
    assert visible.shape == (60_000, 8)
    assert visible.dtype == bool
    assert abs((~visible).mean() - a) < 0.05
    runs = []
    for series in range(8):
        starts, stops = find_runs(~visible[:, series])
        inner = (starts > 0) & (stops < visible.shape[0])  # complete runs only
        runs.append((stops - starts)[inner])
    mean_loss_s = np.concatenate(runs).mean() / frame_rate
    assert mean_loss_s == pytest.approx(tau_s, rel=0.1)


def test_initial_state_is_visible_with_probability_one_minus_a(rng: np.random.Generator):
    visible = markov_visibility(1, 20_000, a=0.4, tau_s=1.0, frame_rate=120.0, rng=rng)
    assert visible[0].mean() == pytest.approx(0.6, abs=0.02)


def test_no_loss_when_a_is_zero(rng: np.random.Generator):
    assert markov_visibility(500, 3, a=0.0, tau_s=1.0, frame_rate=120.0, rng=rng).all()


def test_rejects_a_out_of_range(rng: np.random.Generator):
    with pytest.raises(InvalidDataError, match="0 <= a < 1"):
        markov_visibility(10, 1, a=1.0, tau_s=1.0, frame_rate=120.0, rng=rng)
    with pytest.raises(InvalidDataError, match="positive tau_s"):
        markov_visibility(10, 1, a=0.5, tau_s=0.0, frame_rate=120.0, rng=rng)
