"""Position estimation: one continuous position per participant per frame.

``method="paper"`` is section 3.3 as published with section 4.1's parameters: the
paper's skeleton, the lane orientation of every measurement, the local polynomial
least squares with the adaptive window (:mod:`.paper_fit`), and the neighbours of
eq. 6-8 for gaps over ``long_gap_s``.

``method="default"`` is the project's method, better where the paper is weak:

1. skeleton from pairs of markers in the orientation frame (works when the four
   markers are never seen together);
2. wrongly labeled markers (the raw labeling's few errors) repaired or dropped
   (:mod:`.outliers`): runs that disagree with the participant's other runs are
   re-read as the marker that fits or dropped, markers far from the local track
   dropped, lone islands inside long gaps that the bridge rejects dropped;
   ``outlier_tolerance=0`` turns this off;
3. at every frame with at least one marker, the best combination of the
   marker-implied centres, with weights measured on the trial (1 marker suffices;
   4 markers give exactly their mean); where only some markers are seen, the error
   of their combination measured at the nearby frames where they are seen with
   others (the gait's shoulder yaw) is removed (:func:`.anchor_centres`);
4. gaps bridged in lane coordinates (:mod:`.lane_fill`): ``s`` kriged across short
   gaps and by a cubic Hermite curve with boundary velocities across longer ones,
   ``d`` kriged from the participant's own sway (:mod:`.kriging`), ``z`` between
   boundary levels;
5. long gaps and the trial ends bridged by lane interpolation, by the neighbours or
   by the neighbours' motion delayed by the crowd's wave (:mod:`.neighbour_fill`),
   whichever measured better on artificial gaps of the same trial
   (:mod:`.calibration`); ends filled shortest first, never leaving the lane.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from crowdmocap.data import (
    SOURCE_ABSENT,
    SOURCE_EXTRAPOLATED,
    SOURCE_FIT,
    SOURCE_INTERPOLATED,
    SOURCE_MARKERS,
    SOURCE_NEIGHBOURS,
    SOURCES,
    MarkerSet,
    Trajectories,
    find_runs,
)
from crowdmocap.errors import ConfigError
from crowdmocap.geometry.lane import Lane
from crowdmocap.reconstruction._windows import WindowSums
from crowdmocap.reconstruction.calibration import Calibration, calibrate, fill_ends_in_turn
from crowdmocap.reconstruction.crowd_path import bend_ends, lateral_profile
from crowdmocap.reconstruction.gaps import find_gaps, gap_frames
from crowdmocap.reconstruction.lane_fill import extend_ends, fill_lane, unwrap_along_lane
from crowdmocap.reconstruction.lone_runs import jumping_lone_runs, reread_lone_runs
from crowdmocap.reconstruction.marker_centres import (
    anchor_centres,
    combine_centres,
    subset_weights,
)
from crowdmocap.reconstruction.neighbour_fill import fill_neighbours, fill_transfer
from crowdmocap.reconstruction.options import EstimationOptions
from crowdmocap.reconstruction.orientation import (
    estimate_orientation,
    place_corrected,
    rotate_z,
    rough_centre,
    shoulder_corrected,
    steady_walking_direction,
    walk_filtered,
    walk_turn_share,
    walk_turned,
    walking_sign,
)
from crowdmocap.reconstruction.outliers import MarkerCheck, check_runs, check_track
from crowdmocap.reconstruction.paper_fit import fit_paper
from crowdmocap.reconstruction.skeleton import Skeleton, _skeleton_pairs, _skeleton_paper
from crowdmocap.reconstruction.twist import twist_corrected

FloatArray = NDArray[np.float64]

__all__ = [
    "METHODS",
    "EstimationReport",
    "ParticipantReport",
    "estimate_trajectories",
    "estimate_trajectories_with_report",
]

METHODS: tuple[str, ...] = ("default", "paper")
#: Default method: gaps at least this long are candidates for the neighbours.
NEIGHBOUR_MIN_GAP_S = 1.0
#: Default method: shorter trial ends simply hold the lane speed.
MIN_END_S = 0.3
#: Default method: a marker's run is split where its implied centre moves more than
#: this (m) plus the largest walking step between consecutive frames.
MAX_JUMP = 0.03
#: Default method: passes of the track check (drop, combine again, check again).
TRACK_PASSES = 2
#: Default method: a share of the walk's turn that the torsos follow measured below
#: this is the noise of the shoulders and of the walking direction
#: (:func:`~crowdmocap.reconstruction.orientation.walk_turned`); the cheap first
#: measure needs this many seconds of participant-frames, or the full one is taken.
WALK_SHARE_MIN = 0.2
WALK_SHARE_MIN_FRAMES_S = 10.0
#: Window (s) of the velocity fit that gives the walking direction; the walk's turn
#: filter (:func:`~crowdmocap.reconstruction.orientation.walk_filtered`) combines
#: the walking directions of these windows (the gait's step, its sway, a turn).
VELOCITY_WINDOW_S = 0.5
WALK_FILTER_WINDOWS_S = (0.25, 0.5, 1.0)
#: Lone runs (one marker seen) are compared with the across-lane level of the
#: centre interpolated in time (:mod:`.lone_runs`), when this many seconds each side
#: of the run hold enough frames with two markers or more (``LONE_REFERENCE_S``) ...
LONE_WINDOW_S = 3.0
#: ... and re-read as another marker when further than this (m) from it.
LONE_TOLERANCE = 0.25
#: ... when at least this many seconds with two or more markers give the level.
LONE_REFERENCE_S = 1.0
#: Two lone runs at most ``LONE_JUMP_GAP_S`` apart whose centres lie more than
#: ``LONE_JUMP_M`` apart across the lane: the shorter is dropped when at most
#: ``LONE_JUMP_MAX_S`` long (:func:`.lone_runs.jumping_lone_runs`).
LONE_JUMP_GAP_S = 0.25
LONE_JUMP_M = 0.15
LONE_JUMP_MAX_S = 0.5
#: Default method: bridging uncertainty (m per second of gap) allowed to a lone island
#: along the lane, and the factor on ``track_tolerance`` allowed across it (a lone
#: right marker, with its gait sway, lies up to 0.14 m across a long gap's bridge).
ISLAND_SPREAD = 0.1
ISLAND_ACROSS = 1.6
#: Default method: height difference (m) from the bridge that alone rejects a lone island.
ISLAND_HEIGHT = 0.05
#: Default method: half-window (s) of the line fitted to the anchors of a few-marker
#: run at either side (:func:`.anchor_centres`).
ANCHOR_HOLD_S = 0.1


@dataclass(frozen=True)
class ParticipantReport:
    """How one participant was estimated.

    Parameters
    ----------
    participant
        Participant id.
    skeleton
        Skeleton source (see :class:`Skeleton`).
    frames_by_source
        Frames per ``source`` name.
    longest_gap_s
        Longest run without any marker (trial ends included), seconds.
    n_gaps
        Runs without any marker (trial ends included).
    marker_share
        Share of marker samples measured.
    """

    participant: str
    skeleton: str
    frames_by_source: dict[str, int]
    longest_gap_s: float
    n_gaps: int
    marker_share: float

    def to_dict(self) -> dict[str, object]:
        """JSON-ready form."""
        return {
            "participant": self.participant,
            "skeleton": self.skeleton,
            "frames_by_source": dict(self.frames_by_source),
            "longest_gap_s": round(self.longest_gap_s, 4),
            "n_gaps": self.n_gaps,
            "marker_share": round(self.marker_share, 4),
        }


@dataclass(frozen=True)
class EstimationReport:
    """How the trajectories were estimated, for ``summary.json``.

    Parameters
    ----------
    method
        ``"default"`` or ``"paper"``.
    orientation
        ``"lane"`` or ``"velocity"``.
    skeleton
        The skeletons used.
    participants
        One report per participant.
    calibration
        The self-calibration of the default method (None for the paper's, or when
        fewer than two participants).
    marker_check
        Default method: what the checks of wrongly labeled markers changed
        (:mod:`.outliers`): samples re-read as another marker, samples dropped as
        disagreeing with the participant's other markers or with its track, frames
        of lone islands dropped (None for the paper's method or with the checks off).
    twisted_frames
        Default method: participant-frames whose orientation follows a torso twist
        the markers show (:mod:`.twist`).
    walk_turn_share
        Default method: share of the walking direction's turn from the lane that the
        torsos follow, measured from the shoulders (0: they face along the lane;
        :func:`~crowdmocap.reconstruction.orientation.walk_turned`).
    walk_turn_gain
        Default method, where the turn is the filter of the walk's drifts fitted to
        the shoulders (:func:`~crowdmocap.reconstruction.orientation.walk_filtered`):
        the share of a steady drift it turns the torsos by (0 when not filtered).
    """

    method: str
    orientation: str
    skeleton: Skeleton
    participants: tuple[ParticipantReport, ...]
    calibration: Calibration | None = None
    marker_check: dict[str, int] | None = None
    twisted_frames: int = 0
    walk_turn_share: float = 0.0
    walk_turn_gain: float = 0.0

    @property
    def used_mean_skeleton(self) -> tuple[str, ...]:
        """Participants that used the mean skeleton of the others."""
        return tuple(r.participant for r in self.participants if r.skeleton in ("mean", "none"))

    def to_dict(self) -> dict[str, object]:
        """JSON-ready form."""
        return {
            "method": self.method,
            "orientation": self.orientation,
            "skeleton_frame": self.skeleton.frame,
            "used_mean_skeleton": list(self.used_mean_skeleton),
            "participants": [r.to_dict() for r in self.participants],
            "calibration": None if self.calibration is None else self.calibration.to_dict(),
            "marker_check": None if self.marker_check is None else dict(self.marker_check),
            "twisted_frames": self.twisted_frames,
            "walk_turn_share": self.walk_turn_share,
            "walk_turn_gain": self.walk_turn_gain,
        }


def estimate_trajectories(
    marker_set: MarkerSet,
    lane: Lane,
    *,
    options: EstimationOptions | None = None,
    method: str = "default",
) -> Trajectories:
    """Estimate every participant's position at every frame.

    Parameters
    ----------
    marker_set
        Markers in the lane frame (metres, z up, z = 0 on the floor), NaN where not
        measured, markers ``H, L, R, N``.
    lane
        The lane the participants walk along.
    options
        Parameters (the paper's by default).
    method
        ``"default"`` (the project's) or ``"paper"`` (section 3.3 as published).

    Returns
    -------
    Trajectories
        Positions of the mean of the four markers, with ``source`` and ``n_markers``
        per participant-frame; every frame is estimated for every participant with
        data, participants without any data are ``absent`` (NaN).
    """
    return estimate_trajectories_with_report(marker_set, lane, options=options, method=method)[0]


def estimate_trajectories_with_report(
    marker_set: MarkerSet,
    lane: Lane,
    *,
    options: EstimationOptions | None = None,
    method: str = "default",
) -> tuple[Trajectories, EstimationReport]:
    """As :func:`estimate_trajectories`, also returning how each participant was estimated."""
    if method not in METHODS:
        raise ConfigError(
            f"Expected method in {METHODS}, but got {method!r}.",
            hint="use 'default' (the project's best) or 'paper' (as published)",
        )
    options = options or EstimationOptions()
    positions = marker_set.positions
    visible = marker_set.visible
    n_markers = visible.sum(axis=2)
    has = n_markers > 0
    rough = rough_centre(positions)
    sign = walking_sign(lane, rough)
    alpha = estimate_orientation(lane, rough, sign=sign, mode="lane")
    walk_share = walk_gain = 0.0
    if (
        method == "default"
        and options.orientation == "lane"
        and options.walk_turn_share != 0
        and (options.walk_turn_share is not None or _may_follow_walk(marker_set, rough, alpha))
    ):
        lane_alpha = alpha
        (walk,) = _velocity_alphas(marker_set, lane, options, alpha, sign)
        alpha, walk_share = walk_turned(
            alpha,
            walk,
            positions,
            marker_set.markers,
            share=options.walk_turn_share,
            min_share=WALK_SHARE_MIN,
        )
        if walk_share > 0 and options.walk_turn_share is None and options.walk_turn_filter:
            # Centres implied in the turned frame walk more truly than the lane's.
            walks = _velocity_alphas(
                marker_set, lane, options, alpha, sign, windows_s=WALK_FILTER_WINDOWS_S
            )
            alpha, coefficients = walk_filtered(
                lane_alpha, walks, positions, marker_set.markers, frame_rate=marker_set.frame_rate
            )
            walk_gain = float(coefficients.sum())
    # On an oval the fitted straights and the walked path can disagree near the ends
    # of the straights (raw20-oval-real); a circle's fit is well determined and the
    # correction would only add the noise of the shoulders.
    if (
        method == "default"
        and options.orientation == "lane"
        and options.shoulder_window_s > 0
        and lane.kind == "oval"
    ):
        w = options.shoulder_window_s
        alpha = shoulder_corrected(
            alpha, positions, marker_set.markers, frame_rate=marker_set.frame_rate,
            windows_s=(w, 3.0 * w),
        )  # fmt: skip
    if (
        method == "default"
        and options.orientation == "lane"
        and options.place_window_m > 0
        and lane.kind == "oval"
    ):
        alpha = place_corrected(
            alpha, positions, marker_set.markers, lane, rough, window_m=options.place_window_m
        )
    if options.orientation == "velocity":
        (alpha,) = _velocity_alphas(marker_set, lane, options, alpha, sign)
    checks: dict[str, int] = {}
    twisted = 0
    if method == "paper":
        out, source, skeleton, cal = _estimate_paper(marker_set, lane, options, alpha, sign)
    else:
        out, source, skeleton, cal, twisted = _estimate_default(
            marker_set, lane, options, alpha, checks
        )
    source[~has.any(axis=0)[None, :].repeat(has.shape[0], 0)] = SOURCE_ABSENT
    out[source == SOURCE_ABSENT] = np.nan
    trajectories = Trajectories(
        marker_set.frame_rate,
        marker_set.participants,
        out,
        source.astype(np.int8),
        n_markers.astype(np.int8),
    )
    report = EstimationReport(
        method,
        options.orientation,
        skeleton,
        _participant_reports(marker_set, skeleton, source, has),
        cal,
        checks or None,
        twisted,
        walk_share,
        walk_gain,
    )
    return trajectories, report


def _may_follow_walk(marker_set: MarkerSet, rough: FloatArray, alpha: FloatArray) -> bool:
    """Whether the torsos may turn with the walk: worth the skeleton-corrected velocity.

    A cheap first measure of :func:`.walk_turn_share` on the frames whose markers seen
    stay the same for half a second (:func:`.steady_walking_direction`); too few such
    frames (markers flickering) leave the question to the full measure. Without both
    shoulders nothing measures it.
    """
    if not {"L", "R"} <= set(marker_set.markers):
        return False
    steady = steady_walking_direction(
        marker_set.positions, rough, frame_rate=marker_set.frame_rate
    )
    share, n_frames = walk_turn_share(alpha, steady, marker_set.positions, marker_set.markers)
    return share >= WALK_SHARE_MIN or n_frames < WALK_SHARE_MIN_FRAMES_S * marker_set.frame_rate


def _velocity_alphas(
    marker_set: MarkerSet,
    lane: Lane,
    options: EstimationOptions,
    alpha: FloatArray,
    sign: FloatArray,
    *,
    windows_s: tuple[float, ...] = (VELOCITY_WINDOW_S,),
) -> tuple[FloatArray, ...]:
    """Orientations from the velocity of skeleton-corrected centres, one per window (s).

    The mean of the visible markers jumps whenever a marker appears or disappears,
    which ruins its velocity direction; so a first pass with the orientation
    ``alpha`` (the lane's, or one turned with the walk) gives skeleton-corrected
    centres, whose velocity fitted over each of ``windows_s`` gives an orientation.
    """
    positions, visible = marker_set.positions, marker_set.visible
    skeleton = _skeleton_pairs(positions, alpha, marker_set.markers)
    centres = positions - rotate_z(alpha[..., None], skeleton.offsets[None])
    horizontal, vertical = subset_weights(centres, visible)
    centre = combine_centres(centres, visible, horizontal, vertical)
    return tuple(
        estimate_orientation(
            lane,
            centre,
            sign=sign,
            mode="velocity",
            frame_rate=marker_set.frame_rate,
            stop_speed=options.stop_speed,
            window_s=window,
        )
        for window in windows_s
    )


def _participant_reports(
    marker_set: MarkerSet, skeleton: Skeleton, source: NDArray[np.int8], has: NDArray[np.bool_]
) -> tuple[ParticipantReport, ...]:
    reports = []
    visible = marker_set.visible
    for p, name in enumerate(marker_set.participants):
        starts, stops = find_runs(~has[:, p])
        longest = float((stops - starts).max()) / marker_set.frame_rate if starts.size else 0.0
        counts = np.bincount(source[:, p], minlength=len(SOURCES))
        reports.append(
            ParticipantReport(
                name,
                skeleton.source[p],
                {SOURCES[k]: int(counts[k]) for k in range(len(SOURCES))},
                longest,
                int(starts.size),
                float(visible[:, p].mean()) if visible.size else 0.0,
            )
        )
    return tuple(reports)


def _lane_series(
    lane: Lane, centre: FloatArray, has: NDArray[np.bool_], frame_rate: float
) -> tuple[FloatArray, FloatArray, FloatArray]:
    s_raw, d = lane.to_lane(centre[..., :2])
    s: FloatArray = np.full(np.shape(s_raw), np.nan)
    for p in range(s.shape[1]):
        s[:, p] = unwrap_along_lane(
            s_raw[:, p], has[:, p], length=lane.length, frame_rate=frame_rate
        )
    return s, np.where(has, d, np.nan), np.where(has, centre[..., 2], np.nan)


def _estimate_default(
    marker_set: MarkerSet,
    lane: Lane,
    options: EstimationOptions,
    alpha: FloatArray,
    checks: dict[str, int],
) -> tuple[FloatArray, NDArray[np.int8], Skeleton, Calibration | None, int]:
    positions = marker_set.positions
    visible = marker_set.visible
    fr = marker_set.frame_rate
    n, n_part = visible.shape[:2]
    if (options.skeleton or "pairs") == "pairs":
        skeleton = _skeleton_pairs(positions, alpha, marker_set.markers)
    else:
        skeleton = _skeleton_paper(positions, marker_set.markers)
    twisted = 0
    if options.twist_threshold_deg > 0:
        names = tuple(marker_set.markers)
        alpha, twisted = twist_corrected(
            alpha, positions, skeleton.offsets, frame_rate=fr,
            threshold=np.radians(options.twist_threshold_deg),
            interchangeable=(
                (names.index("R"), names.index("N")) if {"R", "N"} <= set(names) else None
            ),
        )  # fmt: skip
    centres = _implied_centres(positions, alpha, skeleton.offsets)
    if options.outlier_tolerance > 0:
        check = _check_markers(positions, centres, alpha, skeleton, options, fr)
        centres, visible = check.centres, check.visible
        checks["relabeled_samples"] = check.relabeled
        checks["dropped_samples"] = check.dropped
        checks["far_from_track_samples"] = 0
    horizontal, vertical = subset_weights(centres, visible)
    centre = combine_centres(centres, visible, horizontal, vertical)
    if options.outlier_tolerance > 0:
        # Both are fresh arrays of the marker check (never the marker set's own). One
        # participant at a time: the slices are views, so no copy of every centre.
        for p in range(n_part):
            col = slice(p, p + 1)
            for _ in range(TRACK_PASSES):
                far = check_track(
                    centres[:, col], visible[:, col], centre[:, col],
                    half=max(1, round(options.track_window_s * fr / 2)),
                    tolerance=options.track_tolerance,
                )  # fmt: skip
                if not far.any():
                    break
                checks["far_from_track_samples"] += int(far.sum())
                visible[:, col] &= ~far
                centres[:, col][far] = np.nan
                centre[:, col] = combine_centres(
                    centres[:, col], visible[:, col], horizontal, vertical
                )
        centres, n_lone = reread_lone_runs(
            positions, centres, visible, centre, alpha, skeleton.offsets, lane,
            half=round(LONE_WINDOW_S * fr), min_reference=max(1, round(LONE_REFERENCE_S * fr)),
            tolerance=LONE_TOLERANCE,
        )  # fmt: skip
        checks["lone_relabeled_samples"] = n_lone
        jumps = jumping_lone_runs(
            centres, visible, lane, max_gap=round(LONE_JUMP_GAP_S * fr),
            max_jump=LONE_JUMP_M, max_length=round(LONE_JUMP_MAX_S * fr),
        )  # fmt: skip
        checks["lone_jump_samples"] = int(jumps.sum())
        if jumps.any():  # (fresh arrays of the marker check, as above)
            visible[jumps] = False
            centres[jumps] = np.nan
        if n_lone or jumps.any():
            centre = combine_centres(centres, visible, horizontal, vertical)
    if options.anchor_decay_s > 0:
        centre = anchor_centres(
            centres, visible, centre, horizontal, alpha,
            decay=options.anchor_decay_s * fr,
            baseline=max(1, round(options.anchor_baseline_s * fr)),
            hold=max(2, round(ANCHOR_HOLD_S * fr)),
        )  # fmt: skip
    has: NDArray[np.bool_] = np.asarray(visible.any(axis=2), dtype=bool)
    centre = _smooth(centre, visible.sum(axis=2), round(options.smooth_s * fr / 2))
    s, d, z = _lane_series(lane, centre, has, fr)
    vw = max(2, round(options.velocity_window_s * fr))
    lw = max(1, round(options.level_window_s * fr))
    ew = max(2, round(options.end_window_s * fr))
    relax = options.relax_s * fr
    vmax = options.max_speed / fr
    amax = options.max_acceleration / fr**2
    if options.outlier_tolerance > 0:
        lone = _lone_islands(s, d, z, has, options, fr, (vw, lw, relax, vmax, amax))
        checks["lone_island_frames"] = int(lone.sum())
        has = has & ~lone
        s, d, z = (np.where(lone, np.nan, series) for series in (s, d, z))
    s1, d1, z1 = s.copy(), d.copy(), z.copy()
    source = np.full((n, n_part), SOURCE_MARKERS, dtype=np.int8)
    gaps = []
    for p in range(n_part):
        a, b = find_gaps(has[:, p])
        gaps.append((a, b))
        frames, sf, df, zf = fill_lane(
            s[:, p], d[:, p], z[:, p], has[:, p], a, b,
            velocity_width=vw, level_width=lw, relax=relax, vmax=vmax, amax=amax,
        )  # fmt: skip
        s1[frames, p], d1[frames, p], z1[frames, p] = sf, df, zf
        _, which = gap_frames(a, b)
        long = (b - a - 1) > options.short_gap_s * fr
        source[frames, p] = np.where(long[which], SOURCE_INTERPOLATED, SOURCE_FIT)
        frames, sf, df, zf = extend_ends(
            s[:, p], d[:, p], z[:, p], has[:, p],
            velocity_width=ew, level_width=lw, relax=relax, vmax=vmax,
        )  # fmt: skip
        s1[frames, p], d1[frames, p], z1[frames, p] = sf, df, zf
        source[frames, p] = SOURCE_EXTRAPOLATED
    cal = None
    gap_lengths, end_lengths = _lengths_to_bridge(has, gaps, fr)
    if n_part >= 2 and (gap_lengths or end_lengths):
        cal = calibrate(
            s, d, z, has, has, s1,
            frame_rate=fr, length=lane.length, velocity_width=vw, level_width=lw,
            end_width=ew, relax=relax, vmax=vmax, amax=amax,
            gap_lengths_s=gap_lengths if options.calibrate else (),
            end_lengths_s=end_lengths if options.calibrate else (),
        )  # fmt: skip
        s1 = _second_pass(s, s1, has, gaps, source, cal, fr, lane.length, (vw, ew, vmax, amax))
    if options.end_path_share > 0:
        # The trial's ends follow part of the crowd's swing across the lane.
        # Bins from the first sample: the same bins whichever way the data are turned.
        origin = float(s[has][0]) if has.any() else 0.0
        profile = lateral_profile(s, d, has, lane.length, origin)
        d1 = bend_ends(
            d1, s1, has, profile, length=lane.length, share=options.end_path_share, origin=origin
        )
    xy = lane.from_lane(s1, d1)
    out = np.concatenate((xy, z1[..., None]), axis=-1)
    out[has] = centre[has]
    return out, source, skeleton, cal, twisted


def _implied_centres(positions: FloatArray, alpha: FloatArray, offsets: FloatArray) -> FloatArray:
    """``(n, P, M, 3)`` centres the markers imply, ``Z_m - R_z(alpha) L_m``.

    Stored participant-major, as the marker check lays them out (one participant
    after the other along one time axis), so that it works on them in place instead
    of copying them; written over the turned offsets.
    """
    centres = rotate_z(alpha.T[..., None], offsets[:, None])  # (P, n, M, 3)
    np.subtract(positions.transpose(1, 0, 2, 3), centres, out=centres)
    return centres.transpose(1, 0, 2, 3)


def _check_markers(
    positions: FloatArray,
    centres: FloatArray,
    alpha: FloatArray,
    skeleton: Skeleton,
    options: EstimationOptions,
    frame_rate: float,
) -> MarkerCheck:
    """Repair or drop the marker runs that disagree with the others (:mod:`.outliers`)."""
    min_overlap = max(1, round(options.outlier_overlap_s * frame_rate))
    step = options.max_speed / frame_rate
    return check_runs(
        positions, centres, alpha, skeleton.offsets,
        tolerance=options.outlier_tolerance, min_overlap=min_overlap,
        jump=MAX_JUMP + step, step=step, overwrite=True,
    )  # fmt: skip


def _lone_islands(
    s: FloatArray,
    d: FloatArray,
    z: FloatArray,
    has: NDArray[np.bool_],
    options: EstimationOptions,
    fr: float,
    widths: tuple[int, int, float, float, float],
) -> NDArray[np.bool_]:
    """Short islands of data between long gaps that the bridge across them rejects.

    A few samples of a neighbour given to a participant who is otherwise unseen
    form an island no track check can judge (nothing around it); bridged along the
    lane from the data outside, the island lies outside the ellipsoid around the
    bridge with half-axes ``track_tolerance`` plus :data:`ISLAND_SPREAD` per second
    of the gap along the lane, :data:`ISLAND_ACROSS` times ``track_tolerance``
    across it and :data:`ISLAND_HEIGHT` in height. Interior islands only (the trial
    ends have one side of data).
    """
    n, n_part = has.shape
    out = np.zeros(has.shape, dtype=bool)
    longest = max(1, round(options.track_window_s * fr / 2))
    vw, lw, relax, vmax, amax = widths
    for p in range(n_part):
        starts, stops = find_runs(has[:, p])
        if starts.size < 3:
            continue
        before = np.concatenate(([0], starts[1:] - stops[:-1]))
        after = np.concatenate((starts[1:] - stops[:-1], [0]))
        lone = ((stops - starts) <= longest) & (before >= longest) & (after >= longest)
        if not lone.any():
            continue
        frames = np.concatenate(
            [np.arange(a, b) for a, b in zip(starts[lone], stops[lone], strict=True)]
        )
        kept = has[:, p].copy()
        kept[frames] = False
        a, b = find_gaps(kept)
        filled, sf, df, zf = fill_lane(
            s[:, p], d[:, p], z[:, p], kept, a, b,
            velocity_width=vw, level_width=lw, relax=relax, vmax=vmax, amax=amax,
        )  # fmt: skip
        bridge_s = np.full(n, np.nan)
        bridge_d = np.full(n, np.nan)
        bridge_s[filled], bridge_d[filled] = sf, df
        _, which = gap_frames(a, b)
        span = np.full(n, np.nan)
        span[filled] = ((b - a - 1) / fr)[which]
        bridge_z = np.full(n, np.nan)
        bridge_z[filled] = zf
        # Normalised distance to the bridge: along (its uncertainty grows with the
        # gap), across and in height (a foreign marker is off in both).
        along = (s[frames, p] - bridge_s[frames]) / (
            options.track_tolerance + ISLAND_SPREAD * span[frames]
        )
        across = (d[frames, p] - bridge_d[frames]) / (ISLAND_ACROSS * options.track_tolerance)
        height = (z[frames, p] - bridge_z[frames]) / ISLAND_HEIGHT
        wrong = along**2 + across**2 + height**2 > 1.0
        island = np.repeat(np.arange(int(lone.sum())), (stops - starts)[lone])
        far = np.bincount(island, weights=wrong) > 0.5 * np.bincount(island)
        out[frames[far[island]], p] = True
    return out


def _smooth(centre: FloatArray, n_markers: NDArray[np.int64], half: int) -> FloatArray:
    """Local linear fit over ``+-half`` frames at every frame with data.

    Weighted by the number of markers; removes measurement noise and leaves the
    gait (a few hertz) nearly untouched for windows of a few hundredths of a second.
    """
    if half < 1:
        return centre
    out = centre.copy()
    for p in range(centre.shape[1]):
        w = n_markers[:, p].astype(np.float64)
        rows = np.flatnonzero(w > 0)
        if rows.size == 0:
            continue
        sums = WindowSums(w, np.where(w[:, None] > 0, centre[:, p] * w[:, None], 0.0))
        value, _, _ = sums.fit(rows - half, rows + half, rows.astype(float), 2)
        out[rows, p] = value
    return out


def _lengths_to_bridge(
    has: NDArray[np.bool_],
    gaps: list[tuple[NDArray[np.int64], NDArray[np.int64]]],
    fr: float,
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Durations (s) of the gaps and trial ends that may use the neighbours."""
    gap_lengths: list[float] = []
    end_lengths: list[float] = []
    n = has.shape[0]
    for p, (a, b) in enumerate(gaps):
        duration = (b - a - 1) / fr
        gap_lengths.extend(duration[duration >= NEIGHBOUR_MIN_GAP_S].tolist())
        idx = np.flatnonzero(has[:, p])
        if idx.size:
            for frames in (idx[0], n - 1 - idx[-1]):
                if frames / fr >= MIN_END_S:
                    end_lengths.append(frames / fr)
    return tuple(gap_lengths), tuple(end_lengths)


def _second_pass(
    s: FloatArray,
    s1: FloatArray,
    has: NDArray[np.bool_],
    gaps: list[tuple[NDArray[np.int64], NDArray[np.int64]]],
    source: NDArray[np.int8],
    cal: Calibration,
    fr: float,
    length: float,
    widths: tuple[int, int, float, float],
) -> FloatArray:
    """Replace long gaps and trial ends by the neighbours where calibration says so."""
    n_part = s.shape[1]
    s2 = s1.copy()
    for p in range(n_part):
        a, b = gaps[p]
        duration = (b - a - 1) / fr
        choice = np.array([cal.choose(g) for g in duration])
        use = (duration >= NEIGHBOUR_MIN_GAP_S) & (choice != "lane")
        if use.any():
            au, bu = a[use], b[use]
            frames, sf, ok = fill_neighbours(s1, p, s[:, p], au, bu, length=length)
            _, st, ok_t = fill_transfer(
                s1, p, s[:, p], has[:, p], au, bu,
                length=length, velocity_width=widths[0], vmax=widths[2], amax=widths[3],
                delay=cal.delay_frames,
            )  # fmt: skip
            _, which = gap_frames(au, bu)
            picked = choice[use][which]
            sf = np.where(picked == "blend", 0.5 * (sf + s1[frames, p]), sf)
            sf = np.where(picked == "transfer", st, sf)
            ok = np.where(picked == "transfer", ok_t, ok)
            s2[frames[ok], p] = sf[ok]
            source[frames[ok], p] = SOURCE_NEIGHBOURS
    return fill_ends_in_turn(
        s, s2, has, cal, frame_rate=fr, length=length, end_width=widths[1], min_end_s=MIN_END_S,
    )  # fmt: skip


def _estimate_paper(
    marker_set: MarkerSet,
    lane: Lane,
    options: EstimationOptions,
    alpha: FloatArray,
    sign: FloatArray,
) -> tuple[FloatArray, NDArray[np.int8], Skeleton, Calibration | None]:
    positions = marker_set.positions
    visible = marker_set.visible
    fr = marker_set.frame_rate
    n, n_part, n_mark, _ = positions.shape
    if (options.skeleton or "paper") == "paper":
        skeleton = _skeleton_paper(positions, marker_set.markers)
    else:
        skeleton = _skeleton_pairs(positions, alpha, marker_set.markers)
    if options.orientation == "lane":
        # One orientation per measurement: the lane direction at the marker.
        alpha_m = estimate_orientation(
            lane, positions.reshape(n, n_part * n_mark, 3), sign=np.repeat(sign, n_mark)
        ).reshape(n, n_part, n_mark)
    else:
        alpha_m = np.repeat(alpha[..., None], n_mark, axis=2)
    centres = positions - rotate_z(alpha_m, skeleton.offsets[None])
    has: NDArray[np.bool_] = np.asarray(visible.any(axis=2), dtype=bool)
    source = np.full((n, n_part), SOURCE_MARKERS, dtype=np.int8)
    long_gaps = []
    for p in range(n_part):
        a, b = find_gaps(has[:, p])
        frames, which = gap_frames(a, b)
        long = (b - a - 1) > options.long_gap_s * fr
        source[frames, p] = np.where(long[which], SOURCE_NEIGHBOURS, SOURCE_FIT)
        long_gaps.append((a[long], b[long]))
        idx = np.flatnonzero(has[:, p])
        if idx.size:
            source[: idx[0], p] = SOURCE_EXTRAPOLATED
            source[idx[-1] + 1 :, p] = SOURCE_EXTRAPOLATED
    fitted, _ = fit_paper(
        centres, visible, frame_rate=fr, t0_s=options.t0_s,
        n_coefficients=options.n_coefficients,
        min_samples_factor=options.min_samples_factor, max_window_s=options.max_window_s,
        mask=source != SOURCE_NEIGHBOURS,
    )  # fmt: skip
    # Too few measurements for any window (a participant seen on a few frames):
    # the mean of the marker-implied centres of the frame.
    unfit = has & ~np.isfinite(fitted[..., 0])
    if unfit.any():
        count = visible.sum(axis=2)[..., None]
        mean = np.where(visible[..., None], centres, 0.0).sum(axis=2) / np.maximum(count, 1)
        fitted[unfit] = mean[unfit]
    usable = np.isfinite(fitted[..., 0]) & (source != SOURCE_NEIGHBOURS)
    s, d, z = _lane_series(lane, fitted, usable, fr)
    frames_all = np.arange(n)
    s1 = s.copy()
    for p in range(n_part):
        ok = usable[:, p]
        if ok.any():
            s1[:, p] = np.interp(frames_all, frames_all[ok], s[ok, p])
            d[:, p] = np.interp(frames_all, frames_all[ok], d[ok, p])
            z[:, p] = np.interp(frames_all, frames_all[ok], z[ok, p])
    s2 = s1.copy()
    for p in range(n_part):
        a, b = long_gaps[p]
        if a.size:
            frames, sf, ok = fill_neighbours(s1, p, s1[:, p], a, b, length=lane.length)
            s2[frames[ok], p] = sf[ok]
    xy = lane.from_lane(s2, d)
    out = np.concatenate((xy, z[..., None]), axis=-1)
    # Where the local fit was made, keep it in Cartesian coordinates (as published).
    keep = usable
    out[keep] = fitted[keep]
    return out, source, skeleton, None
