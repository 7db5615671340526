"""Automatic labeling of a raw capture: the stages composed (paper section 3.2)."""

from __future__ import annotations

import warnings
from dataclasses import replace

import numpy as np

from crowdmocap.data import (
    DEFAULT_MARKERS,
    STATUS_GHOST,
    STATUS_LABELED,
    STATUS_UNASSIGNED,
    Capture,
    Decision,
    Labeling,
)
from crowdmocap.errors import ConfigError, InvalidDataError
from crowdmocap.geometry.lane import Lane
from crowdmocap.labeling._tables import IntArray, SampleTable, circular_difference
from crowdmocap.labeling.assignment import (
    absorb_leftovers,
    assign_fragments,
    build_participant_tracks,
)
from crowdmocap.labeling.continuity import claim_continuations
from crowdmocap.labeling.extensions import track_extensions
from crowdmocap.labeling.ghosts import (
    implausible_fragments,
    short_fragments,
    static_fragments,
    static_reflections,
    still_in_moving_crowd,
)
from crowdmocap.labeling.grouping import find_fragment_pairs, group_fragments
from crowdmocap.labeling.head_fit import misplaced_heads
from crowdmocap.labeling.lane_order import claim_between_neighbours, walked_band
from crowdmocap.labeling.linking import (
    continuity_links,
    estimate_participant_count,
    link_across_common_gaps,
    link_groups,
)
from crowdmocap.labeling.naming import name_markers, split_jumps
from crowdmocap.labeling.options import LabelingOptions
from crowdmocap.labeling.overrides import Overrides
from crowdmocap.labeling.parallel_groups import join_parallel_groups
from crowdmocap.labeling.stature import group_statures
from crowdmocap.labeling.tracks import GroupTracks, build_flow_field, build_group_tracks

__all__ = ["label_capture", "participant_ids"]

#: Shortest track (s) that may extend a kept track (see ``labeling.extensions``).
SPARE_MIN_DURATION_S = 0.1


def participant_ids(n: int) -> tuple[str, ...]:
    """``P01``, ``P02``... (``P001``... from 100 participants)."""
    width = 3 if n >= 100 else 2
    return tuple(f"P{k + 1:0{width}d}" for k in range(n))


def _longest(fragments: IntArray, lengths: IntArray) -> int:
    return int(fragments[np.argmax(lengths[fragments])]) if fragments.size else -1


def _chain_has_body(
    chain: IntArray, keep: IntArray, is_multi: np.ndarray, n_chains: int
) -> np.ndarray:
    """True for chains with a group showing several markers at once (a body)."""
    body = np.zeros(max(n_chains, 1), dtype=bool)
    member = keep[(chain[keep] >= 0) & is_multi[keep]]
    body[chain[member]] = True
    return body[:n_chains]


def _chain_life(
    tracks: GroupTracks, chain: IntArray, keep: IntArray, n_chains: int
) -> tuple[IntArray, IntArray]:
    """First and last (exclusive) frame of every chain."""
    first = np.full(n_chains, np.iinfo(np.int64).max, dtype=np.int64)
    last = np.full(n_chains, -1, dtype=np.int64)
    member = keep[chain[keep] >= 0]
    np.minimum.at(first, chain[member], tracks.start[member])
    np.maximum.at(last, chain[member], tracks.stop[member])
    return first, last


