"""Roles checked against the distances between markers seen together.

Two markers of one body keep their distance whichever way it faces: the two right
shoulder markers R and N are 7-8 cm apart, a shoulder and the head or the other
shoulder 0.3-0.4 m. A shoulder seen alone for a while as its walker steps across the
lane (0.25 m in a second in the dense real-oval trials) is easily named on the wrong
side from its offset across the lane; the few frames it shares with another marker of
the body say which it is. :func:`rename_by_pair_distances` renames a fragment whose
distance to a marker seen with it does not fit their two roles when another, free role
fits all the markers it is seen with.
"""

from __future__ import annotations

import numpy as np

from crowdmocap.data import Capture
from crowdmocap.labeling._tables import FloatArray, IntArray

#: What :func:`co_visible_distances` returns.
Pairs = tuple[IntArray, IntArray, FloatArray, IntArray, FloatArray]

__all__ = [
    "Pairs",
    "co_visible_distances",
    "duplicate_points",
    "misfits_beside_markers",
    "rename_by_pair_distances",
    "second_points",
]

#: Two named fragments seen together closer than this share of the two closest roles'
#: distance (R and N, 7-8 cm apart) are two points on one marker.
DUPLICATE_SHARE = 0.5


def co_visible_distances(
    capture: Capture, frags: IntArray, *, max_frames: int = 16
) -> tuple[IntArray, IntArray, FloatArray, IntArray, FloatArray]:
    """Every pair of ``frags`` seen on a common frame, with their mean 3-D distance.

    The mean is taken over at most ``max_frames`` of the common frames, evenly spread.

    Returns
    -------
    a, b
        Local indices (into ``frags``) of the two fragments, ``a < b``.
    distance
        Mean distance (m) over (up to ``max_frames`` of) the common frames.
    n_common
        Number of common frames.
    spread
        Largest minus smallest distance over those frames (0 for a rigid pair).
    """
    start = capture.fragment_start[frags]
    stop = capture.fragment_stop[frags]
    k = frags.size
    if k < 2:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty, np.zeros(0), empty, np.zeros(0)
    # Fragments sorted by start: the partners of i start before i stops.
    order = np.argsort(start, kind="stable")
    s_sorted = start[order]
    last = np.searchsorted(s_sorted, stop[order], side="left")  # exclusive
    first = np.arange(k) + 1
    counts = np.maximum(last - first, 0)
    i = np.repeat(np.arange(k), counts)
    j = np.repeat(first, counts) + (
        np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    )
    a, b = order[i], order[j]
    lo = np.maximum(start[a], start[b])
    hi = np.minimum(stop[a], stop[b])
    keep = hi > lo
    a, b, lo, hi = a[keep], b[keep], lo[keep], hi[keep]
    n_common = (hi - lo).astype(np.int64)
    if a.size == 0:
        return a, b, np.zeros(0), n_common, np.zeros(0)
    # A body's distances barely change: up to ``max_frames`` common frames, evenly
    # spread, give the mean.
    n_used = np.minimum(n_common, max_frames)
    pair = np.repeat(np.arange(a.size), n_used)
    rank = np.arange(n_used.sum()) - np.repeat(np.cumsum(n_used) - n_used, n_used)
    frame = np.repeat(lo, n_used) + rank * np.repeat(n_common, n_used) // np.repeat(n_used, n_used)
    head = capture.fragment_offset[frags]
    rows_a = head[a][pair] + frame - start[a][pair]
    rows_b = head[b][pair] + frame - start[b][pair]
    dist = np.linalg.norm(capture.samples[rows_a] - capture.samples[rows_b], axis=1)
    mean = np.bincount(pair, dist, minlength=a.size) / n_used
    swap = a > b
    a, b = np.where(swap, b, a), np.where(swap, a, b)
    high = np.full(a.size, -np.inf)
    low = np.full(a.size, np.inf)
    np.maximum.at(high, pair, dist)
    np.minimum.at(low, pair, dist)
    return a.astype(np.int64), b.astype(np.int64), mean, n_common, high - low


