"""Options of the labeling stages (ghosts, grouping, linking, naming)."""

from __future__ import annotations

from dataclasses import dataclass

from crowdmocap.errors import ConfigError

GHOST_RULES = ("comotion", "duration")
LINK_PREDICTORS = ("either", "flow", "linear")


@dataclass(frozen=True, kw_only=True)
class LabelingOptions:
    """Parameters of the automatic labeling (paper section 3.2).

    Parameters
    ----------
    ghost_rule
        ``"comotion"`` (default: a fragment is a ghost only when it moves with no
        participant) or ``"duration"`` (the paper: every fragment shorter than
        ``ghost_min_duration_s`` is a ghost).
    ghost_min_duration_s
        Duration threshold of the paper's ghost rule, in seconds.
    group_mean_distance_m
        Grouping: largest mean distance along the lane while both are seen (paper 0.13 m).
    group_max_distance_m
        Grouping: largest distance along the lane while both are seen (paper 0.33 m).
    link_max_gap_s
        Longest gap bridged by linear extrapolation along the lane (paper 2 s); used
        with ``link_predictor="linear"``.
    group_max_span_m
        Grouping: largest 3-D distance between two markers of one participant.
    group_rigid_std_m
        Grouping: largest standard deviation of the 3-D distance between two markers
        of one participant while both are seen (rigid body).
    group_height_gap_m
        Grouping: ``(low, high)`` heights apart that no two markers of one body are.
        The shoulder markers sit within a few centimetres of one another and the head
        some 0.2 m above them: on the merges of three trials (two generators, 30,000
        pairs of one body) none was between 0.04 and 0.15 m apart, while two walkers
        side by side whose shoulders differ by 6 cm were grouped through such pairs.
        Two fragments this far apart in mean height never share a group.
    group_height_gap_from_trial
        Raise the gap's low edge above the shoulders' levels, and lower its high edge
        below the head's, as measured on the trial's pairs sure to be one body
        (:func:`~crowdmocap.labeling.grouping.measured_height_gap`): marker sets whose
        ``N`` sits 4-6 cm above ``R``, or whose head marker sits 9-11 cm above the
        shoulders, kept 68-88 % of the samples with the right participant with the
        fixed gap, 100 % with the measured one. The gap used is reported as
        ``labeling.height_gap_m``.
    group_head_span_m
        Grouping: largest mean 3-D distance between a head and a shoulder of one body
        (two fragments at least ``group_height_gap_m[1]`` apart in height). On three
        generators' trials no pair of one body was over 0.43 m apart; two walkers
        abreast in a jam (real oval walking) hold a head and the other's shoulder
        0.5-0.6 m apart, within the paper's 0.13 m along the lane and rigid while they
        stand, and were grouped through such pairs, exchanging the two walkers.
    group_sample_rate_hz
        Grouping compares fragments on frames sub-sampled to about this rate.
    group_evict_max_s, group_evict_max_share
        A merge of two groups refused only because of a few short fragments (more
        markers at once than a body has, or a member incompatible with the other
        group: a ghost moving with a walker) goes ahead without them when each lasts
        less than ``group_evict_max_s`` and together they hold at most this share of
        the smaller group's samples; they are left to the later assignment.
    max_markers
        Most markers a participant wears (a group never holds more at once).
    track_min_duration_s
        Shortest group used to build participant tracks (shorter ones are assigned
        afterwards, marker by marker).
    link_predictor
        ``"either"`` (default: a gap is bridged by following the crowd's local velocity
        along the lane or by the group's own velocity, whichever fits the link
        better), ``"flow"`` (the crowd's velocity only) or ``"linear"`` (the paper: the
        group's own velocity, gaps up to ``link_max_gap_s``).
    link_search_gap_s
        Longest gap considered by the global assignment with the ``"either"`` and
        ``"flow"`` predictors, in seconds (a walker in a dense jam may be hidden for 12 s or more).
    link_overlap_s
        Longest time two groups of one participant may overlap and still be linked.
    link_gate_m
        Largest mismatch along the lane of a link at zero gap, in metres. A group
        seen through one marker has its centre on that marker, up to half a shoulder
        width from the body's centre: two groups of one walker turned across the lane
        were 0.35 m apart 9 frames apart (real oval walking), so the gate is 0.4 m
        (0.3 m before; the matching still takes the cheapest links).
    link_gate_growth_m_per_s
        Growth of the link gate with the gap, in metres per second.
    link_cost_in_gates
        Weigh each link's mismatch by the zero-gap gate over the link's own gate
        (:func:`~crowdmocap.labeling.linking.gate_weight`): a walker drifts while
        hidden, so the same mismatch says less over a long gap than over a short one,
        and the cost stays in metres at zero gap (beside the no-link cost and the
        penalties). False: the mismatch in metres whatever the gap (before).
    link_gap_cost_m
        Each link also costs this times ``log(gate / zero-gap gate)`` (0 at zero gap,
        1.0 at 6 s): a hidden walker is less surely the one that reappears the longer
        it was hidden. Two links that exchange their ends keep their total gap, and
        the logarithm favours one sure short link and one long over two of middle
        length; a long link no longer takes a piece that a short one continues for
        nearly the same weighed mismatch. 0 turns it off.
    link_no_link_cost_m
        Cost of leaving a group end (or start) unlinked in the global assignment (a
        track riding on another costs 0.3 of it: see
        :func:`~crowdmocap.labeling.linking.riding_tracks`).
    link_order_penalty_m
        Extra cost of a link per neighbour it makes the walker pass (single file), and
        for a gap where the hidden walker would stand on another track seen there
        (:func:`~crowdmocap.labeling.linking.occupied_gaps`).
    link_order_carry_s
        Two chosen links that make hidden neighbours pass each other are exchanged for
        the crossed pair (at most ``link_order_penalty_m`` dearer); where the two
        tracks before (after) the gaps are not seen together, the one ended (not yet
        started) is carried along the crowd's flow for up to this long to compare
        them. 0: only tracks seen together are compared.
    link_height_weight_m_per_m, link_height_tolerance_m
        A link between two groups that both show their head costs this many metres per
        metre the heads' heights differ by beyond the tolerance (at most
        :data:`~crowdmocap.labeling.stature.MAX_HEIGHT_COST_M`; see
        :mod:`~crowdmocap.labeling.stature`): two walkers hidden side by side are told
        apart by their statures. 0 turns it off.
    link_level_weight_m_per_m, link_level_tolerance_m
        The same for the groups' main levels (their shoulders' height, or a head's
        alone: see :func:`~crowdmocap.labeling.stature.level_penalty`), which tell
        apart the pieces of walkers that show no head. 0 turns it off.
    link_relax_scales
        With a known participant count and too many chains, the linking is re-run with
        gates and no-link cost scaled by each of these in turn (default: none; chains
        left over are absorbed by the participant they follow instead).
    assign_mean_distance_m
        Assignment of a fragment to a participant track: largest mean distance.
    assign_max_distance_m
        Assignment of a fragment to a participant track: largest distance.
    assign_owner_mean_distance_m, assign_owner_max_distance_m
        The same limits for a fragment its group ties to a participant (``owner`` of
        :func:`~crowdmocap.labeling.assignment.assign_fragments`): grouped with that
        participant's markers seen at the same time, it stays theirs further from a
        centre that a body turning on the spot in a jam moves off its markers.
    assign_lateral_tolerance_m
        Lateral distance to the track centre that costs nothing (half a body width).
    static_speed_m_per_s
        A group slower than this over its whole life is static (reflection candidate).
    static_min_duration_s
        A static lone marker lasting longer than this may be a reflection.
    static_group_min_duration_s
        A group showing one marker at a time, static for this long while the crowd at
        its place moves, is a reflection (shorter than ``static_min_duration_s``: a
        flickering reflection comes back as a new fragment every second or so, and
        each piece would head or bridge a walker's chain).
    static_radius_m
        A fragment that never leaves a disc of this radius is static.
    static_max_companion_share
        A long static fragment with a companion marker nearby on less than this share of
        its frames is a reflection.
    lane_half_width_m
        Half the width of the walking lane (markers farther from the centre line are
        outside it).
    body_height_range_m
        Heights ``(low, high)`` between which a participant's markers are found.
    jump_distance_m
        A fragment whose position changes by more than this between two frames is
        split there (its point jumped to another marker).
    jump_change_m
        A fragment whose step between two frames differs by more than this from both
        the step before and the step after is split there too: its point jumped to
        a marker close by (the two right-shoulder markers are 5 cm apart, under
        ``jump_distance_m``), which the steps of a walker (smooth at 120 Hz) never do.
        Below 4 cm, the whole-body steps of 3-3.5 cm of the project's simulated
        walkers (driven by real trajectories) split all four markers at once.
    name_long_fragment_s, name_long_misfit_factor
        Fragments lasting at least ``name_long_fragment_s`` are rarely ghosts: their
        misfit limit is ``name_max_misfit_m`` times this factor.
    review_margin_m
        A link or an assignment whose runner-up costs less than this more is reported
        as a decision worth a review (a link's cost is its weighed mismatch, see
        ``link_cost_in_gates``, with its penalties).
    name_max_misfit_m
        A fragment farther than this (root mean square) from every marker role of its
        participant's body is a ghost.
    name_alone_misfit_factor
        The misfit across and along the lane counts only the frames where another
        marker of the participant is seen; over all frames a fragment farther than
        ``name_max_misfit_m`` times this factor from every role is a ghost too.
    name_chain_misfit_factor
        A fragment in a chain of continuations (one marker lost and found again) whose
        pooled evidence fits a role within the misfit limit is not refused as a misfit
        while its own misfit from that role stays under this factor times the limit (a
        body turned for a moment moves one piece of the chain off the template, not
        the chain). Its role is then chosen by cost, as any other fragment's.
    name_centre_window_s, name_centre_long_window_s
        Half-windows (seconds) over which a participant's body centre is averaged when
        naming markers: the short one where enough markers are seen, else the long one.
    name_continuity_gap_s, name_continuity_distance_m
        A fragment starting at most ``name_continuity_gap_s`` after another fragment
        of its participant ended, within ``name_continuity_distance_m`` (twice that
        across the longest gap) of where that one was heading, continues that marker
        and is named with it.
    name_reappear_gap_s, name_reappear_lateral_m, name_reappear_height_m
        A walker seen through one marker, then hidden entirely for at most
        ``name_reappear_gap_s``, then seen through one marker again within
        ``name_reappear_lateral_m`` across the lane and ``name_reappear_height_m`` in
        height, is seen through the same marker (the two fragments are named together).
    name_lone_level_sd_m
        How far (standard deviation) a walker's level across the lane may drift from
        where it was last known, long after (it grows to this over about a second):
        for a marker only ever seen alone it weighs how often each marker is seen
        alone in the trial against that marker's offset. 0 turns that prior off.
    name_min_rn_separation_m, name_rn_reset_separation_m
        When a participant's R and N templates come closer laterally than the first,
        they are set apart by the second (N is 6-8 cm from R towards the neck).
    assign_max_drift_m, assign_drift_growth_m_per_s
        A fragment whose offset along the lane from the participant's centre changes by
        more than ``assign_max_drift_m``, plus ``assign_drift_growth_m_per_s`` per second
        the fragment lasts, between its first and last sample does not move with them
        (the centre of a walker seen through changing markers moves by centimetres
        against any one of them). Not checked where the participant is seen on none of
        the fragment's frames: its centre there is a guess along the crowd's flow.
    assign_max_drift_ratio, assign_min_relative_drift_m
        Neither does a fragment whose offset changes by more than
        ``assign_min_relative_drift_m`` and by more than this share of the distance the
        participant's centre covers meanwhile (a ghost that stays put while a slow
        walker passes it). Where the participant is seen on none of the fragment's
        frames, only a fragment falling behind the centre (its offset changing against
        the centre's travel) is refused so: one getting ahead of a centre guessed
        along the flow follows a walker faster than the guess.
    parallel_max_median_ds_m, parallel_max_distance_m, parallel_min_overlap_s
        Two groups seen together for ``parallel_min_overlap_s`` or more are joined as
        two parts of one body (a torso turned from the lane splits into two groups)
        when the median distance of their centres along the lane is under
        ``parallel_max_median_ds_m``, the centres are never farther apart than
        ``parallel_max_distance_m``, the median height difference of their lowest
        markers is under ``parallel_max_height_difference_m`` (one shoulder level) and
        they show more than ``max_markers`` markers together on
        ``parallel_max_crowded_share`` of their common frames at most (see
        :mod:`crowdmocap.labeling.parallel_groups`).
    parallel_max_height_difference_m, parallel_max_crowded_share
        See above.
    parallel_max_head_offset_m
        Nor are they joined when, together, they show a head standing farther than
        this from the middle of two shoulder-level markers on either side of a body
        (median over the frames showing the three, see
        :func:`crowdmocap.labeling.parallel_groups.head_offset`): two walkers abreast.
        On the real labeled trials of Plug-in Gait and others, a head's centre stands
        0.02-0.13 m from the middle of its shoulders.
    parallel_min_pairs
        Nor are they joined unless this many pairs of their fragments, one from each,
        were seen close together: two parts of a turned body show three markers or more
        between them, two lone markers side by side (a neighbour's shoulder, or a ghost
        beside a shoulder) one pair. 1 joins on one pair.
    name_head_max_miss_m, name_head_max_duration_s
        A head fragment of at most ``name_head_max_duration_s`` whose mean offset from
        the middle of its walker's shoulders misses the walker's usual one by more than
        ``name_head_max_miss_m`` is a ghost beside the head (see
        :mod:`crowdmocap.labeling.head_fit`). 0 turns it off.
    assign_still_m, assign_still_ratio
        A fragment that the grouping joined with other markers of a participant's chain
        stays that participant's whatever the drift limits above say (a body turned from
        the lane, or creeping in a jam, moves its shoulders along the lane against the
        centre), unless it stays put as above and, meanwhile, moves itself less than
        ``assign_still_m`` or than ``assign_still_ratio`` of the distance the
        participant's centre covers, unless it is rigid with the markers of its group
        seen with it: two of them at least, its 3-D distance to each varying by less
        than ``assign_rigid_range_m`` while one travels ``assign_rigid_min_travel_m``
        or more (a shoulder the body turns about barely moves while the centre moves
        on, but keeps its distance to the other markers).
    assign_still_min_travel_m, assign_still_static_m
        While the centre covers less than ``assign_still_min_travel_m``, the fragment
        is still only when it moves less than ``assign_still_static_m``: a body
        creeping in a jam moves its markers by a centimetre or two while its measured
        centre (from markers coming and going) moves a few, which the limits above
        took for a point standing still (on an independent dense oval, about 1,200
        samples of true markers were dropped so).
    assign_rigid_range_m, assign_rigid_min_travel_m
        See above. In a jam a body turning slowly about a shoulder moves its other
        markers by a few centimetres only: 0.04 m of travel (it was 0.08 m) keeps
        that shoulder (on the trials of an independent generator, up to 0.12 point
        more samples to the right participant and no more ghosts taken; on two of
        the project's acceptance trials 0.1-0.2 point more ghosts taken).
    assign_standing_travel_m
        Nor is a fragment still when none of its group's markers seen with it (two at
        least) travels this far meanwhile: the body stands with it, and its measured
        centre only jumped as the markers seen came and went (in a jam, a centimetre
        of travel against 5-10 cm of jumps; on an independent generator's dense oval,
        588 samples of true markers were dropped so). 0 turns the rule off.
    order_claims
        Give a fragment nobody keeps to the one participant the order along the lane
        puts there (see :mod:`~crowdmocap.labeling.lane_order`): it lies between the
        walkers known nearest behind and ahead of it, exactly one participant walks
        between those two and that one is seen on none of its frames.
    single_file_max_band_m
        The order along the lane (``link_order_penalty_m``, ``order_claims``) is used
        only where the walkers' bodies fill a band across the lane at most this wide
        (:func:`~crowdmocap.labeling.lane_order.walked_band`): a wider band leaves room
        to overtake (bands of 0.39-0.64 m on the project's single-file trials and real
        oval replays, 0.86-0.98 m with overtaking in 1.2-1.4 m lanes). ``inf`` always
        uses it.
    continuation_claims
        Give a fragment nobody keeps to the participant whose marker it resumes
        (starting within ``name_continuity_gap_s`` of a fragment's end, within
        ``name_continuity_distance_m`` of where it was heading, see
        :func:`~crowdmocap.labeling.continuity.claim_continuations`), or which resumes
        it: a walker who stops while hidden is left behind by the centre the
        assignment guesses along the crowd's flow.
    order_clearance_m
        The fragment lies at least this far along the lane from those two walkers.
    order_min_crowd_speed_m_per_s
        They walk at least this fast meanwhile (a ghost stays behind a moving crowd;
        in a standing one nothing tells it from a marker).
    order_travel_ratio
        The fragment travels along the lane within this factor of their mean travel
        (either way; a hidden walker catching up walks faster than both).
    order_reach_s
        A walker counts as known within this time of a frame it is seen on (its
        centre is extrapolated along the crowd's flow that little).
    order_min_samples
        Shorter fragments are left alone.
    """

    ghost_rule: str = "comotion"
    ghost_min_duration_s: float = 1.0
    group_mean_distance_m: float = 0.13
    group_max_distance_m: float = 0.33
    link_max_gap_s: float = 2.0
    group_max_span_m: float = 0.6
    group_rigid_std_m: float = 0.05
    group_height_gap_m: tuple[float, float] = (0.05, 0.12)
    group_height_gap_from_trial: bool = True
    group_head_span_m: float = 0.5
    group_sample_rate_hz: float = 40.0
    group_evict_max_s: float = 1.0
    group_evict_max_share: float = 0.25
    max_markers: int = 4
    track_min_duration_s: float = 0.25
    link_predictor: str = "either"
    link_search_gap_s: float = 16.0
    link_overlap_s: float = 1.0
    link_gate_m: float = 0.4
    link_gate_growth_m_per_s: float = 0.12
    link_cost_in_gates: bool = True
    link_gap_cost_m: float = 0.02
    link_no_link_cost_m: float = 0.7
    link_order_penalty_m: float = 0.5
    link_order_carry_s: float = 2.0
    link_height_weight_m_per_m: float = 10.0
    link_height_tolerance_m: float = 0.015
    link_level_weight_m_per_m: float = 10.0
    link_level_tolerance_m: float = 0.03
    link_relax_scales: tuple[float, ...] = ()
    assign_mean_distance_m: float = 0.15
    assign_max_distance_m: float = 0.35
    assign_owner_mean_distance_m: float = 0.22
    assign_owner_max_distance_m: float = 0.45
    assign_lateral_tolerance_m: float = 0.3
    static_speed_m_per_s: float = 0.03
    static_min_duration_s: float = 2.0
    static_group_min_duration_s: float = 1.0
    static_radius_m: float = 0.05
    static_max_companion_share: float = 0.5
    lane_half_width_m: float = 0.6
    body_height_range_m: tuple[float, float] = (0.9, 2.3)
    jump_distance_m: float = 0.06
    jump_change_m: float = 0.04
    review_margin_m: float = 0.05
    name_max_misfit_m: float = 0.1
    name_long_fragment_s: float = 0.5
    name_long_misfit_factor: float = 1.25
    name_alone_misfit_factor: float = 2.0
    name_chain_misfit_factor: float = 2.0
    name_centre_window_s: float = 0.5
    name_centre_long_window_s: float = 1.5
    name_continuity_gap_s: float = 0.25
    name_continuity_distance_m: float = 0.05
    name_reappear_gap_s: float = 2.0
    name_reappear_lateral_m: float = 0.12
    name_reappear_height_m: float = 0.04
    name_lone_level_sd_m: float = 0.08
    name_min_rn_separation_m: float = 0.04
    name_rn_reset_separation_m: float = 0.07
    assign_max_drift_m: float = 0.12
    assign_drift_growth_m_per_s: float = 0.02
    assign_max_drift_ratio: float = 0.7
    assign_min_relative_drift_m: float = 0.04
    assign_still_m: float = 0.03
    assign_still_min_travel_m: float = 0.1
    assign_still_static_m: float = 0.015
    parallel_max_median_ds_m: float = 0.3
    parallel_max_distance_m: float = 0.45
    parallel_min_overlap_s: float = 0.2
    parallel_max_height_difference_m: float = 0.03
    parallel_max_crowded_share: float = 0.02
    parallel_max_head_offset_m: float = 0.15
    name_head_max_miss_m: float = 0.06
    name_head_max_duration_s: float = 1.0
    parallel_min_pairs: int = 2
    assign_still_ratio: float = 0.5
    assign_rigid_range_m: float = 0.03
    assign_rigid_min_travel_m: float = 0.04
    assign_standing_travel_m: float = 0.04
    order_claims: bool = True
    single_file_max_band_m: float = 0.75
    continuation_claims: bool = True
    order_clearance_m: float = 0.3
    order_min_crowd_speed_m_per_s: float = 0.15
    order_travel_ratio: float = 2.0
    order_reach_s: float = 0.5
    order_min_samples: int = 3

    def __post_init__(self) -> None:
        if self.ghost_rule not in GHOST_RULES:
            raise ConfigError(
                f"Expected ghost_rule to be one of {', '.join(GHOST_RULES)}, "
                f"but got {self.ghost_rule!r}."
            )
        if self.link_predictor not in LINK_PREDICTORS:
            raise ConfigError(
                f"Expected link_predictor to be one of {', '.join(LINK_PREDICTORS)}, "
                f"but got {self.link_predictor!r}."
            )
        if self.max_markers < 1:
            raise ConfigError(f"Expected max_markers >= 1, but got {self.max_markers}.")
        positive = (
            "ghost_min_duration_s",
            "name_max_misfit_m",
            "name_long_misfit_factor",
            "name_alone_misfit_factor",
            "name_chain_misfit_factor",
            "group_mean_distance_m",
            "group_max_distance_m",
            "group_head_span_m",
            "group_sample_rate_hz",
            "group_evict_max_s",
            "group_evict_max_share",
            "link_gate_m",
            "assign_mean_distance_m",
            "assign_max_distance_m",
            "assign_owner_mean_distance_m",
            "assign_owner_max_distance_m",
            "static_group_min_duration_s",
            "assign_still_m",
            "assign_still_ratio",
            "assign_still_min_travel_m",
            "assign_still_static_m",
            "assign_rigid_range_m",
            "assign_rigid_min_travel_m",
            "parallel_max_median_ds_m",
            "parallel_max_distance_m",
            "parallel_min_overlap_s",
            "parallel_max_height_difference_m",
            "parallel_max_head_offset_m",
            "name_head_max_duration_s",
            "jump_distance_m",
            "jump_change_m",
            "name_continuity_gap_s",
            "name_continuity_distance_m",
            "name_reappear_gap_s",
            "name_reappear_lateral_m",
            "name_reappear_height_m",
            "order_clearance_m",
            "order_min_crowd_speed_m_per_s",
            "single_file_max_band_m",
        )
        for name in positive:
            value = getattr(self, name)
            if not value > 0:
                raise ConfigError(f"Expected {name} > 0, but got {value!r}.")
        low, high = self.body_height_range_m
        if not low < high:
            raise ConfigError(
                f"Expected body_height_range_m = (low, high) with low < high, "
                f"but got {self.body_height_range_m!r}."
            )
        low, high = self.group_height_gap_m
        if not 0 <= low <= high:
            raise ConfigError(
                f"Expected group_height_gap_m = (low, high) with 0 <= low <= high "
                f"(low = high turns the rule off), but got {self.group_height_gap_m!r}."
            )
        if not 0 <= self.parallel_max_crowded_share < 1:
            raise ConfigError(
                "Expected 0 <= parallel_max_crowded_share < 1 (0: never more markers "
                f"than max_markers), but got {self.parallel_max_crowded_share!r}."
            )
        if not self.assign_standing_travel_m >= 0:
            raise ConfigError(
                f"Expected assign_standing_travel_m >= 0 (0 turns the rule off), "
                f"but got {self.assign_standing_travel_m!r}."
            )
        if not self.order_travel_ratio > 1:
            raise ConfigError(
                f"Expected order_travel_ratio > 1 (a factor either way), "
                f"but got {self.order_travel_ratio!r}."
            )
        if not self.link_order_carry_s >= 0:
            raise ConfigError(
                f"Expected link_order_carry_s >= 0 (0: compare tracks seen together only), "
                f"but got {self.link_order_carry_s!r}."
            )
        if not self.order_reach_s >= 0:
            raise ConfigError(f"Expected order_reach_s >= 0, but got {self.order_reach_s!r}.")
        if not self.link_gate_growth_m_per_s >= 0:
            raise ConfigError(
                f"Expected link_gate_growth_m_per_s >= 0 (0: one gate whatever the gap), "
                f"but got {self.link_gate_growth_m_per_s!r}."
            )
        if not self.link_gap_cost_m >= 0:
            raise ConfigError(
                f"Expected link_gap_cost_m >= 0 (0 turns the gap's cost off), "
                f"but got {self.link_gap_cost_m!r}."
            )
        if not self.name_head_max_miss_m >= 0:
            raise ConfigError(
                f"Expected name_head_max_miss_m >= 0 (0 turns the check off), "
                f"but got {self.name_head_max_miss_m!r}."
            )
        for name in (
            "link_height_weight_m_per_m",
            "link_height_tolerance_m",
            "link_level_weight_m_per_m",
            "link_level_tolerance_m",
        ):
            if not getattr(self, name) >= 0:
                raise ConfigError(
                    f"Expected {name} >= 0 (weight 0 turns the height cost off), "
                    f"but got {getattr(self, name)!r}."
                )
        if self.parallel_min_pairs < 1:
            raise ConfigError(
                f"Expected parallel_min_pairs >= 1, but got {self.parallel_min_pairs!r}."
            )
        if self.order_min_samples < 2:
            raise ConfigError(
                f"Expected order_min_samples >= 2 (a fragment must travel), "
                f"but got {self.order_min_samples!r}."
            )
        if not self.name_lone_level_sd_m >= 0:
            raise ConfigError(
                f"Expected name_lone_level_sd_m >= 0 (0 turns the prior off), "
                f"but got {self.name_lone_level_sd_m!r}."
            )
