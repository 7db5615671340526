"""The side of a shoulder read against the head seen with it.

A walker seen for seconds through one shoulder marker only is named by that
marker's offset across the lane from a level taken elsewhere in time, and walkers
drift across the lane: a left shoulder can pass for the inner right one (``N``).
The body centre built from that wrong name then lies 0.3 m to one side, and a head
seen meanwhile, 0.15 m off that centre, is refused as a misfit (real-oval replays:
a left shoulder named N for 4.4 s, the head seen with it for 0.64 s dropped, worst
error 0.34 m). But the head sits on the body's midline: the shoulder's offset across
the lane from the head, on the frames both are seen, is the shoulder's offset in
the body whatever the level, and tells ``L`` from ``R`` or ``N`` by 0.3 m.
"""

from __future__ import annotations

import numpy as np

from crowdmocap.labeling._tables import FloatArray, IntArray

__all__ = ["side_by_the_head"]

#: Roles: head, left, right (outer), right (inner).
HEAD = 0
SHOULDERS = (1, 2, 3)
#: Fragments holding the role a shoulder takes give it up when they hold at most this
#: share of its samples together.
MAX_HOLDER_SHARE = 0.25


def _holders(
    marker: IntArray, starts: IntArray, stops: IntArray, who: IntArray, role: int
) -> IntArray:
    """Fragments outside ``who`` holding ``role`` while one of ``who`` is seen."""
    others = np.flatnonzero(marker == role)
    others = others[~np.isin(others, who)]
    overlap = (starts[others][:, None] < stops[who][None, :]) & (
        stops[others][:, None] > starts[who][None, :]
    )
    return others[overlap.any(axis=1)]


def side_by_the_head(
    marker: IntArray,
    misfit: np.ndarray,
    head_like: np.ndarray,
    lat: FloatArray,
    chain: IntArray,
    template: FloatArray,
    starts: IntArray,
    stops: IntArray,
    *,
    min_overlap: int,
    match_m: float,
    mismatch_m: float,
    support: FloatArray | None = None,
    min_chain_support: float = np.inf,
) -> tuple[IntArray, np.ndarray]:
    """Rename the shoulder chains a misfit head contradicts, and name the head.

    For every fragment refused as a misfit at head height (``head_like``), each
    shoulder fragment seen with it on ``min_overlap`` frames or more is read against
    it: the median of the shoulder's offset across the lane minus the head's, per
    frame, against each shoulder role's template offset minus the head's. When
    another role fits within ``match_m`` and the role held misses by ``mismatch_m``
    or more, the shoulder's chain takes that role (or, where other fragments hold it
    meanwhile, the shoulder fragment alone); fragments holding it meanwhile give it up
    (and are misfits) when they hold :data:`MAX_HOLDER_SHARE` of its samples or less.
    The fragment alone is not renamed against the rest of its chain when that rest is
    named by ``min_chain_support`` samples of ``support`` or more (seen with other
    markers): a marker continuing one seen beside the body's other markers keeps its
    name against a misfit at head height (a ghost) seen with it for a moment.
    When then every shoulder seen with the head fits, the head is named. A misfit
    seen for ``min_overlap`` frames or more with a fragment named ``H`` is left alone:
    a body has one head, and the named one is the witness.

    Parameters
    ----------
    marker, misfit
        ``(k,)`` role (-1 none) and misfit flag of one participant's fragments.
    head_like
        ``(k,)`` True for fragments at the head's height.
    lat
        ``(n_rows,)`` offset across the lane of each sample from the body centre
        (the rows fragment by fragment, each on consecutive frames).
    chain
        ``(k,)`` chain of each fragment (fragments continuing one another).
    template
        ``(n_roles, 3)`` the participant's offsets (across, height, along) per role.
    starts, stops
        ``(k,)`` first frame and one past the last.
    min_overlap, match_m, mismatch_m
        See above.
    support, min_chain_support
        ``(k,)`` samples of each fragment seen with other markers, and the support the
        rest of a chain needs to keep a fragment's name (None: no such check).

    Returns
    -------
    marker, misfit
        Updated copies.
    """
    marker = marker.copy()
    misfit = misfit.copy()
    heads = np.flatnonzero(misfit & head_like)
    if heads.size == 0:
        return marker, misfit
    # A fragment's samples lie on consecutive frames: rows are offsets from its start.
    lengths = stops - starts
    begin = np.concatenate(([0], np.cumsum(lengths)))
    expected = template[list(SHOULDERS), 0] - template[HEAD, 0]
    chain_support = (
        np.zeros(marker.size)
        if support is None
        else np.bincount(chain, support, minlength=chain.max() + 1)[chain] - support
    )
    for f in heads.tolist():
        # A body has one head: a head named meanwhile is the witness, and the misfit
        # beside it (a ghost, or a neighbour's head) says nothing of the shoulders.
        named = np.flatnonzero(marker == HEAD)
        common = np.minimum(stops[named], stops[f]) - np.maximum(starts[named], starts[f])
        if (common >= min_overlap).any():
            continue
        seen_with = np.flatnonzero(
            np.isin(marker, SHOULDERS) & (starts < stops[f]) & (stops > starts[f])
        )
        fits = []
        for g in seen_with.tolist():
            lo, hi = max(starts[f], starts[g]), min(stops[f], stops[g])
            if hi - lo < min_overlap:
                continue
            at_g = lat[begin[g] + lo - starts[g] : begin[g] + hi - starts[g]]
            at_f = lat[begin[f] + lo - starts[f] : begin[f] + hi - starts[f]]
            offset = float(np.median(at_g - at_f))
            miss = np.abs(offset - expected)
            held = SHOULDERS.index(int(marker[g]))
            best = int(np.argmin(miss))
            if best != held and miss[best] <= match_m and miss[held] >= mismatch_m:
                role = SHOULDERS[best]
                # The whole chain, or else the fragment seen with the head alone (not
                # when the rest of its chain was named beside other markers); short
                # fragments holding the role meanwhile (a quarter of its samples at
                # most, together) give it up.
                whole = np.flatnonzero(chain == chain[g])
                alone = [] if chain_support[g] >= min_chain_support else [np.array([g])]
                for members in [whole, *alone]:
                    holders = _holders(marker, starts, stops, members, role)
                    if lengths[holders].sum() <= MAX_HOLDER_SHARE * lengths[members].sum():
                        marker[holders] = -1
                        misfit[holders] = True
                        marker[members] = role
                        held = best
                        break
            fits.append(miss[held] <= match_m)
        if fits and all(fits) and _holders(marker, starts, stops, np.array([f]), HEAD).size == 0:
            marker[f] = HEAD
            misfit[f] = False
    return marker, misfit