def second_points(
    capture: Capture,
    frags: IntArray,
    support: FloatArray,
    *,
    max_distance_m: float,
    candidates: np.ndarray | None = None,
    pairs: Pairs | None = None,
) -> np.ndarray:
    """The weaker of every two fragments seen together closer than ``max_distance_m``.

    A ghost moving with a marker a few centimetres from it (a second point the
    cameras make of one marker) is seen with it all its life. Of two fragments
    (both ``candidates``, default all) whose mean distance on their common frames is
    under ``max_distance_m``, the one with less ``support`` (then the shorter) is
    flagged.

    Parameters
    ----------
    capture
        The capture.
    frags
        ``(k,)`` one participant's fragments.
    support
        ``(k,)`` how much evidence each rests on.
    max_distance_m
        Closest two markers of one body may be.
    candidates
        ``(k,)`` fragments that may be judged.
    pairs
        :func:`co_visible_distances` of ``frags``, if known.

    Returns
    -------
    numpy.ndarray
        ``(k,)`` True for the second points.
    """
    out = np.zeros(frags.size, dtype=bool)
    a, b, dist, _, _ = pairs if pairs is not None else co_visible_distances(capture, frags)
    twin = dist < max_distance_m
    if candidates is not None:
        twin &= candidates[a] & candidates[b]
    a, b = a[twin], b[twin]
    length = capture.fragment_length[frags]
    b_weaker = (support[b] < support[a]) | ((support[b] == support[a]) & (length[b] < length[a]))
    out[np.where(b_weaker, b, a)] = True
    return out


def duplicate_points(
    capture: Capture,
    frags: IntArray,
    marker: IntArray,
    template: FloatArray,
    support: FloatArray,
    *,
    share: float = DUPLICATE_SHARE,
    pairs: Pairs | None = None,
) -> np.ndarray:
    """Named fragments seen beside another named one closer than two roles are.

    No two markers of a body are closer than the two closest roles of ``template``
    (R and N): :func:`second_points` with ``share`` times that distance, among the
    named fragments.

    Parameters
    ----------
    capture, frags, support, pairs
        As :func:`second_points`.
    marker
        ``(k,)`` their roles (-1 for none).
    template
        ``(n_roles, 3)`` the participant's template (see
        :func:`rename_by_pair_distances`).
    share
        Share of the two closest roles' distance under which two fragments are one
        marker.

    Returns
    -------
    numpy.ndarray
        ``(k,)`` True for the fragments that are a second point on a marker.
    """
    n_roles = template.shape[0]
    if n_roles < 2:
        return np.zeros(frags.size, dtype=bool)
    between = np.linalg.norm(template[:, None, :] - template[None, :, :], axis=-1)
    closest = float(between[~np.eye(n_roles, dtype=bool)].min())
    return second_points(
        capture, frags, support, max_distance_m=share * closest, candidates=marker >= 0,
        pairs=pairs,
    )  # fmt: skip


def misfits_beside_markers(
    capture: Capture,
    frags: IntArray,
    marker: IntArray,
    template: FloatArray,
    support: FloatArray,
    *,
    mismatch_m: float,
    min_common: int = 2,
    min_support: float = 24,
    interchangeable: tuple[int, int] | None = None,
    pairs: Pairs | None = None,
) -> np.ndarray:
    """Weak names whose distance to a well-supported marker seen with them misfits.

    What :func:`rename_by_pair_distances` leaves: a pair of named fragments seen
    together on ``min_common`` frames or more whose distance misses their roles' by
    more than ``mismatch_m``, one name resting on ``min_support`` or more of
    ``support`` apart from the pair's common frames and the other on none, the
    stronger fitting every other marker seen with it (one at least). The weaker name
    fitted no free role and says nothing but where it is beside the other: it is a
    ghost moving beside a marker of the body (the naming's final pass gives such a
    point a free role, an L a few centimetres from R), and no marker of the body.
    Where the body's names are wrong (mirrored after a long gap), the stronger name
    misfits other markers too and nothing is judged.

    Parameters
    ----------
    capture, frags, marker, template, support, mismatch_m, min_common, min_support
        As :func:`rename_by_pair_distances`.
    interchangeable
        Two roles that the check does not tell apart (R and N).
    pairs
        :func:`co_visible_distances` of ``frags``, if known.

    Returns
    -------
    numpy.ndarray
        ``(k,)`` True for the weaker names of such pairs.
    """
    out = np.zeros(frags.size, dtype=bool)
    a, b, dist, n_common, _ = pairs if pairs is not None else co_visible_distances(capture, frags)
    named = (marker[a] >= 0) & (marker[b] >= 0) & (n_common >= min_common)
    a, b, dist, n_common = a[named], b[named], dist[named], n_common[named]
    if a.size == 0:
        return out
    allowed = _role_distances(template, interchangeable)
    bad = np.abs(dist[:, None] - allowed[marker[a], marker[b]]).min(axis=1) > mismatch_m
    k = frags.size
    n_bad = np.bincount(a[bad], minlength=k) + np.bincount(b[bad], minlength=k)
    n_good = np.bincount(a[~bad], minlength=k) + np.bincount(b[~bad], minlength=k)
    own_a, own_b = support[a] - n_common, support[b] - n_common
    weaker = np.where(own_a < own_b, a, b)
    stronger = np.where(own_a < own_b, b, a)
    weak = (
        bad
        & (np.maximum(own_a, own_b) >= min_support)
        & (np.minimum(own_a, own_b) <= 0)
        & (n_bad[stronger] == 1)
        & (n_good[stronger] >= 1)
    )
    out[weaker[weak]] = True
    return out


