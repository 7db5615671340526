"""Labeling scores on scenes worked out by hand."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from crowdmocap.data import Trajectories
from crowdmocap.errors import InvalidDataError
from crowdmocap.evaluation.labeling_score import score_labeling


@dataclass(frozen=True)
class Table:
    """Stand-in for ``crowdmocap.io.MarkersTable`` (same fields)."""

    point: np.ndarray
    first_frame: np.ndarray
    last_frame: np.ndarray
    label: np.ndarray
    participant: np.ndarray
    marker: np.ndarray
    status: np.ndarray


def table(rows: list[tuple[int, int, int, str, str, str]]) -> Table:
    point, first, last, who, which, status = zip(*rows, strict=True)
    return Table(
        np.array(point),
        np.array(first),
        np.array(last),
        np.array([f"*{p}" for p in point]),
        np.array(who),
        np.array(which),
        np.array(status),
    )


TRUTH = table(
    [
        (0, 0, 9, "A", "H", "labeled"),  # 10 samples
        (1, 0, 9, "A", "R", "labeled"),  # 10
        (2, 0, 9, "B", "H", "labeled"),  # 10
        (3, 0, 4, "B", "N", "labeled"),  # 5
        (3, 6, 9, "", "", "ghost"),  # 4 (point 3 reused by a ghost)
        (4, 0, 3, "", "", "ghost"),  # 4
    ]
)
RESULT = table(
    [
        (0, 0, 9, "Y", "H", "labeled"),  # A:H as Y:H
        (1, 0, 4, "Y", "N", "labeled"),  # A:R as Y:N (R/N swap)
        (1, 5, 9, "X", "R", "labeled"),  # A:R given to X (fragment split)
        (2, 0, 9, "X", "H", "labeled"),  # B:H as X:H
        (3, 0, 4, "", "", "unassigned"),  # B:N left out
        (3, 6, 9, "X", "L", "labeled"),  # a ghost taken
        (4, 0, 3, "", "", "ghost"),  # a ghost recognised
    ]
)


def test_hand_worked_scores() -> None:
    # By hand: 35 measured samples, 8 ghost samples.
    # Overlap (truth x result) on measured samples: A-X 5, A-Y 15, B-X 10, B-Y 0
    # -> best one-to-one matching Y->A, X->B (25 samples).
    # Right participant: point 0 (10) + point 1 frames 0-4 (5) + point 2 (10) = 25 / 35.
    # Strict names: point 0 and point 2 = 20 / 35; forgiving the R/N swap: 25 / 35.
    # Wrong participant: point 1 frames 5-9 = 5 / 35; unassigned: point 3 frames 0-4 = 5 / 35.
    # Ghosts taken: 4 of 8.  Result labeled samples: 10 + 5 + 5 + 10 + 4 = 34.
    # IDTP = 25, IDFP = 34 - 25 = 9, IDFN = 35 - 25 = 10, IDF1 = 50 / 69.
    # Marker identities: (A,H)-(Y,H) 10, (A,R)-(Y,N) 5 or (X,R) 5, (B,H)-(X,H) 10 -> IDTP 25.
    # Switches: track A:R goes Y:N -> X:R once; the others never change: 1.
    s = score_labeling(TRUTH, RESULT)
    assert s["n_measured_samples"] == 35
    assert s["n_ghost_samples"] == 8
    assert s["participant_match"] == {"X": "B", "Y": "A"}
    assert s["right_participant_share"] == pytest.approx(25 / 35)
    assert s["right_name_share"] == pytest.approx(25 / 35)
    assert s["right_name_share_strict"] == pytest.approx(20 / 35)
    assert s["wrong_participant_share"] == pytest.approx(5 / 35)
    assert s["unassigned_share"] == pytest.approx(5 / 35)
    assert s["ghost_taken_share"] == pytest.approx(0.5)
    assert (s["idtp"], s["idfp"], s["idfn"]) == (25, 9, 10)
    assert s["idf1"] == pytest.approx(50 / 69)
    assert s["marker_idtp"] == 25
    assert s["marker_idf1"] == pytest.approx(50 / 69)
    assert s["identity_switches"] == 1
    assert s["participant_identity_switches"] == 1
    assert s["per_participant"]["A"]["right_participant_share"] == pytest.approx(15 / 20)


def test_idf1_two_hypotheses_on_one_track() -> None:
    # One true track of 10 samples; the result calls frames 0-5 P1 and frames 6-9 P2.
    # Matching 1 -> P1: IDTP 6, IDFN 4, IDFP 4, IDF1 = 12 / 20 = 0.6; one switch.
    truth = table([(0, 0, 9, "T", "H", "labeled")])
    result = table([(0, 0, 5, "P1", "H", "labeled"), (0, 6, 9, "P2", "H", "labeled")])
    s = score_labeling(truth, result)
    assert (s["idtp"], s["idfp"], s["idfn"]) == (6, 4, 4)
    assert s["idf1"] == pytest.approx(0.6)
    assert s["idp"] == pytest.approx(0.6)
    assert s["identity_switches"] == 1
    assert s["right_participant_share"] == pytest.approx(0.6)


def test_perfect_result_with_other_names_and_split_rows() -> None:
    renamed = table(
        [
            (0, 0, 3, "Q", "H", "labeled"),
            (0, 4, 9, "Q", "H", "labeled"),
            (1, 0, 9, "Q", "R", "labeled"),
            (2, 0, 9, "Z", "H", "labeled"),
            (3, 0, 4, "Z", "N", "labeled"),
            (3, 6, 9, "", "", "ghost"),
            (4, 0, 3, "", "", "unassigned"),
        ]
    )
    s = score_labeling(TRUTH, renamed)
    assert s["right_name_share_strict"] == 1.0
    assert s["idf1"] == 1.0
    assert s["identity_switches"] == 0
    assert s["ghost_taken_share"] == 0.0


def test_position_error_with_matched_names() -> None:
    n = 5
    truth_pos = np.zeros((n, 2, 3))
    truth_pos[:, 1, 0] = 1.0
    estimate = truth_pos[:, ::-1].copy()  # result X holds B's position, Y holds A's
    estimate[:, :, 1] += 0.01  # 1 cm off horizontally
    estimate[:, :, 2] += 0.5  # height is ignored
    zeros = np.zeros((n, 2), dtype=np.int8)
    truth_traj = Trajectories(120.0, ("A", "B"), truth_pos, zeros, zeros + 4)
    result_traj = Trajectories(120.0, ("X", "Y"), estimate, zeros, zeros + 4)
    s = score_labeling(
        TRUTH, RESULT, truth_trajectories=truth_traj, result_trajectories=result_traj
    )
    error = s["position_error"]
    assert error["mean_m"] == pytest.approx(0.01)
    assert error["max_m"] == pytest.approx(0.01)


def test_overlapping_fragments_are_refused() -> None:
    bad = table([(0, 0, 5, "A", "H", "labeled"), (0, 5, 9, "A", "H", "labeled")])
    with pytest.raises(InvalidDataError, match="not to overlap"):
        score_labeling(bad, TRUTH)


def test_many_samples_are_fast(rng: np.random.Generator) -> None:
    # 200 points x 10 fragments of 300 frames = 0.6 M samples; a perfect relabelled result.
    n_points, per = 200, 10
    point = np.repeat(np.arange(n_points), per)
    first = np.tile(np.arange(per) * 400, n_points)
    last = first + 299
    who = rng.integers(0, 28, point.size).astype(str)
    which = rng.choice(["H", "L", "R", "N"], point.size)
    status = np.full(point.size, "labeled")
    truth = Table(point, first, last, point.astype(str), who, which, status)
    result = Table(point, first, last, point.astype(str), np.char.add("P", who), which, status)
    s = score_labeling(truth, result)
    assert s["n_measured_samples"] == n_points * per * 300
    assert s["idf1"] == 1.0


def test_scores_do_not_depend_on_result_names_or_row_order(rng: np.random.Generator) -> None:
    # A noisy result: random participants on random rows; renaming the result's
    # participants and shuffling its rows must not change any score.
    n = 60
    point = np.arange(n) // 3
    first = (np.arange(n) % 3) * 20
    truth = Table(
        point,
        first,
        first + 15,
        point.astype(str),
        rng.choice(["A", "B", "C"], n),
        rng.choice(["H", "L", "R", "N"], n),
        np.where(rng.random(n) < 0.8, "labeled", "ghost"),
    )
    who = rng.choice(["p", "q", "r", "s"], n)
    status = np.where(rng.random(n) < 0.85, "labeled", "unassigned")
    which = rng.choice(["H", "L", "R", "N"], n)
    result = Table(point, first, first + 15, point.astype(str), who, which, status)
    order = rng.permutation(n)
    renamed = {"p": "s2", "q": "r2", "r": "q2", "s": "p2"}
    other = Table(
        point[order],
        first[order],
        first[order] + 15,
        point[order].astype(str),
        np.array([renamed[w] for w in who[order]]),
        which[order],
        status[order],
    )
    a, b = score_labeling(truth, result), score_labeling(truth, other)
    for key in ("right_participant_share", "right_name_share", "idf1", "marker_idf1"):
        assert a[key] == pytest.approx(b[key])
    assert a["identity_switches"] == b["identity_switches"]
    assert a["ghost_taken_share"] == b["ghost_taken_share"]
