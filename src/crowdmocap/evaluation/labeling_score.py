"""Score a labeling against the truth, per measured marker sample.

A markers table (``markers.csv``) holds one row per fragment: an input point and an
inclusive frame range. Both tables are expanded into *samples* keyed by
``(point, frame)``, so that a result that splits or merges fragments is scored
fairly. Participants are matched up to relabelling by maximum overlap (a one-to-one
assignment, :func:`scipy.optimize.linear_sum_assignment`); the same global matching
gives the identity metrics of Ristani et al. (2016): ``IDTP``, ``IDFP``, ``IDFN`` and
``IDF1 = 2 IDTP / (2 IDTP + IDFP + IDFN)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment

from crowdmocap.data import Trajectories
from crowdmocap.errors import InvalidDataError

__all__ = ["score_labeling"]

IntArray = NDArray[np.int64]

#: Marker names whose swap is forgiven by ``right_name_share`` (both right shoulder).
SWAPPABLE: tuple[str, str] = ("R", "N")


class MarkersLike(Protocol):
    """What :func:`score_labeling` reads of a markers table (``crowdmocap.io.MarkersTable``)."""

    @property
    def point(self) -> np.ndarray: ...

    @property
    def first_frame(self) -> np.ndarray: ...

    @property
    def last_frame(self) -> np.ndarray: ...

    @property
    def participant(self) -> np.ndarray: ...

    @property
    def marker(self) -> np.ndarray: ...

    @property
    def status(self) -> np.ndarray: ...


@dataclass(frozen=True)
class _Samples:
    """A markers table expanded into samples, sorted by key."""

    key: IntArray
    frame: IntArray
    labeled: NDArray[np.bool_]
    ghost: NDArray[np.bool_]
    participant: IntArray  # index into names, -1 when not labeled
    marker: IntArray  # index into the shared marker vocabulary, -1 when not labeled
    names: tuple[str, ...]


def _expand(table: MarkersLike, stride: int, markers: dict[str, int], what: str) -> _Samples:
    point = np.asarray(table.point, dtype=np.int64)
    first = np.asarray(table.first_frame, dtype=np.int64)
    last = np.asarray(table.last_frame, dtype=np.int64)
    status = np.asarray(table.status).astype(str)
    labeled_row = status == "labeled"
    participant = np.asarray(table.participant).astype(str)
    marker = np.asarray(table.marker).astype(str)
    lengths = last - first + 1
    if lengths.size and lengths.min() < 1:
        bad = int(np.flatnonzero(lengths < 1)[0])
        raise InvalidDataError(
            f"Expected last_frame >= first_frame in the {what} markers table, but row {bad} "
            f"has {first[bad]}..{last[bad]}.",
            hint="check the markers.csv file",
        )
    names, p_code = np.unique(participant[labeled_row], return_inverse=True)
    row_p = np.full(point.size, -1, dtype=np.int64)
    row_p[labeled_row] = p_code
    kinds, m_code = np.unique(marker, return_inverse=True)
    lookup = np.array([markers.get(str(k), -1) for k in kinds], dtype=np.int64)
    row_m = np.where(labeled_row, lookup[m_code] if kinds.size else -1, -1).astype(np.int64)
    offsets = np.concatenate(([0], np.cumsum(lengths)))
    row = np.repeat(np.arange(point.size, dtype=np.int64), lengths)
    frame = first[row] + np.arange(offsets[-1], dtype=np.int64) - offsets[row]
    key = point[row] * stride + frame
    order = np.argsort(key, kind="stable")
    key = key[order]
    if key.size > 1 and np.any(key[1:] == key[:-1]):
        dup = int(np.flatnonzero(key[1:] == key[:-1])[0])
        raise InvalidDataError(
            f"Expected the fragments of one point not to overlap in the {what} markers table, "
            f"but point {key[dup] // stride} holds frame {key[dup] % stride} twice.",
            hint="check the markers.csv file",
        )
    row = row[order]
    return _Samples(
        key=key,
        frame=frame[order],
        labeled=labeled_row[row],
        ghost=(status == "ghost")[row],
        participant=row_p[row],
        marker=row_m[row],
        names=tuple(str(n) for n in names),
    )


def _assign(truth_id: IntArray, result_id: IntArray, n_truth: int, n_result: int) -> IntArray:
    """Match result ids to truth ids by maximum overlap; return truth id per result id."""
    mapping = np.full(n_result, -1, dtype=np.int64)
    both = (truth_id >= 0) & (result_id >= 0)
    if n_truth == 0 or n_result == 0 or not both.any():
        return mapping
    overlap = np.bincount(
        truth_id[both] * n_result + result_id[both], minlength=n_truth * n_result
    ).reshape(n_truth, n_result)
    rows, cols = linear_sum_assignment(overlap, maximize=True)
    keep = overlap[rows, cols] > 0
    mapping[cols[keep]] = rows[keep]
    return mapping


def _identity_scores(
    truth_id: IntArray,
    result_id: IntArray,
    n_truth: int,
    n_result: int,
    n_result_labeled: int,
) -> dict[str, float | int]:
    """IDTP, IDFP, IDFN, IDF1 (and IDP, IDR) with the global one-to-one matching.

    ``truth_id``/``result_id`` are per truth-labeled sample (-1: no result id);
    ``n_result_labeled`` counts every sample the result labeled (also on ghosts).
    """
    mapping = _assign(truth_id, result_id, n_truth, n_result)
    has = result_id >= 0
    idtp = int(np.count_nonzero(has & (mapping[np.where(has, result_id, 0)] == truth_id)))
    idfn = int(truth_id.size - idtp)
    idfp = int(n_result_labeled - idtp)
    denominator = 2 * idtp + idfp + idfn
    return {
        "idtp": idtp,
        "idfp": idfp,
        "idfn": idfn,
        "idf1": 2 * idtp / denominator if denominator else float("nan"),
        "idp": idtp / (idtp + idfp) if idtp + idfp else float("nan"),
        "idr": idtp / (idtp + idfn) if idtp + idfn else float("nan"),
    }


def _switches(track: IntArray, frame: IntArray, assigned: IntArray) -> int:
    """Count changes of ``assigned`` between consecutive assigned samples of a track."""
    keep = assigned >= 0
    track, frame, assigned = track[keep], frame[keep], assigned[keep]
    order = np.lexsort((frame, track))
    track, assigned = track[order], assigned[order]
    same = track[1:] == track[:-1]
    return int(np.count_nonzero(same & (assigned[1:] != assigned[:-1])))


def _share(count: int | np.integer, total: int) -> float:
    return float(count) / total if total else float("nan")


def score_labeling(
    truth: MarkersLike,
    result: MarkersLike,
    *,
    truth_trajectories: Trajectories | None = None,
    result_trajectories: Trajectories | None = None,
) -> dict[str, Any]:
    """Score a labeling against the truth, per measured marker sample.

    Parameters
    ----------
    truth
        The true markers table (ghost fragments have status ``ghost``).
    result
        The markers table of the labeling to score, on the same input points.
    truth_trajectories, result_trajectories
        When both are given, position error statistics of the result, with the result
        participants renamed to their matched true participants; both must be in the
        same frame (see :func:`crowdmocap.evaluation.commands.run_labeling`).

    Returns
    -------
    dict
        JSON-ready scores. Shares are of the *measured marker samples* (samples the
        truth labels) unless named otherwise:

        ``right_participant_share``
            given to the result participant matched to their true participant;
        ``right_name_share``
            right participant and right marker name, an R/N swap forgiven;
        ``right_name_share_strict``
            right participant and exactly the right name;
        ``wrong_participant_share``
            labeled, but to another participant;
        ``unassigned_share``
            not labeled by the result (ghost, unassigned or absent from it);
        ``ghost_taken_share``
            share of the true *ghost* samples that the result labeled;
        ``identity_switches``
            per true participant-marker track, the number of changes of the result's
            (participant, marker) between consecutive labeled samples, summed;
        ``idf1``, ``idtp``, ``idfp``, ``idfn``, ``idp``, ``idr``
            identity scores with participants as identities;
        ``marker_idf1``...
            the same with participant-markers as identities;
        ``participant_match``
            result participant -> true participant;
        ``position_error``
            when trajectories are given.
    """
    vocabulary: dict[str, int] = {}
    for table in (truth, result):
        status = np.asarray(table.status).astype(str)
        for name in np.unique(np.asarray(table.marker).astype(str)[status == "labeled"]):
            vocabulary.setdefault(str(name), len(vocabulary))
    last = [np.asarray(t.last_frame, dtype=np.int64) for t in (truth, result)]
    stride = int(max((x.max() for x in last if x.size), default=0)) + 1
    t = _expand(truth, stride, vocabulary, "truth")
    r = _expand(result, stride, vocabulary, "result")

    # Join: for each truth sample, the result sample at the same (point, frame).
    res_labeled = np.zeros(t.key.size, dtype=bool)
    res_p = np.full(t.key.size, -1, dtype=np.int64)
    res_m = np.full(t.key.size, -1, dtype=np.int64)
    found = np.zeros(t.key.size, dtype=bool)
    if r.key.size:
        position = np.minimum(np.searchsorted(r.key, t.key), r.key.size - 1)
        found = r.key[position] == t.key
        res_labeled[found] = r.labeled[position[found]]
        res_p[found] = r.participant[position[found]]
        res_m[found] = r.marker[position[found]]

    measured = t.labeled
    n_measured = int(np.count_nonzero(measured))
    n_ghost = int(np.count_nonzero(t.ghost))
    tp, tm, frame = t.participant[measured], t.marker[measured], t.frame[measured]
    rp, rm = res_p[measured], res_m[measured]
    n_true, n_res = len(t.names), len(r.names)
    n_markers = max(len(vocabulary), 1)
    n_result_labeled = int(np.count_nonzero(r.labeled))

    mapping = _assign(tp, rp, n_true, n_res)
    mapped = np.where(rp >= 0, mapping[np.where(rp >= 0, rp, 0)], -1)
    right_p = (mapped == tp) & (rp >= 0)
    right_strict = right_p & (rm == tm)
    swap = [vocabulary[m] for m in SWAPPABLE if m in vocabulary]
    cls = np.arange(n_markers)
    if len(swap) == 2:
        cls[swap[1]] = swap[0]
    right_name = right_p & (np.where(rm >= 0, cls[np.where(rm >= 0, rm, 0)], -1) == cls[tm])

    participant_ids = _identity_scores(tp, rp, n_true, n_res, n_result_labeled)
    marker_truth = tp * n_markers + tm
    marker_result = np.where(rp >= 0, rp * n_markers + rm, -1)
    marker_ids = _identity_scores(
        marker_truth, marker_result, n_true * n_markers, n_res * n_markers, n_result_labeled
    )
    per_participant = {}
    for index, name in enumerate(t.names):
        mine = tp == index
        matched = np.flatnonzero(mapping == index)
        per_participant[name] = {
            "samples": int(np.count_nonzero(mine)),
            "right_participant_share": _share(np.count_nonzero(right_p & mine), int(mine.sum())),
            "matched_to": r.names[int(matched[0])] if matched.size else None,
        }
    scores: dict[str, Any] = {
        "n_measured_samples": n_measured,
        "n_ghost_samples": n_ghost,
        "n_result_labeled_samples": n_result_labeled,
        "n_result_samples_not_in_truth": int(r.key.size - np.count_nonzero(found)),
        "n_participants_truth": n_true,
        "n_participants_result": n_res,
        "right_participant_share": _share(np.count_nonzero(right_p), n_measured),
        "right_name_share": _share(np.count_nonzero(right_name), n_measured),
        "right_name_share_strict": _share(np.count_nonzero(right_strict), n_measured),
        "wrong_participant_share": _share(np.count_nonzero((rp >= 0) & ~right_p), n_measured),
        "unassigned_share": _share(np.count_nonzero(~res_labeled[measured]), n_measured),
        "ghost_taken_share": _share(np.count_nonzero(res_labeled[t.ghost]), n_ghost),
        "identity_switches": _switches(marker_truth, frame, marker_result),
        "participant_identity_switches": _switches(marker_truth, frame, rp),
        **participant_ids,
        **{f"marker_{k}": v for k, v in marker_ids.items()},
        "participant_match": {
            r.names[j]: t.names[int(mapping[j])] for j in range(n_res) if mapping[j] >= 0
        },
        "per_participant": per_participant,
    }
    if truth_trajectories is not None and result_trajectories is not None:
        renamed = {r.names[j]: t.names[int(mapping[j])] for j in range(n_res) if mapping[j] >= 0}
        scores["position_error"] = trajectory_error(
            truth_trajectories, result_trajectories, renamed
        )
    return scores


def reorder_trajectories(
    truth: Trajectories, estimate: Trajectories, renamed: dict[str, str]
) -> Trajectories:
    """Return ``estimate`` with the participants and frames of ``truth``.

    Parameters
    ----------
    truth
        Gives the participant order and the number of frames.
    estimate
        The trajectories to reorder.
    renamed
        Estimate participant id -> truth participant id; estimate participants left
        out are dropped, truth participants without one are NaN (``absent``).
    """
    from crowdmocap.data import SOURCE_ABSENT

    n = truth.n_frames
    positions = np.full((n, truth.n_participants, 3), np.nan)
    source = np.full((n, truth.n_participants), SOURCE_ABSENT, dtype=np.int8)
    n_markers = np.zeros((n, truth.n_participants), dtype=np.int8)
    where = {name: i for i, name in enumerate(truth.participants)}
    m = min(n, estimate.n_frames)
    for j, name in enumerate(estimate.participants):
        target = where.get(renamed.get(name, ""))
        if target is None:
            continue
        positions[:m, target] = estimate.positions[:m, j]
        source[:m, target] = estimate.source[:m, j]
        n_markers[:m, target] = estimate.n_markers[:m, j]
    return Trajectories(truth.frame_rate, truth.participants, positions, source, n_markers)


def trajectory_error(
    truth: Trajectories, estimate: Trajectories, renamed: dict[str, str]
) -> dict[str, Any]:
    """Horizontal position error of ``estimate`` (participants renamed) against ``truth``.

    The statistics are those of :func:`crowdmocap.evaluation.metrics.position_error`.
    """
    from crowdmocap.evaluation.metrics import position_error

    aligned = reorder_trajectories(truth, estimate, renamed)
    return dict(position_error(truth, aligned, horizontal=True))