def _role_distances(template: FloatArray, interchangeable: tuple[int, int] | None) -> FloatArray:
    """``(n_roles, n_roles, 4)`` the distances two fragments named so may have.

    The template's distance between the two roles, or with interchangeable roles any
    of the distances between the two pairs of roles they may be (never a role with
    itself); padded with inf.
    """
    n_roles = template.shape[0]
    between = np.linalg.norm(template[:, None, :] - template[None, :, :], axis=-1)
    kinds = [[r] for r in range(n_roles)]
    if interchangeable is not None:
        r, n = interchangeable
        kinds[r] = kinds[n] = [r, n]
    out = np.full((n_roles, n_roles, 4), np.inf)
    for x in range(n_roles):
        for y in range(n_roles):
            values = [between[i, j] for i in kinds[x] for j in kinds[y] if i != j]
            out[x, y, : len(values)] = values
    return out


def rename_by_pair_distances(
    capture: Capture,
    frags: IntArray,
    marker: IntArray,
    template: FloatArray,
    support: FloatArray,
    cost: FloatArray,
    *,
    mismatch_m: float,
    match_m: float,
    min_common: int = 2,
    min_support: float = 24,
    min_common_alone: int = 3,
    rigid_m: float = 0.02,
    interchangeable: tuple[int, int] | None = None,
    fitting: np.ndarray | None = None,
    pairs: Pairs | None = None,
) -> IntArray:
    """Rename fragments whose distance to a marker seen with them misfits their roles.

    A pair of named fragments seen together whose mean distance differs from the
    distance of their roles in ``template`` by more than ``mismatch_m`` holds a
    misnamed fragment when they share ``min_common`` frames or more. The one of the two
    with less ``support`` (apart from those frames; at most half the other's, which
    must be ``min_support`` or more) takes the cheapest
    (``cost``) of the other roles that no other fragment holds over its span and that
    fit (within ``match_m``) every named fragment seen with it; if none does, both
    keep their names (the weaker may be a ghost beside a marker, whose name must not
    move the marker's; :func:`misfits_beside_markers` then judges it). Two lone names
    with no support apart from each other, seen together at a rigid distance, are
    mended when exactly one can be (see ``min_common_alone``), except a name that
    ``fitting`` says fits its marker's place on the body: a ghost beside a lone marker
    for a few frames, at the distance of two roles, must not rename a marker whose
    name fits. Roles ``interchangeable`` (R and N, 7-8 cm apart) are taken for either:
    a misfit between them is no reason, nor is one of them a remedy for the other.

    Parameters
    ----------
    capture
        The capture.
    frags
        ``(k,)`` the participant's fragments.
    marker
        ``(k,)`` their roles (-1 for none).
    template
        ``(n_roles, 3)`` the participant's template: lateral offset, height, forward
        offset of each role (the distances between its rows are the body's).
    support
        ``(k,)`` how much evidence each name rests on (e.g. samples seen with other
        markers): the weaker name gives way.
    cost
        ``(k, n_roles)`` the naming's cost of each role (height and offsets): of the
        roles that fit the distances, the cheapest is taken (the head and a shoulder
        are both 0.3 m from the other shoulder; their heights differ).
    mismatch_m, match_m
        How far a distance may miss its roles' before a pair is checked, and how close
        a new role must fit.
    min_common, min_support
        Frames a pair must share, and the support the stronger name needs.
    min_common_alone, rigid_m
        Frames a pair must share, and how little its distance may vary meanwhile (two
        markers of one body keep it, a ghost standing beside a walking marker does
        not), to be mended when neither name has support apart from the pair: then
        the one of the two that can be renamed is, if only one can.
    interchangeable
        Two roles that a pair check does not tell apart.
    fitting
        ``(k,)`` True where a fragment's name fits its offsets and height within the
        naming's misfit limit; such a name is kept when neither name of a pair has
        support apart from the pair. None: every name may be mended.
    pairs
        :func:`co_visible_distances` of ``frags``, if known.

    Returns
    -------
    IntArray
        ``(k,)`` the roles, renamed where the distances say so.
    """
    marker = marker.copy()
    a, b, dist, n_common, spread = (
        pairs if pairs is not None else co_visible_distances(capture, frags)
    )
    named = (marker[a] >= 0) & (marker[b] >= 0)
    a, b, n_common = a[named], b[named], n_common[named]
    dist, spread = dist[named], spread[named]
    if a.size == 0:
        return marker
    allowed = _role_distances(template, interchangeable)
    n_roles = template.shape[0]
    kin = np.eye(n_roles, dtype=bool)
    if interchangeable is not None:
        r, n = interchangeable
        kin[r, n] = kin[n, r] = True
    starts = capture.fragment_start[frags]
    stops = capture.fragment_stop[frags]

    def miss(d: FloatArray, role_f: IntArray | int, role_g: IntArray) -> FloatArray:
        """How far each distance is from the nearest one the two roles allow."""
        return np.abs(np.asarray(d)[..., None] - allowed[role_f, role_g]).min(axis=-1)

    def _free_fit(f: int) -> int:
        """The cheapest free role of ``f`` fitting every marker seen with it, or -1."""
        mates = np.concatenate((b[a == f], a[b == f]))
        d_mates = np.concatenate((dist[a == f], dist[b == f]))
        held = (marker >= 0) & (starts < stops[f]) & (stops > starts[f])
        held[f] = False
        taken = np.zeros(n_roles, dtype=bool)
        taken[marker[held]] = True
        errors = np.array(
            [
                np.inf
                if taken[role] or kin[role, marker[f]]
                else float(miss(d_mates, role, marker[mates]).max())
                for role in range(n_roles)
            ]
        )
        fits = errors < match_m
        return int(np.argmin(np.where(fits, cost[f], np.inf))) if fits.any() else -1

    for p in np.flatnonzero(miss(dist, marker[a], marker[b]) > mismatch_m).tolist():
        fa, fb = int(a[p]), int(b[p])
        if miss(dist[p : p + 1], marker[fa], marker[[fb]])[0] <= mismatch_m:
            continue  # mended by an earlier rename
        # Only the weaker name gives way, and only to a clearly stronger one (its
        # support apart from the pair's common frames): a ghost named beside a marker
        # must not rename the marker. With neither name supported apart from the pair,
        # a rigid pair seen together ``min_common_alone`` frames or more (a body, not a
        # ghost beside a marker) is mended when exactly one of the two can be.
        own = support[[fa, fb]] - n_common[p]
        if n_common[p] < min_common:
            continue
        if own.max() >= min_support and own.min() <= own.max() / 2:
            tried = [fa if own[0] < own[1] else fb]
        elif own.max() <= 0 and n_common[p] >= min_common_alone and spread[p] < rigid_m:
            tried = [f for f in (fa, fb) if fitting is None or not fitting[f]]
        else:
            continue
        renames = [(f, role) for f in tried if (role := _free_fit(f)) >= 0]
        if len(renames) == 1:
            marker[renames[0][0]] = renames[0][1]
    return marker
