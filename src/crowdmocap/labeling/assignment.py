"""Participant tracks over the whole trial, and the assignment of every fragment to one.

Once groups are linked into one chain per participant, each participant gets a centre
along the lane on every frame (gaps bridged by following the crowd's velocity field from
both ends). Every fragment, short or long, is then given to the participant whose centre
it follows, or to no one: what moves with no participant is a ghost.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from crowdmocap.data import Capture
from crowdmocap.labeling._tables import (
    HEADING_HALF_WINDOW_S,
    FloatArray,
    IntArray,
    SampleTable,
    circular_difference,
    heading_from_travel,
)
from crowdmocap.labeling.options import LabelingOptions
from crowdmocap.labeling.tracks import FlowField, GroupTracks, flow_path

__all__ = [
    "FragmentAssignment",
    "ParticipantTracks",
    "assign_fragments",
    "build_participant_tracks",
]


@dataclass(frozen=True)
class ParticipantTracks:
    """Centre of each participant on every frame.

    Parameters
    ----------
    s
        ``(n_frames, n_participants)`` centre along the lane (unwrapped), NaN unknown.
    d
        ``(n_frames, n_participants)`` centre across the lane.
    measured
        ``(n_frames, n_participants)`` True where a group of the participant is seen.
    period
        Lane length.
    """

    s: FloatArray
    d: FloatArray
    measured: np.ndarray
    period: float

    @property
    def n_participants(self) -> int:
        """Number of participants."""
        return int(self.s.shape[1])


#: Farthest (m, along and across the lane) a group seen at the same time as the
#: participant's leading group may sit from it and still count in the centre.
OVERLAP_TOLERANCE_M = 0.3


def _joined_centre(
    blocks: list[tuple[int, int, FloatArray, FloatArray, IntArray]],
    n_frames: int,
    tolerance_m: float,
) -> tuple[FloatArray, FloatArray, np.ndarray]:
    """One centre from a participant's group tracks ``(start, stop, s, d, count)``.

    On each frame the group showing the most markers leads (frames a group only holds
    across a short loss count as half a marker); the groups within ``tolerance_m`` of it
    along and across the lane count by their markers, the others not at all: a
    neighbour's marker or a ghost linked into the chain for a moment does not drag the
    centre away from the body that the chain's main group shows. A frame seen by one
    group takes that group's centre as it is.

    Returns the centre ``s`` and ``d`` (NaN where no group is seen) and the frames seen.
    """
    lead = np.zeros(n_frames)
    lead_s = np.full(n_frames, np.nan)
    lead_d = np.full(n_frames, np.nan)
    n_seen = np.zeros(n_frames, dtype=np.int64)
    weights = [np.where(count > 0, count, 0.5) for *_, count in blocks]
    for (f0, f1, s, d, _), w in zip(blocks, weights, strict=True):
        better = w > lead[f0:f1]
        lead[f0:f1] = np.where(better, w, lead[f0:f1])
        lead_s[f0:f1] = np.where(better, s, lead_s[f0:f1])
        lead_d[f0:f1] = np.where(better, d, lead_d[f0:f1])
        n_seen[f0:f1] += 1
    seen = n_seen > 0
    if not np.any(n_seen > 1):
        return lead_s, lead_d, seen
    total = np.zeros(n_frames)
    total_d = np.zeros(n_frames)
    weight = np.zeros(n_frames)
    for (f0, f1, s, d, _), marker_weight in zip(blocks, weights, strict=True):
        near = (np.abs(s - lead_s[f0:f1]) <= tolerance_m) & (
            np.abs(d - lead_d[f0:f1]) <= tolerance_m
        )
        w = np.where(near, marker_weight, 0.0)
        total[f0:f1] += w * s
        total_d[f0:f1] += w * d
        weight[f0:f1] += w
    shared = n_seen > 1
    s_out = np.where(shared, total / np.maximum(weight, 1e-12), lead_s)
    d_out = np.where(shared, total_d / np.maximum(weight, 1e-12), lead_d)
    return s_out, d_out, seen


def build_participant_tracks(
    tracks: GroupTracks,
    members: list[IntArray],
    flow: FlowField,
    frame_rate: float,
    n_frames: int,
    *,
    extrapolate_s: float | None = None,
    overlap_tolerance_m: float = OVERLAP_TOLERANCE_M,
) -> ParticipantTracks:
    """Join the tracks of each participant (``members[p]``) into one centre track.

    Where several of a participant's groups are seen at once (parallel groups of one
    body, or a stray group linked into the chain for a moment) see
    :func:`_joined_centre`. Gaps are bridged along the crowd's flow from both ends;
    before the first and after the last measured frame the centre follows the flow for
    ``extrapolate_s`` seconds (None: to the ends of the trial).
    """
    period = tracks.period
    n_p = len(members)
    s_out = np.full((n_frames, n_p), np.nan)
    d_out = np.full((n_frames, n_p), np.nan)
    measured = np.zeros((n_frames, n_p), dtype=bool)
    for p, groups in enumerate(members):
        groups = groups[np.argsort(tracks.start[groups], kind="stable")]
        blocks = []
        last_frame = -1
        last_s = 0.0
        for g in groups.tolist():
            f0, f1 = int(tracks.start[g]), int(tracks.stop[g])
            s = tracks.s[tracks.block(g)].copy()
            if last_frame >= 0:
                pred = last_s
                if f0 > last_frame:
                    pred = flow.advect_one(last_s, last_frame / frame_rate, f0 / frame_rate)
                s += np.round((pred - s[0]) / period) * period
            blocks.append((f0, f1, s, tracks.d[tracks.block(g)], tracks.count[tracks.block(g)]))
            if f1 - 1 >= last_frame:
                last_frame, last_s = f1 - 1, float(s[-1])
        s_p, d_p, seen = _joined_centre(blocks, n_frames, overlap_tolerance_m)
        if not seen.any():
            continue
        frames = np.flatnonzero(seen)
        # Bridge gaps from both ends along the flow, blended linearly.
        jumps = np.flatnonzero(np.diff(frames) > 1)
        for j in jumps.tolist():
            a, b = int(frames[j]), int(frames[j + 1])
            gap = np.arange(a + 1, b)
            fwd = flow_path(flow, float(s_p[a]), a / frame_rate, gap, frame_rate)
            bwd = flow_path(flow, float(s_p[b]), b / frame_rate, gap, frame_rate)
            w = (gap - a) / (b - a)
            s_p[gap] = (1 - w) * fwd + w * bwd
            d_p[gap] = (1 - w) * d_p[a] + w * d_p[b]
        reach = n_frames if extrapolate_s is None else round(extrapolate_s * frame_rate)
        first, last = int(frames[0]), int(frames[-1])
        before = np.arange(max(0, first - reach), first)
        s_p[before] = flow_path(flow, float(s_p[first]), first / frame_rate, before, frame_rate)
        d_p[before] = d_p[first]
        after = np.arange(last + 1, min(n_frames, last + 1 + reach))
        s_p[after] = flow_path(flow, float(s_p[last]), last / frame_rate, after, frame_rate)
        d_p[after] = d_p[last]
        s_out[:, p] = s_p
        d_out[:, p] = d_p
        measured[:, p] = seen
    return ParticipantTracks(s_out, d_out, measured, period)


@dataclass(frozen=True)
class FragmentAssignment:
    """Best participant of every fragment.

    Parameters
    ----------
    participant
        ``(n_fragments,)`` best participant, -1 when none is close enough.
    mean_cost, max_cost
        Mean and largest distance to that participant's centre (metres).
    runner_up
        Participant of the best alternative (-1 when none).
    runner_up_cost
        Its mean distance (inf when none).
    """

    participant: IntArray
    mean_cost: FloatArray
    max_cost: FloatArray
    runner_up: IntArray
    runner_up_cost: FloatArray


def sample_costs(
    table: SampleTable,
    rows: IntArray,
    participants: IntArray,
    ptracks: ParticipantTracks,
    lateral_tolerance: float,
    heading: FloatArray | None = None,
) -> FloatArray:
    """Distance of samples ``rows`` to the centres of ``participants`` (same shape).

    Along the lane plus what exceeds ``lateral_tolerance`` across it; with ``heading``
    (``(n_frames, n_participants)``, see :func:`track_heading`) the smaller of that and
    the same measured along and across the participant's walking direction.
    """
    frame = table.frame[rows]
    s_c = ptracks.s[frame, participants]
    d_c = ptracks.d[frame, participants]
    along = circular_difference(table.s_wrapped[rows], s_c, ptracks.period)
    across = table.d[rows] - d_c
    cost = np.abs(along) + np.maximum(np.abs(across) - lateral_tolerance, 0.0)
    if heading is not None:
        angle = heading[frame, participants]
        cos, sin = np.cos(angle), np.sin(angle)
        walk = np.abs(along * cos + across * sin) + np.maximum(
            np.abs(across * cos - along * sin) - lateral_tolerance, 0.0
        )
        cost = np.minimum(cost, walk)
    return np.where(np.isfinite(cost), cost, 10.0)


def track_heading(ptracks: ParticipantTracks, frame_rate: float) -> FloatArray:
    """Angle (rad) of every participant's walking direction from the lane's direction.

    ``(n_frames, n_participants)``, from the centre track as
    :func:`~crowdmocap.labeling._tables.walking_heading` does from a marker's samples;
    0 where the participant is not seen, the track is unknown or standing.
    """
    half = max(1, round(HEADING_HALF_WINDOW_S * frame_rate))
    s, d = ptracks.s, ptracks.d
    ds = np.full_like(s, np.nan)
    dd = np.full_like(d, np.nan)
    if s.shape[0] > 2 * half:
        ds[half:-half] = s[2 * half :] - s[: -2 * half]
        dd[half:-half] = d[2 * half :] - d[: -2 * half]
    # Only where the walker is seen: across a gap the track is a guess, and a ghost
    # there must not pass for a turned shoulder.
    return heading_from_travel(ds, dd, np.asarray(ptracks.measured, dtype=bool))


def _signed(
    table: SampleTable,
    rows: IntArray,
    participants: IntArray,
    ptracks: ParticipantTracks,
    heading: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """Signed offsets of samples ``rows`` from the participants' centres.

    Along the lane and along the participants' walking direction (``heading``).
    """
    frame = table.frame[rows]
    along = circular_difference(
        table.s_wrapped[rows], ptracks.s[frame, participants], ptracks.period
    )
    across = table.d[rows] - ptracks.d[frame, participants]
    angle = heading[frame, participants]
    walk = along * np.cos(angle) + across * np.sin(angle)
    return np.where(np.isfinite(along), along, 10.0), np.where(np.isfinite(walk), walk, 10.0)


def rigid_with_companions(
    capture: Capture,
    group: IntArray,
    frags: IntArray,
    max_range_m: float,
    min_travel_m: float,
    standing_travel_m: float = 0.0,
) -> np.ndarray:
    """True for each of ``frags`` that moves as one rigid body with its companions.

    The companions of a fragment are the other fragments of its group seen with it;
    over the frames both are seen, the 3-D distance to every one of them must vary by
    less than ``max_range_m``, and one of them at least must travel ``min_travel_m`` or
    more meanwhile (else the distance says nothing). Two companions at least: a walker
    passing a still point beside it keeps its distance to that point nearly constant
    for a while (moving at right angles to it), but not to two of its markers.

    Also True when it has two companions or more and none of them travels
    ``standing_travel_m`` (when positive): the body stands with the fragment. (With one
    companion a ghost beside a standing walker's shoulder looks the same.)
    """
    out = np.zeros(frags.size, dtype=bool)
    if frags.size == 0:
        return out
    offset, start, stop = capture.fragment_offset, capture.fragment_start, capture.fragment_stop
    order = np.argsort(group, kind="stable")
    bounds = np.searchsorted(group[order], np.arange(int(group.max()) + 2))
    for i, f in enumerate(frags.tolist()):
        g = int(group[f])
        if g < 0:
            continue
        others = order[bounds[g] : bounds[g + 1]]
        others = others[(others != f) & (start[others] < stop[f]) & (stop[others] > start[f])]
        spread = np.inf if others.size < 2 else 0.0
        travel = 0.0
        for o in others.tolist():
            lo, hi = max(int(start[o]), int(start[f])), min(int(stop[o]), int(stop[f]))
            x = capture.samples[offset[o] + lo - start[o] : offset[o] + hi - start[o]]
            y = capture.samples[offset[f] + lo - start[f] : offset[f] + hi - start[f]]
            dist = np.linalg.norm(x - y, axis=1)
            spread = max(spread, float(dist.max() - dist.min()))
            travel = max(travel, float(np.linalg.norm(x[-1] - x[0])))
        rigid = spread < max_range_m and travel >= min_travel_m
        out[i] = rigid or bool(others.size >= 2 and travel < standing_travel_m)
    return out


#: :func:`assign_fragments`: a fragment that moves along the lane by more than this
#: times its participant's travel does not stay put while the participant moves on.
STANDING_OWN_RATIO = 1.2


def assign_fragments(
    capture: Capture,
    table: SampleTable,
    ptracks: ParticipantTracks,
    options: LabelingOptions,
    *,
    owner: IntArray | None = None,
    group: IntArray | None = None,
    n_candidates: int = 3,
    chunk_samples: int = 1 << 16,
) -> FragmentAssignment:
    """Give every fragment to the participant whose centre it follows best.

    A fragment is kept by a participant when its mean distance to the centre is below
    ``assign_mean_distance_m``, its largest below ``assign_max_distance_m`` and its
    drift within the limits of :class:`~crowdmocap.labeling.options.LabelingOptions`.

    ``owner`` (``(n_fragments,)``, -1 for none) names, for a fragment that no
    participant keeps so, the participant whose chain grouped it with other markers
    seen at the same time: that participant keeps it within the owner's distance
    limits (``assign_owner_mean_distance_m``, ``assign_owner_max_distance_m``) whatever
    its drift, unless it stays still while they move on (see
    ``assign_still_m``) and, with ``group`` (each fragment's group), is not rigid with
    the markers of its group seen with it (``assign_rigid_range_m``, see
    :func:`rigid_with_companions`) or they stand with it (``assign_standing_travel_m``).
    A body turned from the lane, or creeping in a jam, moves its shoulders along the
    lane against its centre, and a shoulder it turns about barely moves at all while
    the centre does; a ghost the walker passes does not keep its distance to the
    walker's markers.
    """
    n_frag = capture.n_fragments
    n_p = ptracks.n_participants
    empty = FragmentAssignment(
        np.full(n_frag, -1, np.int64),
        np.full(n_frag, np.inf),
        np.full(n_frag, np.inf),
        np.full(n_frag, -1, np.int64),
        np.full(n_frag, np.inf),
    )
    if n_frag == 0 or n_p == 0:
        return empty
    offset = capture.fragment_offset
    middle = (offset[:-1] + offset[1:] - 1) // 2
    frame = table.frame[middle]
    k = min(n_candidates, n_p)
    cand = np.empty((n_frag, k), dtype=np.int64)
    step = max(1, chunk_samples // max(n_p, 1))
    for c0 in range(0, n_frag, step):  # rows are sorted on their own: chunks are exact
        mid = middle[c0 : c0 + step]
        ref = np.abs(
            circular_difference(
                table.s_wrapped[mid][:, None], ptracks.s[frame[c0 : c0 + step]], ptracks.period
            )
        )
        ref = np.where(np.isfinite(ref), ref, np.inf)
        cand[c0 : c0 + step] = np.argsort(ref, axis=1)[:, :k]
    if owner is not None:  # one more column: the owner (or a placeholder)
        cand = np.column_stack((cand, np.maximum(owner, 0)))
    n_col = cand.shape[1]
    heading = track_heading(ptracks, capture.frame_rate)
    means = np.empty((n_frag, n_col))
    maxes = np.empty((n_frag, n_col))
    drift = np.empty((n_frag, n_col))
    seen = np.empty((n_frag, n_col), dtype=bool)
    # Fragments in chunks of about ``chunk_samples`` samples: the per-sample
    # temporaries stay small whatever the trial's length.
    bounds = np.searchsorted(offset, np.arange(0, int(offset[-1]), chunk_samples), side="right")
    bounds = np.unique(np.concatenate((np.maximum(bounds - 1, 0), [n_frag])))
    for f0, f1 in zip(bounds[:-1].tolist(), bounds[1:].tolist(), strict=True):
        r0, r1 = int(offset[f0]), int(offset[f1])
        rows = np.arange(r0, r1)
        local = offset[f0:f1] - r0
        repeat = np.diff(offset[f0 : f1 + 1])
        for j in range(n_col):
            who = np.repeat(cand[f0:f1, j], repeat)
            cost = sample_costs(
                table, rows, who, ptracks, options.assign_lateral_tolerance_m, heading
            )
            means[f0:f1, j] = np.add.reduceat(cost, local) / repeat
            maxes[f0:f1, j] = np.maximum.reduceat(cost, local)
            seen[f0:f1, j] = np.logical_or.reduceat(
                ptracks.measured[table.frame[rows], who], local
            )
    still = np.zeros(n_frag, dtype=bool)
    # How far each fragment itself moves along the lane, first sample to last.
    own_along = np.abs(
        circular_difference(
            table.s_wrapped[offset[1:] - 1], table.s_wrapped[offset[:-1]], ptracks.period
        )
    )
    for j in range(n_col):
        # Along the lane or along the walking direction, whichever moved less (a body
        # turning with its walk moves its shoulders along the lane).
        lane_end, walk_end = _signed(table, offset[1:] - 1, cand[:, j], ptracks, heading)
        lane_start, walk_start = _signed(table, offset[:-1], cand[:, j], ptracks, heading)
        lane_shift = np.abs(lane_end - lane_start)
        shift = np.minimum(lane_shift, np.abs(walk_end - walk_start))
        # A marker that stays put while the participant moves on (a ghost standing
        # where a slow walker passes) drifts about as far as the walker moves.
        travel = circular_difference(
            ptracks.s[table.frame[offset[1:] - 1], cand[:, j]],
            ptracks.s[table.frame[offset[:-1]], cand[:, j]],
            ptracks.period,
        )
        travel = np.where(np.isfinite(travel), travel, 0.0)
        moved = np.abs(travel)
        # (Along the lane: standing still is no matter of where a body faces.)
        stays = (lane_shift >= options.assign_min_relative_drift_m) & (
            lane_shift > options.assign_max_drift_ratio * moved
        )
        # Where the participant is seen on none of the fragment's frames, a point that
        # gets ahead of the centre guessed along the flow is no point left behind: the
        # walker went faster than the guess.
        stays &= seen[:, j] | ((lane_end - lane_start) * travel <= 0)
        # A point that itself moves further than the walker creeps is no point
        # standing: the shoulder of a torso turning in a jam swings along the lane.
        stays &= own_along < STANDING_OWN_RATIO * moved
        # Where the participant is not seen at all meanwhile, its centre is a guess
        # along the crowd's flow: how a fragment moves against it says nothing.
        drift[:, j] = np.where(stays, np.inf, np.where(seen[:, j], shift, 0.0))
        if owner is not None and j == k:  # the owner's column
            own = np.hypot(
                circular_difference(
                    table.s_wrapped[offset[1:] - 1], table.s_wrapped[offset[:-1]], ptracks.period
                ),
                table.d[offset[1:] - 1] - table.d[offset[:-1]],
            )
            # Over a short travel of the centre, a marker of a creeping body and a
            # still point are told apart by the point's own stillness alone.
            still_limit = np.where(
                moved >= options.assign_still_min_travel_m,
                np.maximum(options.assign_still_m, options.assign_still_ratio * moved),
                options.assign_still_static_m,
            )
            still = stays & (own < still_limit)
            if group is not None:
                check = np.flatnonzero(still & (owner >= 0))
                with_body = rigid_with_companions(  # rigid, or standing with it
                    capture,
                    group,
                    check,
                    options.assign_rigid_range_m,
                    options.assign_rigid_min_travel_m,
                    options.assign_standing_travel_m,
                )
                still[check[with_body]] = False
    # A long fragment's offset from the centre changes with the markers seen beside it
    # (the centre is theirs): its allowed drift grows with its duration.
    drift_limit = (
        options.assign_max_drift_m
        + options.assign_drift_growth_m_per_s * capture.fragment_length / capture.frame_rate
    )
    near = (means < options.assign_mean_distance_m) & (maxes < options.assign_max_distance_m)
    ok = near[:, :k] & (drift[:, :k] < drift_limit[:, None])
    score = np.where(ok, means[:, :k], np.inf)
    order = np.argsort(score, axis=1)
    idx = np.arange(n_frag)
    best = order[:, 0]
    participant = np.where(np.isfinite(score[idx, best]), cand[idx, best], -1)
    mean_cost, max_cost = means[idx, best], maxes[idx, best]
    if owner is not None:
        near_owner = (means[:, k] < options.assign_owner_mean_distance_m) & (
            maxes[:, k] < options.assign_owner_max_distance_m
        )
        kept = (participant < 0) & (owner >= 0) & near_owner & ~still
        participant = np.where(kept, owner, participant)
        mean_cost = np.where(kept, means[:, k], mean_cost)
        max_cost = np.where(kept, maxes[:, k], max_cost)
    if k > 1:
        second = order[:, 1]
        runner = cand[idx, second]
        runner_cost = means[idx, second]
    else:
        runner = np.full(n_frag, -1, np.int64)
        runner_cost = np.full(n_frag, np.inf)
    return FragmentAssignment(
        participant=participant.astype(np.int64),
        mean_cost=mean_cost,
        max_cost=max_cost,
        runner_up=runner.astype(np.int64),
        runner_up_cost=runner_cost,
    )


#: :func:`absorb_leftovers`: a leftover body goes to the one participant seen on at most
#: this share of its frames (the others more), see ``_sole_free``.
SOLE_MAX_OVERLAP = 0.3


def _sole_free(
    overlap: FloatArray,
    cost: FloatArray,
    together: FloatArray,
    groups: IntArray,
    tracks: GroupTracks,
    bodies: NDArray[np.bool_] | None,
    near_m: float,
    min_frames: int,
    max_cost_m: float,
) -> int:
    """The one participant a leftover body must be, or -1 (see :func:`absorb_leftovers`).

    ``overlap``: share of the leftover's frames each participant is seen on; ``cost``:
    mean distance along the lane of its centre from theirs; ``together``: the same
    over the frames both are seen (within ``near_m``: the same body). A leftover that
    shows a body for ``min_frames`` frames or more while every participant but one is
    seen, none beside it, is that one, however far its guessed centre has drifted (up
    to ``max_cost_m``): nobody else is free, and a ghost shows no body.
    """
    if bodies is None or not bodies[groups].any():
        return -1
    if int((tracks.stop[groups] - tracks.start[groups]).sum()) < min_frames:
        return -1
    free = overlap <= SOLE_MAX_OVERLAP
    if free.sum() != 1:
        return -1
    p = int(np.flatnonzero(free)[0])
    # Beside one of the others seen meanwhile, it is a part of that body.
    beside = ~free & (overlap > 0) & (together < near_m)
    if beside.any() or not cost[p] < max_cost_m:
        return -1
    return p


def absorb_leftovers(
    tracks: GroupTracks,
    members: list[IntArray],
    leftovers: list[IntArray],
    flow: FlowField,
    frame_rate: float,
    n_frames: int,
    *,
    max_cost_m: float = 0.4,
    max_overlap: float = 0.1,
    bodies: NDArray[np.bool_] | None = None,
    sole_min_s: float = 2.0,
    sole_max_cost_m: float = 2.0,
) -> tuple[list[IntArray], list[tuple[int, int, float, float, IntArray]]]:
    """Give chains left over (more chains than participants) to a participant.

    A leftover chain goes to the participant who is not seen while it is and whose
    centre, bridged or extrapolated along the crowd's flow, it follows best. A chain
    that no participant takes whole is tried group by group: a walker's first seconds
    linked to a ghost that lingers after the walker's own chain begins overlap that
    chain, while the walker's groups alone do not (an independent real oval: 1,880
    samples of one walker lost so).

    With ``bodies`` (the participants' number given), a leftover group that no one
    takes so and that shows a body for ``sole_min_s`` or more goes to the one
    participant seen on at most :data:`SOLE_MAX_OVERLAP` of its frames when every
    other participant is seen on more and none of them beside it, if its centre
    guessed along the flow is within ``sole_max_cost_m``: nobody else is free to be
    it. (A chain is never placed so whole: a walker's first seconds linked to a
    lingering ghost would go with the ghost.) A walker hidden while standing
    in a jam and seen again walking drifts from the guess by a metre in a few
    seconds (a walk-facing replay of the real oval: 12 s of one walker, 1.4 % of the
    samples, left to nobody).

    Parameters
    ----------
    tracks, members, leftovers, flow, frame_rate, n_frames
        The group tracks, each participant's groups, the leftover chains' groups,
        the crowd's flow, frames per second, frames of the trial.
    max_cost_m
        Largest mean distance along the lane (m) from a participant's centre.
    max_overlap
        Largest share of a leftover's frames its participant may be seen on.
    bodies
        ``(n_groups,)`` groups showing several markers at once, or None.
    sole_min_s, sole_max_cost_m
        See above (s, m).

    Returns
    -------
    members, merges
        Updated track lists, and ``(leftover index, participant, cost, runner_up,
        groups)`` of each chain or group absorbed (``runner_up`` inf for a sole
        free participant's).
    """
    members = list(members)
    ptracks = build_participant_tracks(tracks, members, flow, frame_rate, n_frames)
    period = tracks.period
    merges: list[tuple[int, int, float, float, IntArray]] = []
    # A participant's centre is rebuilt only when a later chain could go to them: one
    # seen while that chain is (``measured``, kept up to date exactly) cannot, so the
    # rebuild waits (the result is the same as rebuilding after every merge).
    stale: set[int] = set()
    queue = deque(enumerate(leftovers))
    while queue:
        k, groups = queue.popleft()
        frames_list = []
        s_list = []
        for g in groups.tolist():
            frames_list.append(np.arange(tracks.start[g], tracks.stop[g]))
            s_list.append(tracks.s[tracks.block(g)])
        if not frames_list:
            continue
        frames = np.concatenate(frames_list)
        s_c = np.mod(np.concatenate(s_list), period)
        sub = slice(None, None, max(1, frames.size // 200))
        frames, s_c = frames[sub], s_c[sub]
        overlap = ptracks.measured[frames].mean(axis=0)
        for p in sorted(stale):
            if overlap[p] <= max_overlap:
                one = build_participant_tracks(tracks, [members[p]], flow, frame_rate, n_frames)
                ptracks.s[:, p] = one.s[:, 0]
                ptracks.d[:, p] = one.d[:, 0]
                stale.discard(p)
        diff = np.abs(circular_difference(s_c[:, None], ptracks.s[frames], period))
        finite = np.isfinite(diff)
        count = finite.sum(axis=0)
        cost = np.where(finite, diff, 0.0).sum(axis=0) / np.maximum(count, 1)
        reach = np.where(count > 0, cost, np.inf)
        seen_both = finite & ptracks.measured[frames]
        together = np.where(seen_both, diff, 0.0).sum(axis=0) / np.maximum(
            seen_both.sum(axis=0), 1
        )
        cost = np.where((overlap <= max_overlap) & np.isfinite(reach), reach, np.inf)
        order = np.argsort(cost)
        best = int(order[0])
        runner = float(cost[order[1]]) if cost.size > 1 else np.inf
        if not cost[best] < max_cost_m or not cost[best] < 0.6 * runner:
            if groups.size > 1:  # its groups, one by one
                queue.extend((k, groups[i : i + 1]) for i in range(groups.size))
                continue
            # One group no one takes by distance: whom the number leaves free.
            best = _sole_free(
                overlap, reach, together, groups, tracks, bodies, max_cost_m,
                round(sole_min_s * frame_rate), sole_max_cost_m,
            )  # fmt: skip
            if best < 0:
                continue
            runner = np.inf
        members[best] = np.concatenate((members[best], groups))
        for g in groups.tolist():
            ptracks.measured[int(tracks.start[g]) : int(tracks.stop[g]), best] = True
        stale.add(best)
        merges.append((k, best, float(cost[best]), runner, groups))
    return members, merges
