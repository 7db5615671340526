"""Name each participant's markers H, L, R, N (paper section 3.2, "Labeling markers").

H is the highest marker; L and R are told apart by their lateral offset relative to the
walking direction (L on the left, whatever the direction and the lane shape); N is the
right-shoulder marker closer to the body's midline, R the outer one. Each participant
gets a small skeleton template (lateral offset and height of each role) estimated from
its own data, and fragments take roles so that one role is never held by two fragments
of a participant at once. Lateral offsets are taken relative to where the crowd walks
at each place along the lane (the real path departs from the fitted lane, most at the
ends of an oval), and a fragment's misfit across and along the lane counts only the
frames where another marker of its participant is seen. A fragment that starts where
another of its participant's fragments ended a moment before (the same marker, lost
for a few frames) is named with it: alone, the inner shoulder of a walker off the
usual path looks like another marker, its continuation does not (see
:mod:`crowdmocap.labeling.continuity`). Also here: splitting fragments whose samples
jump from one marker to another.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crowdmocap.data import Capture
from crowdmocap.labeling._tables import FloatArray, IntArray, SampleTable, circular_difference
from crowdmocap.labeling.assignment import ParticipantTracks, track_heading
from crowdmocap.labeling.continuity import continuations, reappearances
from crowdmocap.labeling.head_side import side_by_the_head
from crowdmocap.labeling.options import LabelingOptions
from crowdmocap.labeling.pair_distances import (
    co_visible_distances,
    duplicate_points,
    misfits_beside_markers,
    rename_by_pair_distances,
    second_points,
)
from crowdmocap.labeling.role_swaps import free_roles, swap_overlapping_chains

__all__ = ["Naming", "find_jumps", "name_markers", "split_jumps"]

#: Initial template (lateral offset to the left, height above the shoulders) per role
#: H, L, R, N.
#: :func:`~crowdmocap.labeling.head_side.side_by_the_head`: a misfit fragment within
#: this of the head's template height is read as the head; a shoulder seen with it
#: for this long is renamed when another role's offset from the head fits within
#: ``HEAD_SIDE_MATCH_M`` and its own misses by ``HEAD_SIDE_MISMATCH_M``.
HEAD_HEIGHT_MATCH_M = 0.06
HEAD_SIDE_OVERLAP_S = 0.1
HEAD_SIDE_MATCH_M = 0.08
HEAD_SIDE_MISMATCH_M = 0.15
#: Distances between markers seen together (:mod:`.pair_distances`): a pair missing
#: its roles' distance by ``PAIR_MISMATCH_M`` is checked, and a fragment renamed to a
#: role that fits every marker seen with it within ``PAIR_MATCH_M`` (R and N are
#: 7-8 cm apart, the other pairs 0.29-0.44 m on the project's replays).
PAIR_MISMATCH_M = 0.1
PAIR_MATCH_M = 0.05
#: Two fragments of a participant seen together closer than this (m) are one marker
#: and a ghost moving with it (no two markers of a body are: R and N 6-9 cm apart);
#: the shorter is left out of the naming.
SECOND_POINT_M = 0.035
#: The final pass gives a fragment a free role only at that role's level: within this
#: (m) of the role's height in the participant's template (a head stands 0.2-0.35 m
#: above the shoulders, N 1-3 cm above R).
ROLE_LEVEL_M = 0.12
INITIAL_TEMPLATE = np.array([[0.0, 0.2], [0.19, 0.0], [-0.2, 0.0], [-0.1, 0.02]])


def find_jumps(capture: Capture, options: LabelingOptions) -> IntArray:
    """Sample rows where a fragment's samples pass from one marker to another.

    At 120 Hz a walker's marker moves about 1 cm per frame, and that step changes by
    a fraction of a millimetre from one frame to the next. A step larger than
    ``jump_distance_m``, or one that differs by more than ``jump_change_m`` from both
    the step before and the step after (a jump to a marker close by, e.g. from ``N``
    to ``R``), means the point passed to another marker: the row after the step
    starts a new fragment. The limits scale with the frame period below 120 Hz.
    """
    samples = capture.samples
    n = samples.shape[0]
    if n < 2:
        return np.zeros(0, dtype=np.int64)
    scale = max(1.0, 120.0 / capture.frame_rate)
    # Squared step and squared change of step, one coordinate at a time (no
    # (n_samples, 3) temporaries); the change i is between steps i and i + 1.
    step2 = np.zeros(n - 1)
    change2 = np.zeros(max(n - 2, 0))
    for c in range(samples.shape[1]):
        delta = np.diff(samples[:, c])
        step2 += delta * delta
        change = np.diff(delta)
        change2 += change * change
        del delta, change
    limit = options.jump_distance_m * scale
    jump = step2 > limit * limit
    del step2
    if n >= 4:
        # Step i differs from step i - 1 (change i - 1) and from step i + 1 (change i),
        # samples i - 1 .. i + 2 of one fragment.
        limit = options.jump_change_m * scale**2
        odd = (change2[:-1] > limit * limit) & (change2[1:] > limit * limit)
        first = np.zeros(n + 1, dtype=bool)  # rows that start a fragment
        first[capture.fragment_offset[:-1]] = True
        odd &= ~(first[1:-3] | first[2:-2] | first[3:-1])
        jump[1:-1] |= odd
    cut = np.flatnonzero(jump) + 1
    starts = capture.fragment_offset[:-1]
    return cut[~np.isin(cut, starts)].astype(np.int64)


def split_jumps(capture: Capture, options: LabelingOptions) -> tuple[Capture, IntArray]:
    """Split fragments where their samples jump (see :func:`find_jumps`).

    Returns
    -------
    capture, parent
        The split capture (same sample rows, same order) and the input fragment of each
        new fragment.
    """
    cuts = find_jumps(capture, options)
    if cuts.size == 0:
        return capture, np.arange(capture.n_fragments, dtype=np.int64)
    return capture.split_fragments(cuts)


#: Weight of a sample seen alone (no other marker of its participant that frame)
#: relative to one seen with others, when a chain's evidence is pooled.
UNINFORMED_WEIGHT = 0.2


def _pooled_cost(
    cost: FloatArray,
    fit: FloatArray,
    w: FloatArray,
    w_inf: FloatArray,
    chain: IntArray,
) -> FloatArray:
    """Role costs of every fragment pooled over its chain, informed samples first.

    ``cost`` is each fragment's mean squared misfit per role over all its samples,
    ``fit * w`` its sum over the informed samples (``w_inf`` of the ``w``). The samples
    seen alone count :data:`UNINFORMED_WEIGHT` times as much as the informed ones (a
    fragment seen with others for 0.3 s and alone for 0.6 s, at the end of a trial
    where the body's level across the lane is guessed from seconds before, is named by
    the 0.3 s). A fragment without a chain is its own.
    """
    informed = fit * w[:, None]
    alone = np.maximum(cost * w[:, None] - informed, 0.0)
    evidence = informed + UNINFORMED_WEIGHT * alone
    weight = w_inf + UNINFORMED_WEIGHT * (w - w_inf)
    n = chain.size
    total = np.zeros((n, cost.shape[1]))
    np.add.at(total, chain, evidence)
    pooled = (
        total[chain] / np.maximum(np.bincount(chain, weight, minlength=n)[chain], 1e-12)[:, None]
    )
    return pooled


def _rows_of(capture: Capture, frags: IntArray) -> tuple[IntArray, IntArray]:
    """Sample rows of the fragments ``frags`` (in order) and the local fragment of each."""
    lengths = capture.fragment_length[frags]
    local = np.repeat(np.arange(frags.size), lengths)
    rows = (
        capture.fragment_offset[frags][local]
        + np.arange(local.size)
        - np.repeat(np.cumsum(lengths) - lengths, lengths)
    )
    return local, rows


#: Informed samples (seen with another marker of the participant) that make the name
#: of a fragment, or of its chain of continuations, known.
MIN_INFORMED_SAMPLES = 12


def _lone_role_counts(
    capture: Capture,
    table: SampleTable,
    frags: IntArray,
    chain: IntArray,
    role: IntArray,
    n_roles: int,
) -> IntArray:
    """Samples of each role seen alone, among the fragments whose name is known.

    ``role`` is the role of each of ``frags`` (-1 none), ``chain`` their chains; a
    sample is seen alone when no other sample of the participant shares its frame, and
    its name is known when its chain has :data:`MIN_INFORMED_SAMPLES` informed samples.
    """
    local, rows = _rows_of(capture, frags)
    frame = table.frame[rows]
    seen = np.bincount(frame, minlength=capture.n_frames)[frame]
    informed = np.bincount(chain[local], seen >= 2, minlength=frags.size)[chain]
    r = role[local]
    use = (seen == 1) & (informed[local] >= MIN_INFORMED_SAMPLES) & (r >= 0)
    return np.bincount(r[use], minlength=n_roles)


def lone_role_log_odds(counts: IntArray, *, max_ratio: float = 50.0) -> FloatArray:
    """How much less likely each role is than the likeliest to be the one seen alone.

    ``counts`` are the samples of each role seen alone among the markers whose name is
    known (see :func:`_lone_role_counts`), smoothed by one sample and 1 % of the total
    per role; the odds are capped at ``max_ratio``. Zeros when nothing is counted.
    """
    counts = np.asarray(counts, dtype=np.float64)
    total = counts.sum()
    if total <= 0:
        return np.zeros(counts.size)
    share = counts + 1.0 + 0.01 * total
    return np.log(np.minimum(share.max() / share, max_ratio))


#: Time (s) over which a walker's level across the lane departs from where it was:
#: its uncertainty is ``name_lone_level_sd_m * (1 - exp(-t / LEVEL_DRIFT_TIME_S))``
#: at ``t`` from the nearest frame where it is known (measured on the CroMa oval
#: replays: the centre moves by 1.3 / 5.3 / 6.8 cm median over 0.1 / 0.5 / 1 s).
LEVEL_DRIFT_TIME_S = 0.3


def _level_between_anchors(
    frame: IntArray, level: FloatArray, anchor: np.ndarray, at: IntArray, n_frames: int
) -> tuple[FloatArray, IntArray] | None:
    """The body's level at frames ``at``, from the nearest frames holding an anchor.

    ``level`` is each sample's estimate of the level (its position moved by its role's
    offset), ``anchor`` the samples trusted for it. The per-frame mean over anchors is
    interpolated linearly in time (held beyond the first and last); also returned, the
    frames from each of ``at`` to the nearest anchor frame. None without anchors.
    """
    count = np.bincount(frame[anchor], minlength=n_frames)
    frames = np.flatnonzero(count)
    if frames.size == 0:
        return None
    total = np.bincount(frame[anchor], level[anchor], minlength=n_frames)
    value = np.interp(at, frames, total[frames] / count[frames])
    k = np.searchsorted(frames, at)
    before = frames[np.maximum(k - 1, 0)]
    after = frames[np.minimum(k, frames.size - 1)]
    return value, np.minimum(np.abs(at - before), np.abs(after - at))


def _chains(previous: IntArray, start: IntArray) -> IntArray:
    """Chain id of every fragment (fragments linked by ``previous`` share one)."""
    chain = np.arange(previous.size, dtype=np.int64)
    for f in np.argsort(start, kind="stable").tolist():
        if previous[f] >= 0:
            chain[f] = chain[previous[f]]
    return chain


def _join_reappearances(
    chain: IntArray, taken_over: IntArray, distance: FloatArray, known: np.ndarray
) -> IntArray:
    """Chains ``chain`` joined across the times their walker is unseen.

    ``taken_over`` gives the fragment each fragment takes over from (-1 none; see
    :func:`~crowdmocap.labeling.continuity.reappearances`), ``distance`` how far apart
    the two ends are; ``known`` flags the chains named by their own informed samples.
    Joins are made closest first and never join two known chains: the place and height
    a walker reappears at only guess the marker, and a chain seen with other markers
    knows it (a right shoulder seen beside the left one, then alone, then hidden,
    reappearing 0.12 m from where the left shoulder is seen next, stays the right one).
    """
    n = chain.size
    root = np.arange(n, dtype=np.int64)
    is_known = np.asarray(known, dtype=bool).copy()

    def find(i: int) -> int:
        while root[i] != i:
            root[i] = root[root[i]]
            i = int(root[i])
        return i

    links = np.flatnonzero(taken_over >= 0)
    for f in links[np.argsort(distance[links], kind="stable")].tolist():
        a, b = find(int(chain[f])), find(int(chain[taken_over[f]]))
        if a == b or (is_known[a] and is_known[b]):
            continue
        root[b] = a
        is_known[a] |= is_known[b]
    return np.array([find(int(c)) for c in chain.tolist()], dtype=np.int64)


@dataclass(frozen=True)
class Naming:
    """Marker role of every fragment.

    Parameters
    ----------
    marker
        ``(n_fragments,)`` role index (0 H, 1 L, 2 R, 3 N), -1 when not named.
    cost
        Mean squared misfit to the participant's template for the role taken (m^2).
    conflict
        ``(n_fragments,)`` True for fragments that could take no free role.
    misfit
        ``(n_fragments,)`` True for fragments that fit no role of their participant's
        body (farther than ``name_max_misfit_m`` from every role, across and along the
        lane on the frames where another of its markers is seen): ghosts.
    template
        ``(n_participants, 4, 3)`` lateral offset, relative height and forward offset
        of each role.
    direction
        ``(n_participants,)`` +1 walking counter-clockwise (increasing s), -1 otherwise.
    """

    marker: IntArray
    cost: FloatArray
    conflict: np.ndarray
    misfit: np.ndarray
    template: FloatArray
    direction: FloatArray


def _window_difference(cum: FloatArray, half: int) -> FloatArray:
    """``cum[min(i + half + 1, n)] - cum[max(i - half, 0)]`` for every frame ``i``.

    ``cum`` is a ``(n + 1, k)`` cumulative sum starting at 0: the result is the sum over
    the window of ``2 half + 1`` frames centred on each frame, cut at the ends (slices,
    no gather).
    """
    n = cum.shape[0] - 1
    out = np.empty((n, cum.shape[1]))
    inner = max(0, n - half)  # frames whose window ends inside the trial
    out[:inner] = cum[half + 1 : half + 1 + inner]
    out[inner:] = cum[n]
    start = min(half, n)  # frames whose window starts at the first frame
    out[:start] -= cum[0]
    out[start:] -= cum[: n - start]
    return out


def _cumulative(x: FloatArray) -> FloatArray:
    """``(n + 1, k)`` cumulative sum of ``(n, k)`` ``x`` along axis 0, from 0."""
    cum = np.empty((x.shape[0] + 1, x.shape[1]))
    cum[0] = 0.0
    np.cumsum(x, axis=0, out=cum[1:])
    return cum


class _Windows:
    """Weighted moving means along axis 0 of ``(n_frames, k)`` arrays, any half-window.

    The cumulative sums are taken once; each window is then two shifted slices.
    """

    def __init__(self, values: FloatArray, weight: FloatArray) -> None:
        self.k = values.shape[1]
        self.cum = _cumulative(np.hstack((values * weight, weight)))

    def mean(self, half: int) -> tuple[FloatArray, FloatArray]:
        """Weighted mean (NaN without weight) and total weight in every frame's window."""
        sums = _window_difference(self.cum, half)
        total = sums[:, self.k :]
        mean = np.full(total.shape, np.nan)
        np.divide(sums[:, : self.k], np.maximum(total, 1e-12), out=mean, where=total > 0)
        return mean, total

    def overall(self) -> FloatArray:
        """The weighted mean over all frames (NaN without weight), on every frame."""
        total = self.cum[-1, self.k :]
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = np.where(total > 0, self.cum[-1, : self.k] / np.maximum(total, 1e-12), np.nan)
        return np.repeat(mean[None, :], self.cum.shape[0] - 1, axis=0)