def label_capture(
    capture: Capture,
    lane: Lane,
    *,
    markers: tuple[str, ...] = DEFAULT_MARKERS,
    n_participants: int | None = None,
    options: LabelingOptions | None = None,
    overrides: Overrides | None = None,
) -> Labeling:
    """Label a raw capture: ghosts, groups, links, participants and marker names.

    Parameters
    ----------
    capture
        Raw capture in the lane frame (metres, z up, floor at z = 0, origin at the
        lane centre).
    lane
        The lane the participants walk along.
    markers
        Marker names in role order H (head), L (left), R (right, outer), N (right,
        inner).
    n_participants
        Exact number of participants, or None to estimate it (reported in ``info``).
    options
        Labeling options (default :class:`LabelingOptions`).
    overrides
        User decisions to enforce (see :mod:`crowdmocap.labeling.overrides`).

    Returns
    -------
    Labeling
        One decision per fragment of the (possibly split) capture, the decisions worth a
        review, and facts in ``info`` (participant count and how it was found...).
    """
    options = options or LabelingOptions()
    overrides = overrides or Overrides()
    if len(markers) != 4 or len(set(markers)) != 4:
        raise InvalidDataError(
            f"Expected four distinct marker names (H, L, R, N roles), but got {markers}."
        )
    if n_participants is not None and n_participants < 1:
        raise InvalidDataError(f"Expected n_participants >= 1, but got {n_participants}.")
    cap, parent = split_jumps(capture, options)
    rate = cap.frame_rate
    table = SampleTable.build(cap, lane)
    n_frag = cap.n_fragments
    lengths = cap.fragment_length

    # Overrides, resolved on the split capture.
    drop = np.zeros(n_frag, dtype=bool)
    for ref in overrides.drop:
        drop[ref.resolve(cap, "[[drop]]")] = True
    forced = [(a.resolve(cap, "[[link]]"), b.resolve(cap, "[[link]]")) for a, b in overrides.link]
    forbid = [
        (a.resolve(cap, "[[forbid]]"), b.resolve(cap, "[[forbid]]")) for a, b in overrides.forbid
    ]
    forbidden_frag = frozenset((min(a, b), max(a, b)) for a, b in forbid)

    # Ghosts that no participant could carry.
    if options.ghost_rule == "duration":
        ghost_pre = short_fragments(cap, options.ghost_min_duration_s)
    else:
        ghost_pre = implausible_fragments(cap, table, options)
    eligible = ~ghost_pre & ~drop

    # Grouping and group tracks.
    pairs = find_fragment_pairs(cap, table, eligible=eligible, options=options)
    if options.ghost_rule == "comotion":
        # Long static markers in a crowd that moves on are reflections.
        still = static_fragments(cap, options)
        moving_rows = np.flatnonzero((eligible & ~still)[table.fragment])
        pre_flow = build_flow_field(table, moving_rows, rate, cap.n_frames)
        del moving_rows  # one index per sample: free it before the next stages
        lone_static = still_in_moving_crowd(cap, table, still & eligible, pre_flow, options)
        eligible &= ~lone_static
    else:
        lone_static = np.zeros(n_frag, dtype=bool)
    grouping = group_fragments(
        cap, table, eligible=eligible, options=options, forbidden=forbidden_frag, pairs=pairs
    )
    tracks = build_group_tracks(cap, table, grouping.group, grouping.n_groups)
    # Two parts of one turned body seen side by side become one group.
    group, n_groups, parallel = join_parallel_groups(
        table, grouping.group, tracks, pairs, options, rate, forbidden=forbidden_frag
    )
    if parallel:
        tracks = build_group_tracks(cap, table, group, n_groups)
    multi = np.flatnonzero(
        np.maximum.reduceat(tracks.count, tracks.offset[:-1]) >= 2
        if tracks.n_groups
        else np.zeros(0, bool)
    )
    is_multi = np.zeros(tracks.n_groups, dtype=bool)
    is_multi[multi] = True
    # Room to overtake: the order along the lane says nothing (neither link penalties
    # nor claims by the order).
    band = walked_band(tracks, is_multi)
    single_file = band <= options.single_file_max_band_m
    if not single_file:
        options = replace(options, link_order_penalty_m=0.0, order_claims=False)
    flow_rows = np.flatnonzero(
        (group[table.fragment] >= 0) & is_multi[np.maximum(group[table.fragment], 0)]
    )
    flow = build_flow_field(table, flow_rows, rate, cap.n_frames)
    del flow_rows
    static = (
        static_reflections(tracks, flow, rate, options)
        if options.ghost_rule == "comotion"
        else np.zeros(tracks.n_groups, bool)
    )
    duration = (tracks.stop - tracks.start) / rate
    # Tracks: groups long enough, and either several markers at once or long-lived.
    keep = np.flatnonzero(
        (duration >= options.track_min_duration_s)
        & ~static
        & (is_multi | (duration >= options.static_min_duration_s / 2))
    )

    # Forced/forbidden fragment pairs become track pairs where both are tracked.
    def track_pairs(pairs: list[tuple[int, int]]) -> tuple[tuple[int, int], ...]:
        out = []
        for a, b in pairs:
            ga, gb = int(group[a]), int(group[b])
            if ga >= 0 and gb >= 0 and ga != gb:
                out.append((ga, gb))
        return tuple(out)

    # Linking: one global assignment (optionally re-run with wider gates, see options).
    continuity = continuity_links(cap, group, tracks, keep, options)
    # Statures: two walkers hidden side by side are told apart by their heads' heights.
    head_z, level = group_statures(cap, table, group, n_groups)
    # Short pieces (too short to link, no ghosts) say where a walker still was.
    spare = np.setdiff1d(np.flatnonzero(~static & (duration >= SPARE_MIN_DURATION_S)), keep)
    extensions = track_extensions(tracks, keep, spare, rate)
    linking = link_groups(
        tracks,
        keep,
        flow,
        rate,
        options,
        forbidden=track_pairs(forbid),
        continuity=continuity,
        extensions=extensions,
        head_z=head_z,
        level=level,
    )
    # Nobody seen for a while: the chains on both sides are linked in single-file order.
    linking, bridged = link_across_common_gaps(tracks, keep, linking, rate, multi=is_multi)
    count_info: dict[str, object]
    if n_participants is None:
        every_chain = [np.flatnonzero(linking.chain == c) for c in range(linking.n_chains)]
        alive = build_participant_tracks(
            tracks, every_chain, flow, rate, cap.n_frames, extrapolate_s=0.0
        )
        n_est, count_info = estimate_participant_count(alive.s, lane.length)
        del alive, every_chain
        target = max(n_est, 1)
        count_info = {"estimated": True, "n_participants": n_est, **count_info}
    else:
        target = n_participants
        count_info = {"estimated": False, "n_participants": target, "method": "given"}
    for scale in options.link_relax_scales:
        if linking.n_chains <= target:
            break
        linking = link_groups(
            tracks,
            keep,
            flow,
            rate,
            options,
            no_link_cost=options.link_no_link_cost_m * scale,
            gate_scale=scale,
            forbidden=track_pairs(forbid),
            continuity=continuity,
            extensions=extensions,
            head_z=head_z,
            level=level,
        )
        linking, bridged = link_across_common_gaps(tracks, keep, linking, rate, multi=is_multi)
    chain = linking.chain
    # The participants: the chains holding the most samples, each one a walker (not a
    # ghost-like chain) that coexists in time with every participant already taken
    # (otherwise it may be the continuation of one: it is left over, absorbed below).
    chain_samples = np.bincount(
        chain[keep], weights=tracks.n_samples[keep], minlength=max(linking.n_chains, 1)
    )
    ranked = np.argsort(-chain_samples, kind="stable")[: linking.n_chains]
    body = _chain_has_body(chain, keep, is_multi, linking.n_chains)
    c_first, c_last = _chain_life(tracks, chain, keep, linking.n_chains)
    chosen_list: list[int] = []
    for c in ranked.tolist():
        if len(chosen_list) >= target:
            break
        if not body[c]:
            continue
        if chosen_list:
            others = np.array(chosen_list)
            common = np.minimum(c_last[others], c_last[c]) - np.maximum(
                c_first[others], c_first[c]
            )
            shorter = np.minimum(c_last[others] - c_first[others], c_last[c] - c_first[c])
            if np.any(common < 0.5 * shorter):
                continue
        chosen_list.append(int(c))
    chosen = np.array(chosen_list, dtype=np.int64)
    members = [np.flatnonzero(chain == c) for c in chosen.tolist()]
    rest = np.setdiff1d(np.arange(linking.n_chains), chosen)
    rest = rest[np.argsort(-chain_samples[rest], kind="stable")]
    leftovers = [np.flatnonzero(chain == c) for c in rest.tolist()]
    members, absorbed = absorb_leftovers(
        tracks, members, leftovers, flow, rate, cap.n_frames,
        bodies=is_multi if n_participants is not None else None,
    )  # fmt: skip
    ptracks = build_participant_tracks(tracks, members, flow, rate, cap.n_frames)
    # Participant order: along the lane on the frame where most are measured.
    n_found = len(members)
    if n_found:
        best_frame = int(np.argmax(np.isfinite(ptracks.s).sum(axis=1)))
        s_best = ptracks.s[best_frame]
        s_ref = np.where(np.isfinite(s_best), np.mod(np.nan_to_num(s_best), lane.length), np.inf)
        order = np.argsort(s_ref, kind="stable")
    else:
        order = np.zeros(0, dtype=np.int64)
    ptracks = type(ptracks)(
        ptracks.s[:, order], ptracks.d[:, order], ptracks.measured[:, order], ptracks.period
    )
    members = [members[k] for k in order.tolist()]
    n_out = target if n_participants is not None else n_found
    names = participant_ids(max(n_out, n_found))

    # Assignment of every fragment (short ones included) to a participant; a fragment
    # grouped with other markers of a participant's chain may stay theirs.
    owner_of_group = np.full(max(tracks.n_groups, 1), -1, dtype=np.int64)
    for p, groups_p in enumerate(members):
        owner_of_group[groups_p[is_multi[groups_p]]] = p
    owner = np.where(group >= 0, owner_of_group[np.maximum(group, 0)], -1)
    assignment = assign_fragments(cap, table, ptracks, options, owner=owner, group=group)
    participant = np.where(eligible, assignment.participant, -1)
    is_static = static[np.maximum(group, 0)] & (group >= 0)
    participant[is_static] = -1
    if options.order_claims and n_found == n_out:
        # Nobody's fragments that the order along the lane gives to an unseen walker
        # (with every participant found: a missing one has no place in the order).
        placed = claim_between_neighbours(
            cap, table, ptracks, participant, (participant < 0) & eligible & ~is_static,
            options,
        )  # fmt: skip
        participant = np.where(placed >= 0, placed, participant)
    else:
        placed = np.full(n_frag, -1, dtype=np.int64)
    if options.continuation_claims:
        # Nobody's fragments that resume a participant's marker where it was heading.
        resumed, resumed_at = claim_continuations(
            cap, participant, (participant < 0) & eligible & ~is_static,
            max_gap_s=options.name_continuity_gap_s,
            max_distance_m=options.name_continuity_distance_m,
        )  # fmt: skip
        participant = np.where(resumed >= 0, resumed, participant)
    else:
        resumed = np.full(n_frag, -1, dtype=np.int64)
        resumed_at = np.full(n_frag, np.nan)
    # Forced links / forbidden pairs on the final participants.
    # A forced link: the second fragment goes to the participant of the first (or the
    # first to the second's when only the second has one).
    for a, b in forced:
        pa, pb = participant[a], participant[b]
        if pa >= 0:
            participant[b] = pa
        elif pb >= 0:
            participant[a] = pb
        eligible[a] = eligible[b] = True
    for a, b in forbid:
        if participant[a] >= 0 and participant[a] == participant[b]:
            worse = a if assignment.mean_cost[a] > assignment.mean_cost[b] else b
            participant[worse] = -1

    force = np.zeros(n_frag, dtype=bool)
    for a, b in forced:
        force[a] = force[b] = True
    naming = name_markers(
        cap, table, participant, ptracks, options, force=force, free_along=placed >= 0
    )
    marker = naming.marker.copy()
    conflict = naming.conflict.copy()
    # A short head standing off its walker's head place is a ghost beside the head.
    misplaced = misplaced_heads(cap, table, participant, marker, options)
    marker[misplaced[~force[misplaced]]] = -1

    # Forced assignments.
    name_index = {n: k for k, n in enumerate(names)}
    for item in overrides.assign:
        f = item.fragment.resolve(cap, "[[assign]]")
        if item.participant not in name_index:
            raise ConfigError(
                f"Expected [[assign]] participant to be one of {names[0]}..{names[-1]}, "
                f"but got {item.participant!r}"
                if names
                else "No participant was found",
                hint="use a participant id of this trial's outputs",
            )
        p = name_index[item.participant]
        r = markers.index(item.marker) if item.marker is not None else marker[f]
        if r < 0:
            r = 0
        clash = np.flatnonzero(
            (participant == p)
            & (marker == r)
            & (cap.fragment_start < cap.fragment_stop[f])
            & (cap.fragment_stop > cap.fragment_start[f])
        )
        clash = clash[clash != f]
        participant[clash] = -1
        marker[clash] = -1
        conflict[clash] = True
        participant[f] = p
        marker[f] = r
        conflict[f] = False
        eligible[f] = True
        drop[f] = False

    labeled = (participant >= 0) & (marker >= 0)
    status = np.full(n_frag, STATUS_GHOST, dtype=np.int8)
    status[labeled] = STATUS_LABELED
    status[conflict & ~labeled] = STATUS_UNASSIGNED

    # Decisions worth a review.
    decisions: list[Decision] = []
    frag_of_group = [np.zeros(0, np.int64)] * tracks.n_groups
    if tracks.n_groups:
        order_g = np.argsort(group, kind="stable")
        gs = group[order_g]
        bounds = np.searchsorted(gs, np.arange(tracks.n_groups + 1))
        frag_of_group = [order_g[bounds[g] : bounds[g + 1]] for g in range(tracks.n_groups)]
    pname = {k: names[k] for k in range(len(names))}
    for before, after, cost, runner in linking.links.tolist():
        if np.isfinite(runner) and runner - cost < options.review_margin_m:
            fa = _longest(frag_of_group[int(before)], lengths)
            fb = _longest(frag_of_group[int(after)], lengths)
            p = participant[fa] if fa >= 0 else -1
            decisions.append(
                Decision(
                    "link",
                    (fa, fb),
                    float(cost),
                    float(runner),
                    pname.get(int(p)),
                    "ambiguous link across a gap: the runner-up link is almost as good",
                )
            )
    for _, p_abs, cost, runner, groups_abs in absorbed:
        longest = _longest(np.concatenate([frag_of_group[g] for g in groups_abs]), lengths)
        decisions.append(
            Decision(
                "link",
                (longest,),
                float(cost),
                float(runner) if np.isfinite(runner) else None,
                pname.get(int(np.flatnonzero(order == p_abs)[0])),
                "track left over after the global assignment given to the participant "
                "it follows (mean distance along the lane, metres)",
            )
        )
    for a, b, cost in grouping.refused.tolist():
        decisions.append(
            Decision(
                "group",
                (int(a), int(b)),
                float(cost),
                None,
                None,
                "fragments close enough to group were kept apart (too many markers at once "
                "or forbidden)",
            )
        )
    for f in np.flatnonzero(status == STATUS_UNASSIGNED).tolist():
        decisions.append(
            Decision(
                "unassigned",
                (f,),
                float(assignment.mean_cost[f]),
                float(assignment.runner_up_cost[f]),
                pname.get(int(assignment.participant[f])),
                "moves with a participant but no marker role was free",
            )
        )
    with np.errstate(invalid="ignore"):
        margin = assignment.runner_up_cost - assignment.mean_cost
    margin = np.where(np.isfinite(margin), margin, np.inf)
    close = labeled & (margin < options.review_margin_m)
    for f in np.flatnonzero(close).tolist():
        decisions.append(
            Decision(
                "assign",
                (f,),
                float(assignment.mean_cost[f]),
                float(assignment.runner_up_cost[f]),
                pname.get(int(participant[f])),
                "fragment almost as close to another participant",
            )
        )
    by_order = np.flatnonzero(labeled & (placed >= 0) & (placed == participant))
    if by_order.size:
        middle = (cap.fragment_offset[by_order] + cap.fragment_offset[by_order + 1] - 1) // 2
        off_guess = np.abs(
            circular_difference(
                table.s_wrapped[middle],
                ptracks.s[table.frame[middle], placed[by_order]],
                ptracks.period,
            )
        )
        for f, cost in zip(by_order.tolist(), off_guess.tolist(), strict=True):
            decisions.append(
                Decision(
                    "assign",
                    (f,),
                    float(cost),
                    None,
                    pname.get(int(participant[f])),
                    "fragment given by the order along the lane: the one participant "
                    "between the walkers known around it, unseen meanwhile (cost: its "
                    "distance along the lane from that participant's guessed centre, metres)",
                )
            )
    by_continuation = np.flatnonzero(labeled & (resumed >= 0) & (resumed == participant))
    for f in by_continuation.tolist():
        decisions.append(
            Decision(
                "assign",
                (f,),
                float(resumed_at[f]),
                None,
                pname.get(int(participant[f])),
                "fragment nobody keeps that resumes a marker of this participant where "
                "it was heading (cost: distance of the two extrapolated ends, metres)",
            )
        )
    for f in np.flatnonzero(lone_static).tolist():
        decisions.append(
            Decision(
                "ghost",
                (f,),
                float(lengths[f] / rate),
                None,
                None,
                "long-lived static marker while the crowd around it moves on: a reflection",
            )
        )
    for g in np.flatnonzero(static).tolist():
        decisions.append(
            Decision(
                "ghost",
                tuple(int(f) for f in frag_of_group[g]),
                float(duration[g]),
                None,
                None,
                "long-lived static lone marker in a moving crowd: a reflection",
            )
        )
    if bridged:
        longest_gap = max(b[2] for b in bridged)
        warnings.warn(
            f"Nobody is seen for {longest_gap:.1f} s: {len(bridged)} track(s) on both sides "
            "of the gap were linked by their order along the lane (single file); review "
            "the 'link' decisions of summary.json, or force/forbid links with --overrides.",
            UserWarning,
            stacklevel=2,
        )
    for g_before, g_after, gap_s, mismatch in bridged:
        fa = _longest(frag_of_group[g_before], lengths)
        fb = _longest(frag_of_group[g_after], lengths)
        p = participant[fa] if fa >= 0 else -1
        decisions.append(
            Decision(
                "link",
                (fa, fb),
                float(mismatch),
                None,
                pname.get(int(p)),
                f"tracks linked across a {gap_s:.1f} s gap where nobody is seen, by their "
                "order along the lane (cost: distance from the position predicted at the "
                "walker's speed, metres)",
            )
        )
    if n_participants is None:
        decisions.append(
            Decision("count", (), float(n_found), None, None, f"{n_found} participants estimated")
        )
    if n_participants is not None and n_found < n_participants:
        decisions.append(
            Decision(
                "count",
                (),
                float(n_found),
                float(n_participants),
                None,
                f"only {n_found} of {n_participants} participants found",
            )
        )
    info: dict[str, object] = {
        "participants": count_info,
        "n_participants_found": n_found,
        "n_fragments_input": capture.n_fragments,
        "n_fragments": n_frag,
        "n_split": int(n_frag - capture.n_fragments),
        "n_groups": int(tracks.n_groups),
        "n_group_evictions": int(grouping.n_evicted),
        "height_gap_m": list(grouping.height_gap),
        "n_parallel_joins": len(parallel),
        "n_tracks": int(keep.size),
        "n_chains": int(linking.n_chains),
        "n_links": int(linking.links.shape[0]),
        "n_chains_absorbed": len(absorbed),
        "n_static_reflections": int(static.sum() + lone_static.sum()),
        "n_misplaced_heads": int(misplaced.size),
        "walked_band_m": band,
        "single_file": bool(single_file),
        "ghost_rule": options.ghost_rule,
        "labeled_share": float(
            lengths[status == STATUS_LABELED].sum() / max(1, int(lengths.sum()))
        ),
        "fragment_parent": parent.tolist(),
        "direction": naming.direction.tolist(),
    }
    return Labeling(
        capture=cap,
        participants=names[: max(n_out, n_found)],
        markers=tuple(markers),
        participant=participant,
        marker=marker,
        status=status,
        decisions=tuple(decisions),
        info=info,
    )
