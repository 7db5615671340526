"""Labeling metrics up to relabelling of participants (Hungarian on sample overlap)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from crowdmocap.data import STATUS_GHOST, STATUS_LABELED, Labeling


@dataclass(frozen=True)
class Scores:
    """Sample shares (0..1) of a labeling against the truth."""

    right_participant: float
    right_name: float
    right_name_strict: float
    ghosts_taken: float
    n_participants: int


def score_labeling(truth_participant, truth_marker, truth_ghost, result: Labeling) -> Scores:
    """Score ``result`` against per-sample truth arrays of ``result.capture``.

    ``truth_participant``/``truth_marker`` are per sample (-1 for ghosts),
    ``truth_ghost`` per sample True for ghost samples.
    """
    cap = result.capture
    frag = cap.sample_fragment()
    labeled = result.status[frag] == STATUS_LABELED
    who = np.where(labeled, result.participant[frag], -1)
    which = np.where(labeled, result.marker[frag], -1)
    real = ~truth_ghost
    n_true = int(truth_participant.max()) + 1 if real.any() else 0
    n_res = max(len(result.participants), 1)
    overlap = np.zeros((n_true, n_res))
    both = real & (who >= 0)
    np.add.at(overlap, (truth_participant[both], who[both]), 1)
    rows, cols = linear_sum_assignment(-overlap)
    mapping = np.full(n_res, -1)
    mapping[cols] = rows
    mapped = np.where(who >= 0, mapping[np.maximum(who, 0)], -1)
    right_p = real & (mapped == truth_participant)
    forgive = np.array([0, 1, 2, 2])
    right_n = right_p & (forgive[np.maximum(which, 0)] == forgive[np.maximum(truth_marker, 0)])
    strict = right_p & (which == truth_marker)
    n_real = max(int(real.sum()), 1)
    ghosts = truth_ghost & (who >= 0)
    return Scores(
        right_participant=float(right_p.sum() / n_real),
        right_name=float(right_n.sum() / n_real),
        right_name_strict=float(strict.sum() / n_real),
        ghosts_taken=float(ghosts.sum() / max(int(truth_ghost.sum()), 1)),
        n_participants=len(result.participants),
    )


def score_scene(scene, result: Labeling) -> Scores:
    """Score against a :class:`_scenes.Scene` (point-level truth)."""
    cap = result.capture
    point = cap.fragment_point[cap.sample_fragment()]
    tp = scene.point_participant[point]
    tm = scene.point_marker[point]
    return score_labeling(tp, tm, tp < 0, result)


def score_truth_labeling(truth: Labeling, result: Labeling) -> Scores:
    """Score against a true Labeling over the same sample rows (e.g. the simulator's)."""
    tcap = truth.capture
    tfrag = tcap.sample_fragment()
    tp = np.where(truth.status[tfrag] == STATUS_LABELED, truth.participant[tfrag], -1)
    tm = np.where(truth.status[tfrag] == STATUS_LABELED, truth.marker[tfrag], -1)
    ghost = truth.status[tfrag] == STATUS_GHOST
    ghost |= tp < 0
    return score_labeling(tp, tm, ghost, result)