def _window_sum(weight: FloatArray, half: int) -> FloatArray:
    """Moving sum along axis 0 of ``(n_frames, n)`` arrays (window 2h+1)."""
    return _window_difference(_cumulative(weight), half)


def _adaptive_centre(values: FloatArray, weight: FloatArray, halves: list[int]) -> FloatArray:
    """Weighted moving mean over the shortest window holding enough weight.

    Enough: as much weight as two markers seen on half the frames of the shortest
    window. Frames where even that window is short of weight (a stretch seen through
    one marker) take the level interpolated in time between the nearest frames that
    have it: a walker drifting across the lane is where it was a moment before, not
    at its mean of the seconds around. Columns without any such frame fall back on
    the longer windows of ``halves``.
    """
    need = 2.0 * (2 * halves[0] + 1) * 0.5
    sums = _Windows(values, weight)
    out = sums.mean(halves[-1])[0] if halves[-1] < values.shape[0] else sums.overall()
    for half in reversed(halves[1:-1]):
        mean, total = sums.mean(half)
        out = np.where((total >= need) & np.isfinite(mean), mean, out)
    short, total = sums.mean(halves[0])
    enough = (total >= need) & np.isfinite(short)
    out = np.where(enough, short, out)
    # A burst of frames showing two markers or more, too short for the window, still
    # says where the body is then (the markers' relative offsets): its own short mean.
    burst = sums.mean(max(1, halves[0] // 10))[0]
    own = ~enough & (weight >= 2.0) & np.isfinite(burst)
    short = np.where(own, burst, short)
    out = np.where(own, burst, out)
    enough |= own
    frames = np.arange(values.shape[0])
    for c in np.flatnonzero(enough.any(axis=0) & ~enough.all(axis=0)).tolist():
        ok = enough[:, c]
        out[~ok, c] = np.interp(frames[~ok], frames[ok], short[ok, c])
    return out


def _body_direction(capture: Capture, table: SampleTable, frags: IntArray) -> float:
    """Walking direction of one still participant from the shape of the body.

    On frames showing four markers, the highest is H; of the three shoulder markers L
    is the lone one, R and N sit side by side: the mean of their offsets across the
    lane lies on L's side of the median. L is on the left of the walking direction
    (``lat = -sign * (d - centre)`` positive), so the sign is minus that side.
    """
    if frags.size == 0:
        return 1.0
    rows = _rows_of(capture, frags)[1]
    frame = table.frame[rows]
    order = np.lexsort((-table.z[rows], frame))  # by frame, highest first
    rows, frame = rows[order], frame[order]
    first, count = np.unique(frame, return_index=True, return_counts=True)[1:]
    full = np.flatnonzero(count == 4)
    if full.size == 0:
        return 1.0
    block = first[full][:, None] + np.arange(1, 4)[None, :]  # the three below H
    d = table.d[rows[block]]
    side = np.sign(d.mean(axis=1) - np.median(d, axis=1))
    vote = float(np.sum(side))
    return -1.0 if vote > 0 else 1.0


def _direction(
    ptracks: ParticipantTracks,
    frame_rate: float,
    *,
    capture: Capture | None = None,
    table: SampleTable | None = None,
    frags_of: list[IntArray] | None = None,
    min_travel_m: float = 0.3,
) -> FloatArray:
    """+1 for participants whose centre moves to increasing s (most of the time).

    A participant who travels less than ``min_travel_m`` along the lane over the trial
    (standing still: the sign of its steps is noise) takes the crowd's direction (the
    majority of those who move); when nobody moves, the direction comes from its body
    (see :func:`_body_direction`).
    """
    s = ptracks.s
    n_p = s.shape[1]
    step = max(1, round(0.5 * frame_rate))
    if s.shape[0] <= step:
        return np.ones(n_p)
    ds = s[step:] - s[:-step]
    finite = np.isfinite(ds)
    forward = (finite & (ds > 0)).sum(axis=0)
    backward = (finite & (ds < 0)).sum(axis=0)
    out = np.where(forward >= backward, 1.0, -1.0)
    # Net travel along the lane over the trial, on measured frames.
    travel = np.zeros(n_p)
    for p in range(n_p):
        seen = np.flatnonzero(ptracks.measured[:, p] & np.isfinite(s[:, p]))
        if seen.size >= 2:
            travel[p] = abs(float(s[seen[-1], p] - s[seen[0], p]))
    still = travel < min_travel_m
    if not still.any():
        return out
    movers = ~still
    if movers.any():
        crowd = float(np.median(out[movers]))
        out[still] = 1.0 if crowd >= 0 else -1.0
        return out
    if capture is None or table is None or frags_of is None:
        return out
    for p in np.flatnonzero(still).tolist():
        out[p] = _body_direction(capture, table, frags_of[p])
    return out


def name_markers(
    capture: Capture,
    table: SampleTable,
    participant: IntArray,
    ptracks: ParticipantTracks,
    options: LabelingOptions,
    *,
    n_iterations: int = 3,
    n_roles: int = 4,
    force: np.ndarray | None = None,
    free_along: np.ndarray | None = None,
) -> Naming:
    """Name the markers of every participant.

    Parameters
    ----------
    capture
        The capture (lane frame).
    table
        Its sample table.
    participant
        ``(n_fragments,)`` participant of each fragment, -1 for none.
    ptracks
        Participant centre tracks.
    options
        Labeling options.
    n_iterations
        Rounds of (centre, roles, template) refinement.
    n_roles
        Number of marker roles (4: H, L, R, N).
    force
        ``(n_fragments,)`` True for fragments that take a role even when they fit none
        well (fragments placed by the user's overrides).
    free_along
        ``(n_fragments,)`` True for fragments whose offset along the lane from the
        participant's centre says nothing (placed by the order along the lane while
        the participant is seen nowhere near: its centre there is a guess): only
        their height and offset across the lane are read.
    """
    n_frag = capture.n_fragments
    n_p = ptracks.n_participants
    n_frames = capture.n_frames
    assigned_all = np.flatnonzero(participant >= 0)
    by_p_all = assigned_all[np.argsort(participant[assigned_all], kind="stable")]
    bounds_all = np.searchsorted(participant[by_p_all], np.arange(n_p + 1))
    direction = _direction(
        ptracks,
        capture.frame_rate,
        capture=capture,
        table=table,
        frags_of=[by_p_all[bounds_all[p] : bounds_all[p + 1]] for p in range(n_p)],
    )
    marker = np.full(n_frag, -1, dtype=np.int64)
    cost_out = np.full(n_frag, np.inf)
    conflict = np.zeros(n_frag, dtype=bool)
    template = np.zeros((n_p, n_roles, 3))
    template[:, :, :2] = INITIAL_TEMPLATE[:n_roles]
    misfit = np.zeros(n_frag, dtype=bool)
    keep_anyway = np.zeros(n_frag, dtype=bool) if force is None else np.asarray(force, bool)
    along = np.ones(n_frag) if free_along is None else np.where(free_along, 0.0, 1.0)
    assigned = np.flatnonzero(participant >= 0)
    if assigned.size == 0 or n_p == 0:
        return Naming(marker, cost_out, conflict, misfit, template, direction)
    half = max(1, round(options.name_centre_window_s * capture.frame_rate))
    halves = [
        half,
        max(half, round(options.name_centre_long_window_s * capture.frame_rate)),
        max(half, round(4 * options.name_centre_long_window_s * capture.frame_rate)),
        max(half, n_frames),
    ]
    lengths = capture.fragment_length
    # Template medians are taken on a thinned set of rows (every ``thin``-th).
    thin = max(1, int(lengths[assigned].sum()) // 200000)
    # Participants are named one at a time: every step is per participant, and the
    # per-sample temporaries stay the size of one participant's samples.
    by_p = assigned[np.argsort(participant[assigned], kind="stable")]
    bounds = np.searchsorted(participant[by_p], np.arange(n_p + 1))
    frags_of = [by_p[bounds[p] : bounds[p + 1]] for p in range(n_p)]
    # Second points on one marker (a ghost moving with it a few centimetres away) stay
    # out of the naming: named, they would pull the roles' templates (the user's stay).
    for p, frags in enumerate(frags_of):
        twin = second_points(
            capture, frags, lengths[frags].astype(np.float64), max_distance_m=SECOND_POINT_M
        )
        twin &= ~keep_anyway[frags]
        conflict[frags[twin]] = True
        frags_of[p] = frags[~twin]
    profile = _lateral_profile(capture, table, frags_of, options)
    lateral = table.d - profile[_profile_bin(table.s_wrapped, table.period, profile)]
    chains = []
    for frags in frags_of:
        previous = continuations(
            capture,
            frags,
            max_gap_s=options.name_continuity_gap_s,
            max_distance_m=options.name_continuity_distance_m,
        )
        taken_over, distance = reappearances(
            capture,
            frags,
            lateral,
            table.z,
            max_gap_s=options.name_reappear_gap_s,
            max_lateral_m=options.name_reappear_lateral_m,
            max_height_m=options.name_reappear_height_m,
        )
        chain = _chains(previous, capture.fragment_start[frags])
        local, rows = _rows_of(capture, frags)
        frame = table.frame[rows]
        informed = np.bincount(frame, minlength=n_frames)[frame] >= 2
        known = np.bincount(chain[local], informed, minlength=frags.size)
        chains.append(
            _join_reappearances(
                chain,
                np.where(previous >= 0, -1, taken_over),
                distance,
                known >= MIN_INFORMED_SAMPLES,
            )
        )
    del lateral
    # Twice: the second time across the lane relative to the crowd's path measured with
    # the markers named the first time (see _lateral_profile), and with the odds of
    # each marker being the one seen alone (see lone_role_log_odds).
    log_odds = np.zeros(n_roles)
    heading = track_heading(ptracks, capture.frame_rate)
    for round_ in range(2):
        for p, frags in enumerate(frags_of):
            if frags.size == 0:
                continue
            out = _name_participant(
                capture,
                table,
                frags,
                chains[p],
                ptracks.s[:, p],
                float(direction[p]),
                template[p],
                keep_anyway[frags],
                options,
                along=along[frags],
                profile=profile,
                lone_log_odds=log_odds,
                heading=heading[:, p],
                halves=halves,
                thin=thin,
                n_iterations=n_iterations,
            )
            marker[frags], cost_out[frags], conflict[frags], misfit[frags] = out
        if round_ == 0:
            profile = _lateral_profile(
                capture, table, frags_of, options, named=(marker, template, direction)
            )
            counts = sum(
                (
                    _lone_role_counts(capture, table, frags, chains[p], marker[frags], n_roles)
                    for p, frags in enumerate(frags_of)
                    if frags.size
                ),
                np.zeros(n_roles, dtype=np.int64),
            )
            log_odds = lone_role_log_odds(counts)

    return Naming(marker, cost_out, conflict, misfit, template, direction)


#: Half-window (s) over which the shoulder line's angle is averaged, how far (s) from
#: the frames that measure it the angle is held, and the least lateral separation (m)
#: of L and R that measures it (a body turned by more than 60 degrees is not read).
SHOULDER_HALF_WINDOW_S = 0.25
SHOULDER_REACH_S = 0.5
SHOULDER_MIN_SEPARATION_M = 0.2


def _turned(lat: FloatArray, fwd: FloatArray, angle: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Lateral and forward offsets read along a body turned by ``angle`` (rad)."""
    cos, sin = np.cos(angle), np.sin(angle)
    return fwd * sin + lat * cos, fwd * cos - lat * sin


def _shoulder_heading(
    frame_row: IntArray,
    role_row: IntArray,
    lat: FloatArray,
    fwd: FloatArray,
    n_frames: int,
    frame_rate: float,
) -> FloatArray | None:
    """Angle (rad) of a body's shoulder line on every frame, from its named L and R.

    ``(n_frames,)`` in the convention of :func:`_turned` (0: across the lane): from the
    frames that show both shoulders (at least :data:`SHOULDER_MIN_SEPARATION_M` apart
    across), averaged over :data:`SHOULDER_HALF_WINDOW_S` either side, interpolated
    between them and held :data:`SHOULDER_REACH_S` beyond; 0 farther away. None when
    fewer than ten frames measure it.
    """

    def mean_of(role: int, x: FloatArray) -> tuple[FloatArray, FloatArray]:
        sel = role_row == role
        count = np.bincount(frame_row[sel], minlength=n_frames).astype(np.float64)
        total = np.bincount(frame_row[sel], x[sel], minlength=n_frames)
        return total / np.maximum(count, 1.0), count

    lat_l, n_l = mean_of(1, lat)
    lat_r, n_r = mean_of(2, lat)
    fwd_l, _ = mean_of(1, fwd)
    fwd_r, _ = mean_of(2, fwd)
    across = lat_r - lat_l  # R is to the right: negative
    ok = (n_l > 0) & (n_r > 0) & (across < -SHOULDER_MIN_SEPARATION_M)
    if ok.sum() < 10:
        return None
    angle = np.where(ok, np.arctan((fwd_r - fwd_l) / np.where(ok, across, -1.0)), 0.0)
    half = max(1, round(SHOULDER_HALF_WINDOW_S * frame_rate))
    sums = _window_sum(np.column_stack((ok.astype(np.float64), angle)), half)
    measured = np.flatnonzero(sums[:, 0] > 0)
    mean = sums[measured, 1] / sums[measured, 0]
    out = np.interp(np.arange(n_frames), measured, mean)
    reach = round(SHOULDER_REACH_S * frame_rate)
    near = _window_sum(ok.astype(np.float64)[:, None], reach)[:, 0] > 0
    return np.where(near, out, 0.0)


def _profile_bin(s: FloatArray, period: float, profile: FloatArray) -> IntArray:
    n_bins = profile.size
    return np.minimum((np.mod(s, period) * (n_bins / period)).astype(np.int64), n_bins - 1)


def _lateral_profile(
    capture: Capture,
    table: SampleTable,
    frags_of: list[IntArray],
    options: LabelingOptions,
    *,
    named: tuple[IntArray, FloatArray, FloatArray] | None = None,
    bin_m: float = 0.25,
    min_samples: int = 40,
    max_spread_m: float = 0.25,
) -> FloatArray:
    """Where the crowd walks across the lane, by position along it.

    The mean ``d`` of the body centres on frames where a participant shows all its
    markers (their mean is the body centre, up to a constant), binned along the lane and
    smoothed; bins with too few samples are interpolated from their neighbours. The
    profile shrinks to 0 where the walkers' centres spread across the lane by
    ``max_spread_m`` or more (standard deviation; it is kept whole up to 0.1 m less).

    With ``named`` (each fragment's role, each participant's template and walking
    direction, from a first naming) the centres come from every frame showing two
    named markers or more, each marker moved by its role's lateral offset: at the ends
    of an oval, where the cameras rarely see all four markers of anyone, the profile
    is measured instead of interpolated.
    """
    period = table.period
    n_bins = max(1, int(period // bin_m))
    total = np.zeros(n_bins)
    square = np.zeros(n_bins)
    count = np.zeros(n_bins)
    for p, frags in enumerate(frags_of):
        if frags.size == 0:
            continue
        local, rows = _rows_of(capture, frags)
        frame = table.frame[rows]
        d_row = table.d[rows]
        if named is None:
            use = np.ones(rows.size, dtype=bool)
            least = options.max_markers
        else:
            marker, template, direction = named
            role = marker[frags][local]
            use = role >= 0
            d_row = d_row + direction[p] * template[p, np.maximum(role, 0), 0]
            least = 2
        seen = np.bincount(frame[use], minlength=capture.n_frames)
        centre = np.bincount(frame[use], d_row[use], minlength=capture.n_frames) / np.maximum(
            seen, 1
        )
        full = rows[use & (seen[frame] >= least)]
        b = _profile_bin(table.s_wrapped[full], period, total)
        d = centre[table.frame[full]]  # the body centre of the frame
        total += np.bincount(b, d, minlength=n_bins)
        square += np.bincount(b, d * d, minlength=n_bins)
        count += np.bincount(b, minlength=n_bins)
    for _ in range(2):  # circular [1, 2, 1] / 4 smoothing
        total = (np.roll(total, 1) + 2 * total + np.roll(total, -1)) / 4
        square = (np.roll(square, 1) + 2 * square + np.roll(square, -1)) / 4
        count = (np.roll(count, 1) + 2 * count + np.roll(count, -1)) / 4
    good = count >= min_samples / 4
    if not good.any():
        return np.zeros(n_bins)
    centres = np.arange(n_bins) + 0.5
    mean = total[good] / count[good]
    spread = np.sqrt(np.maximum(square[good] / count[good] - mean**2, 0.0))
    # Only where the walkers follow one path (a wide lane, people walking side by side
    # or overtaking: no common path, no profile).
    mean *= np.clip((max_spread_m - spread) / 0.1, 0.0, 1.0)
    return np.interp(centres, centres[good], mean, period=n_bins)


def _name_participant(
    capture: Capture,
    table: SampleTable,
    frags: IntArray,
    chain: IntArray,
    centre_s: FloatArray,
    sign: float,
    template: FloatArray,
    keep_anyway: np.ndarray,
    options: LabelingOptions,
    *,
    along: FloatArray,
    profile: FloatArray,
    lone_log_odds: FloatArray,
    heading: FloatArray,
    halves: list[int],
    thin: int,
    n_iterations: int,
) -> tuple[IntArray, FloatArray, np.ndarray, np.ndarray]:
    """Name the fragments ``frags`` of one participant (``template`` updated in place).

    ``chain`` gives each of ``frags`` its chain of continuations (one marker lost for a
    few frames at a time, or taken over after the walker was hidden): the fragments of
    a chain are judged on their pooled evidence, the frames where another marker is
    seen counting :data:`UNINFORMED_WEIGHT` ``**-1`` times more than the others. Chains
    never seen with another marker are read against the nearest frames where the
    body's level is known, and add ``2 sd^2 lone_log_odds`` (see
    :func:`lone_role_log_odds`; ``sd`` the level's uncertainty there). ``heading``
    is the participant's walking direction on every frame (see
    :func:`~crowdmocap.labeling.assignment.track_heading`): the offsets are read
    along the lane and along the walk, and each fragment and role takes the better
    reading (a body faces one or the other). ``along`` weighs each fragment's offset
    along the lane in its cost (0 where it says nothing, see ``free_along`` of
    :func:`name_markers`).

    Returns the role, cost, conflict and misfit of each of ``frags``.
    """
    n_roles = template.shape[0]
    n_frames = capture.n_frames
    n_local = frags.size
    lengths = capture.fragment_length[frags]
    starts = capture.fragment_start[frags]
    stops = capture.fragment_stop[frags]
    # Rows of the participant's samples (ascending), and their local fragment.
    local, rows = _rows_of(capture, frags)
    # The rows come fragment by fragment: per-fragment sums are sums of segments.
    present = lengths > 0
    segment = (np.cumsum(lengths) - lengths)[present]

    def per_fragment(columns: FloatArray) -> FloatArray:
        """``(k, n_local)`` sums over each fragment's rows of ``(k, n_rows)`` columns."""
        out = np.zeros((columns.shape[0], n_local))
        if segment.size:
            out[:, present] = np.add.reduceat(columns, segment, axis=1)
        return out

    frame_row = table.frame[rows]
    heading_row = heading[frame_row]
    z_row = table.z[rows]
    # Shoulder height: median height of the participant's samples.
    zr = z_row - np.median(z_row)
    del z_row
    # Forward offset from the participant's centre along the lane.
    fwd_raw = sign * circular_difference(table.s_wrapped[rows], centre_s[frame_row], table.period)
    fwd_raw = np.where(np.isfinite(fwd_raw), fwd_raw, 0.0)
    # Across the lane, relative to where the crowd walks at that place (the real path
    # departs from the fitted lane, most at the ends of an oval).
    d_row = table.d[rows] - profile[_profile_bin(table.s_wrapped[rows], table.period, profile)]
    # Initial centre across the lane: mean d of the markers seen, smoothed over time.
    est = d_row
    est_f = fwd_raw
    wgt = np.ones(rows.size)
    good = np.zeros(rows.size, dtype=bool)  # rows named (none yet)
    head = np.zeros(rows.size, dtype=bool)  # rows named H (known by their height)
    w = np.maximum(np.bincount(local, minlength=n_local).astype(np.float64), 1)
    # Per-fragment moments of the height (does not change between rounds).
    m_z = np.bincount(local, zr, minlength=n_local) / w
    q_z = np.bincount(local, zr * zr, minlength=n_local) / w
    # Frames seeing more markers locate the body centre better; a frame seeing one
    # marker says nothing about where the centre is relative to it (weight ~0).
    seen = np.bincount(frame_row, minlength=n_frames).astype(np.float64)
    # The misfit of a fragment across and along the lane is judged on the frames where
    # another marker of its participant is seen: alone (e.g. the inner shoulder at the
    # end of an oval, the others hidden), its offset from a centre estimated from other
    # times says little. Its height always counts.
    informed = seen[frame_row] >= 2
    w_inf = np.bincount(local, informed, minlength=n_local).astype(np.float64)
    w_inf_safe = np.maximum(w_inf, 1.0)
    share = (w_inf / w)[:, None]  # informed share of the fragment's samples
    seen = (np.maximum(seen - 1.0, 0.0) + 1e-6)[:, None]
    # Long fragments are rarely ghosts: they get a looser misfit limit.
    limit = np.where(
        lengths / capture.frame_rate >= options.name_long_fragment_s,
        (options.name_long_misfit_factor * options.name_max_misfit_m) ** 2,
        options.name_max_misfit_m**2,
    )
    alone_limit = (options.name_alone_misfit_factor * options.name_max_misfit_m) ** 2
    # Chains never seen with another marker: read against the level of the nearest
    # frames where the body is known (a marker seen with others, alone but in a chain
    # named with others, or the head, known by its height), and weighed against the
    # odds of each role being the one seen alone (see lone_role_log_odds) by how
    # uncertain that level is.
    chain_inf = np.bincount(chain, w_inf, minlength=n_local)[chain]
    lone_chain = chain_inf == 0
    lone_row = lone_chain[local]
    known_row = informed | (chain_inf[local] >= MIN_INFORMED_SAMPLES)
    lone_sd2 = np.full(n_local, options.name_lone_level_sd_m**2)
    marker = np.full(n_local, -1, dtype=np.int64)
    cost_out = np.full(n_local, np.inf)
    conflict = np.zeros(n_local, dtype=bool)
    misfit = np.zeros(n_local, dtype=bool)
    role_row = np.full(rows.size, -1, dtype=np.int64)  # the last round's roles
    for iteration in range(n_iterations):
        # The body centre across and along the lane (two columns, one weight).
        den = np.bincount(frame_row, wgt, minlength=n_frames)[:, None]
        num = np.column_stack(
            (
                np.bincount(frame_row, est * wgt, minlength=n_frames),
                np.bincount(frame_row, est_f * wgt, minlength=n_frames),
            )
        )
        weight = np.repeat(den * seen, 2, axis=1)
        centre = np.nan_to_num(_adaptive_centre(num / np.maximum(den, 1e-12), weight, halves))
        lat = -sign * (d_row - centre[frame_row, 0])
        fwd = fwd_raw - centre[frame_row, 1]
        del num, den, centre, weight
        if iteration > 0 and lone_row.any():
            near = _level_between_anchors(
                frame_row, est, good & (known_row | head), frame_row[lone_row], n_frames
            )
            if near is not None:
                lat[lone_row] = -sign * (d_row[lone_row] - near[0])
                drift = 1.0 - np.exp(-near[1] / (LEVEL_DRIFT_TIME_S * capture.frame_rate))
                sd2 = np.bincount(
                    chain[local[lone_row]], drift**2, minlength=n_local
                ) / np.maximum(np.bincount(chain[local[lone_row]], minlength=n_local), 1)
                lone_sd2 = options.name_lone_level_sd_m**2 * np.maximum(sd2[chain], 0.05)
        # The offsets read along the lane, along the walking direction and along the
        # shoulder line measured by the last round's L and R (a body faces the lane,
        # where it walks, or neither): each fragment and role takes the best reading.
        readings = [(lat, fwd), _turned(lat, fwd, heading_row)]
        if iteration > 0:
            body = _shoulder_heading(frame_row, role_row, lat, fwd, n_frames, capture.frame_rate)
            if body is not None:
                readings.append(_turned(lat, fwd, body[frame_row]))
        cost = np.full((n_local, n_roles), np.inf)
        fit = np.full((n_local, n_roles), np.inf)
        z_term = q_z[:, None] - 2 * template[None, :, 1] * m_z[:, None] + template[None, :, 1] ** 2
        for lat_x, fwd_x in readings:
            # Per fragment: mean and mean square of both offsets, over all its samples
            # and over its informed ones (the others zeroed).
            columns = np.empty((8, rows.size))
            columns[0], columns[1] = lat_x, fwd_x
            np.multiply(columns[:2], columns[:2], out=columns[2:4])
            columns[4:6] = 0.0
            np.copyto(columns[4:6], columns[:2], where=informed)
            np.multiply(columns[4:6], columns[:2], out=columns[6:8])
            sums = per_fragment(columns)
            del columns
            every, seen_with = sums[:4] / w, sums[4:] / w_inf_safe

            def square(moments: FloatArray, j: int, dim: int) -> FloatArray:
                """Mean squared distance of offset ``j`` (0 lat, 1 fwd) to each role's."""
                tt = template[None, :, dim]
                return moments[2 + j, :, None] - 2 * tt * moments[j, :, None] + tt**2

            # Across the lane, in height, along it.
            cost_x = square(every, 0, 0) + z_term + along[:, None] * square(every, 1, 2)
            fit_x = (
                share * (square(seen_with, 0, 0) + along[:, None] * square(seen_with, 1, 2))
                + z_term
            )
            cost = np.minimum(cost, np.maximum(cost_x, 0.0))
            fit = np.minimum(fit, np.maximum(fit_x, 0.0))
        del readings
        cost = _pooled_cost(cost, fit, w, w_inf, chain)
        # Even alone, a fragment far from every role (all frames counted) is no marker.
        fit = np.where(cost.min(axis=1, keepdims=True) >= alone_limit, np.inf, fit)
        # A fragment of a chain that fits one role well as a whole (pooled cost under
        # the limit) is no misfit while its own samples stay within
        # ``name_chain_misfit_factor`` times the limit of that role.
        pooled_role = np.argmin(cost, axis=1)
        pooled = cost[np.arange(n_local), pooled_role]
        own_fit = fit[np.arange(n_local), pooled_role]
        by_chain = (
            (np.bincount(chain, minlength=n_local)[chain] >= 2)
            & (pooled < limit)
            & (own_fit < options.name_chain_misfit_factor**2 * limit)
        )
        fit[by_chain, pooled_role[by_chain]] = np.minimum(own_fit, pooled)[by_chain]
        cost[lone_chain] += 2.0 * lone_sd2[lone_chain, None] * lone_log_odds
        marker[:] = -1
        conflict[:] = False
        misfit[:] = False
        if iteration < n_iterations - 1:
            # Refinement rounds: each fragment takes its best role.
            best = np.argmin(cost, axis=1)
            keep = np.ones(n_local, dtype=bool)
            if iteration > 0:
                keep &= fit[np.arange(n_local), best] < limit
            marker[keep] = best[keep]
        else:
            # Final round: one fragment per role at a time, longest (well fitting) first,
            # each in a free role at its level (a head is not a shoulder).
            occupied = np.zeros((n_roles, n_frames), dtype=bool)
            off_level = np.abs(m_z[:, None] - template[None, :, 1]) > ROLE_LEVEL_M
            fits = (fit.min(axis=1) < limit) | keep_anyway
            priority = np.where(fits, lengths, -1).astype(np.float64)
            priority[keep_anyway] = np.inf  # the user's fragments first
            for f in np.argsort(-priority, kind="stable").tolist():
                row = cost[f]
                if fit[f].min() >= limit[f] and not keep_anyway[f]:
                    misfit[f] = True
                    continue
                a, b = int(starts[f]), int(stops[f])
                for r in np.argsort(row).tolist():
                    if off_level[f, r] and not keep_anyway[f]:
                        continue  # a free role at another level (a fifth marker)
                    if not occupied[r, a:b].any():
                        occupied[r, a:b] = True
                        marker[f] = r
                        cost_out[f] = row[r]
                        break
                else:
                    conflict[f] = True
            # Two chains seen together exchange their roles when that fits better.
            marker = swap_overlapping_chains(
                marker,
                cost,
                chain,
                w_inf + UNINFORMED_WEIGHT * (w - w_inf),
                starts,
                stops,
            )
            if n_roles == 4 and conflict.any():
                # A fragment left without a role takes R or N when the fragments
                # holding it can take the other.
                marker = free_roles(
                    marker,
                    conflict,
                    cost,
                    (fit[:, 2:].min(axis=1) < limit) | keep_anyway,
                    w_inf + UNINFORMED_WEIGHT * (w - w_inf),
                    starts,
                    stops,
                )
                conflict &= marker < 0
            if n_roles == 4:
                # A head refused beside a shoulder chain named on the wrong side.
                head_like = np.abs(m_z - template[0, 1]) < HEAD_HEIGHT_MATCH_M
                overlap = max(2, round(HEAD_SIDE_OVERLAP_S * capture.frame_rate))
                marker, misfit = side_by_the_head(
                    marker, misfit, head_like, lat, chain, template,
                    starts, stops, min_overlap=overlap,
                    match_m=HEAD_SIDE_MATCH_M, mismatch_m=HEAD_SIDE_MISMATCH_M,
                    support=w_inf, min_chain_support=MIN_INFORMED_SAMPLES,
                )  # fmt: skip
                # A name whose distance to a marker seen with it misfits their roles.
                named_cost = np.take_along_axis(cost, np.maximum(marker, 0)[:, None], 1)[:, 0]
                pairs = co_visible_distances(capture, frags)
                marker = rename_by_pair_distances(
                    capture, frags, marker, template, w_inf, cost,
                    mismatch_m=PAIR_MISMATCH_M, match_m=PAIR_MATCH_M, interchangeable=(2, 3),
                    fitting=(marker >= 0) & (named_cost < limit), pairs=pairs,
                )  # fmt: skip
                # Two points on one marker, or a ghost beside a marker that no role fits:
                # the weaker is none of the body's.
                twin = duplicate_points(capture, frags, marker, template, w_inf, pairs=pairs)
                twin |= misfits_beside_markers(
                    capture, frags, marker, template, w_inf,
                    mismatch_m=PAIR_MISMATCH_M, interchangeable=(2, 3), pairs=pairs,
                )  # fmt: skip
                twin &= ~keep_anyway  # the user's fragments stay
                marker[twin] = -1
                conflict |= twin
            named = marker >= 0
            cost_out[named] = cost[named, marker[named]]
        role_row = marker[local]
        good = role_row >= 0
        # Template: median offsets of each role (enough samples only).
        sel = np.arange(0, rows.size, thin)
        sel = sel[good[sel]]
        roles_here = role_row[sel]
        offsets = np.column_stack((lat[sel], zr[sel], fwd[sel]))
        for r in range(n_roles):
            block = offsets[roles_here == r]
            if block.shape[0] >= 20:
                template[r] = np.median(block, axis=0)
        if n_roles == 4:
            # By definition R is the outer (more to the right) of the two right-shoulder
            # markers: a template that has them the other way round is relabelled.
            if template[2, 0] > template[3, 0]:
                template[[2, 3]] = template[[3, 2]]
                rn = (marker == 2) | (marker == 3)
                marker[rn] = 5 - marker[rn]
                role_row = marker[local]
            # R and N collapsed onto one another (a local minimum): pull them apart
            # around their mean, N towards the neck.
            if template[3, 0] - template[2, 0] < options.name_min_rn_separation_m:
                mid = 0.5 * (template[3, 0] + template[2, 0])
                half_gap = 0.5 * options.name_rn_reset_separation_m
                template[2, 0] = mid - half_gap
                template[3, 0] = mid + half_gap
        safe = np.maximum(role_row, 0)
        est = np.where(good, d_row + sign * template[safe, 0], d_row)
        est_f = np.where(good, fwd_raw - template[safe, 2], fwd_raw)
        wgt = good.astype(np.float64) + 1e-3
        head = role_row == 0
        del lat, fwd, safe
    return marker, cost_out, conflict, misfit
