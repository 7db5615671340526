"""Realistic crowd motion-capture trials with ground truth.

``simulate_trial(SceneOptions(...), rng=...)`` walks a crowd single file along a ring or
an oval lane (or replays real trajectories), dresses each participant with the four
markers H, L, R, N and gait, films them with cameras whose lines of sight bodies and
walls block, adds ghosts and noise, cuts the visible samples into fragments like
capture software and returns the capture in a tilted input frame with the truth.
``write_trial`` writes ``TRIAL.c3d`` and ``TRIAL.truth/``.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from crowdmocap.simulation.options import SceneOptions

if TYPE_CHECKING:
    from crowdmocap.simulation.marker_loss import markov_visibility
    from crowdmocap.simulation.trial import SimulatedTrial, simulate_trial, truth_dir, write_trial

#: Names imported on first use: the simulator needs scipy, and every command of the
#: CLI imports this package to build the ``simulate`` options (1 s of start-up).
_LAZY = {
    "markov_visibility": "crowdmocap.simulation.marker_loss",
    "SimulatedTrial": "crowdmocap.simulation.trial",
    "simulate_trial": "crowdmocap.simulation.trial",
    "truth_dir": "crowdmocap.simulation.trial",
    "write_trial": "crowdmocap.simulation.trial",
}


def __getattr__(name: str) -> Any:
    """Import the simulator's heavy modules when one of their names is first used."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


__all__ = [
    "SceneOptions",
    "SimulatedTrial",
    "markov_visibility",
    "simulate_trial",
    "truth_dir",
    "write_trial",
]
