"""Realistic crowd motion-capture trials with ground truth.

``simulate_trial(SceneOptions(...), rng=...)`` walks a crowd single file along a ring or
an oval lane (or replays real trajectories), dresses each participant with the four
markers H, L, R, N and gait, films them with cameras whose lines of sight bodies and
walls block, adds ghosts and noise, cuts the visible samples into fragments like
capture software and returns the capture in a tilted input frame with the truth.
``write_trial`` writes ``TRIAL.c3d`` and ``TRIAL.truth/``.
"""

from crowdmocap.simulation.marker_loss import markov_visibility
from crowdmocap.simulation.options import SceneOptions
from crowdmocap.simulation.trial import SimulatedTrial, simulate_trial, truth_dir, write_trial

__all__ = [
    "SceneOptions",
    "SimulatedTrial",
    "markov_visibility",
    "simulate_trial",
    "truth_dir",
    "write_trial",
]
