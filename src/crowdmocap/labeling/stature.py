"""The head height of each group: the stature that tells two walkers apart.

Two walkers next to one another in a jam, both hidden for seconds, reappear at
places along the lane that fit either one: the linking's costs (the lane distance
the walkers would need to cover) tie. Their statures rarely do: the head marker of
one walker stays at one height within millimetres while it walks (a standard
deviation of 5 mm between the head fragments of one simulated walker; 3-9 mm between
half-second medians of the head markers of four real walking trials in
``../shared/data/c3d``, 23 mm on a fifth), while the statures of a crowd spread by
7 cm (standard deviation of the 24-person CroMa file's walkers).
:func:`group_head_heights` reads the head's height of every group that shows its
head above its shoulders; :func:`height_penalty` turns the difference of two groups'
heads into a link cost.

A walker's shoulders stay at one height too, and most groups show no head: a lone
shoulder, or a turned torso's two shoulders grouped apart. Each group's main level
(:func:`group_levels`) is compared as well (:func:`level_penalty`). On a walk-facing
24-person circle (seed 31) the true link candidates' levels differed by 1.5 cm at most
on 99 % of them, the others by 4.5 cm in the median (61 % of them by more than 3 cm).
A level alone may be a head's: a group that does not show its head above its
shoulders is read either way.
"""

from __future__ import annotations

import numpy as np

from crowdmocap.data import Capture
from crowdmocap.labeling._tables import FloatArray, IntArray, SampleTable, fragment_mean

__all__ = [
    "HEAD_RISE_M",
    "LEVEL_M",
    "MAX_HEIGHT_COST_M",
    "MIN_HEAD_S",
    "group_head_heights",
    "group_levels",
    "group_statures",
    "height_penalty",
    "level_penalty",
]

#: A head stands this far above the group's main level (its shoulders) ...
HEAD_RISE_M = (0.15, 0.45)
#: ... which a fragment of the group must show (within this) ...
LEVEL_M = 0.05
#: ... and the head is seen for this long (seconds) at least.
MIN_HEAD_S = 0.2
#: Largest link cost (m) a height difference adds (as much as one neighbour passed in
#: single file): a ghost taken for a head must not forbid a link.
MAX_HEIGHT_COST_M = 0.5


def group_head_heights(
    capture: Capture, table: SampleTable, group: IntArray, n_groups: int
) -> FloatArray:
    """Height of each group's head (NaN where the group does not show it).

    A group's main level is the sample-weighted median height of its fragments (the
    shoulders: three of a body's four markers); its head is the sample-weighted mean
    height of the fragments :data:`HEAD_RISE_M` above it, when they hold
    :data:`MIN_HEAD_S` of samples and a fragment lies within :data:`LEVEL_M` of the
    main level. A group showing one level only (the head alone, or shoulders only)
    gets NaN: its level alone does not say which marker it is.

    Parameters
    ----------
    capture
        The capture (its fragments).
    table
        Its samples in lane coordinates (``z`` above the aligned floor).
    group
        ``(n_fragments,)`` group of each fragment, -1 for none.
    n_groups
        Number of groups.

    Returns
    -------
    FloatArray
        ``(n_groups,)`` head heights (m).
    """
    return group_statures(capture, table, group, n_groups)[0]


def group_statures(
    capture: Capture, table: SampleTable, group: IntArray, n_groups: int
) -> tuple[FloatArray, FloatArray]:
    """Head height and main level of every group, from one pass over its fragments.

    ``(head_z, level)``: :func:`group_head_heights` and :func:`group_levels` at once
    (arguments as there).
    """
    out = np.full(n_groups, np.nan)
    main, (g, z, w) = _main_levels(capture, table, group, n_groups)
    if g.size == 0:
        return out, main
    rise = z - main[g]
    head = (rise > HEAD_RISE_M[0]) & (rise < HEAD_RISE_M[1])
    level = np.abs(rise) < LEVEL_M
    head_w = np.bincount(g, w * head, minlength=n_groups)
    head_z = np.bincount(g, w * z * head, minlength=n_groups)
    shows_level = np.bincount(g, level, minlength=n_groups) > 0
    ok = (head_w >= MIN_HEAD_S * capture.frame_rate) & shows_level
    out[ok] = head_z[ok] / head_w[ok]
    return out, main


def _main_levels(
    capture: Capture, table: SampleTable, group: IntArray, n_groups: int
) -> tuple[FloatArray, tuple[IntArray, FloatArray, FloatArray]]:
    """Each group's sample-weighted median fragment height (NaN for an empty group).

    Also returns the grouped fragments' groups, mean heights and sample counts, sorted
    by group then height.
    """
    samples = capture.fragment_length.astype(np.float64)
    height = fragment_mean(table.z, capture.fragment_offset)
    frags = np.flatnonzero(group >= 0)
    frags = frags[np.lexsort((height[frags], group[frags]))]
    g, z, w = group[frags], height[frags], samples[frags]
    main = np.full(n_groups, np.nan)
    if frags.size == 0:
        return main, (g, z, w)
    cum = np.cumsum(w)
    first = np.searchsorted(g, np.arange(n_groups))
    last = np.searchsorted(g, np.arange(n_groups), side="right")
    before = np.where(first > 0, cum[np.maximum(first - 1, 0)], 0.0)
    total = np.where(last > first, cum[np.maximum(last - 1, 0)] - before, 0.0)
    # Weighted median: the first fragment (by height) where half the samples are reached.
    at = np.clip(np.searchsorted(cum, before + total / 2), first, np.maximum(last - 1, first))
    main = np.where(last > first, z[np.minimum(at, z.size - 1)], np.nan)
    return main, (g, z, w)


def group_levels(
    capture: Capture, table: SampleTable, group: IntArray, n_groups: int
) -> FloatArray:
    """Main level of each group: the sample-weighted median height of its fragments.

    The shoulders' height for a group that shows them (three of a body's four markers
    are shoulders), the head's for a head alone; NaN for a group without fragments.
    Arguments as for :func:`group_head_heights`.
    """
    return _main_levels(capture, table, group, n_groups)[0]


def height_penalty(
    head_z: FloatArray,
    before: IntArray,
    after: IntArray,
    *,
    tolerance_m: float,
    weight: float,
    cap_m: float = MAX_HEIGHT_COST_M,
) -> FloatArray:
    """Link cost (m) of the heads' height difference of the groups ``before``/``after``.

    ``weight`` times the difference beyond ``tolerance_m``, at most ``cap_m`` (a ghost
    taken for a head must not forbid a link); 0 where either head is unknown.
    """
    return _capped_cost(np.abs(head_z[before] - head_z[after]), tolerance_m, weight, cap_m)


def _capped_cost(apart: FloatArray, tolerance_m: float, weight: float, cap_m: float) -> FloatArray:
    """A link cost (m) from a difference ``apart`` (m).

    ``weight`` times what ``apart`` exceeds ``tolerance_m`` by, at most ``cap_m``; 0 where
    ``apart`` is not finite.
    """
    penalty = np.minimum(weight * np.maximum(apart - tolerance_m, 0.0), cap_m)
    return np.asarray(np.where(np.isfinite(apart), penalty, 0.0))


def _outside(x: FloatArray, low: float, high: float) -> FloatArray:
    """How far ``x`` lies outside ``[low, high]`` (0 inside)."""
    return np.asarray(np.maximum(np.maximum(low - x, x - high), 0.0))


def level_penalty(
    level: FloatArray,
    head_z: FloatArray,
    before: IntArray,
    after: IntArray,
    *,
    tolerance_m: float,
    weight: float,
    cap_m: float = MAX_HEIGHT_COST_M,
) -> FloatArray:
    """Link cost (m) of the main levels' difference of the groups ``before``/``after``.

    A group that shows its head (``head_z`` known) has its shoulders for main level.
    Another may show a head alone: its level is read as shoulders or as a head, a
    :data:`HEAD_RISE_M` above the other's shoulders (or below, the other a head alone),
    whichever fits better. ``weight`` times what the difference exceeds
    ``tolerance_m`` by, at most ``cap_m``; 0 where a level is unknown.
    """
    diff = level[after] - level[before]
    # A group showing its head has its shoulders for level; another may be a head alone.
    head_after = np.where(np.isfinite(head_z[after]), np.inf, _outside(diff, *HEAD_RISE_M))
    head_before = np.where(np.isfinite(head_z[before]), np.inf, _outside(-diff, *HEAD_RISE_M))
    apart = np.minimum(np.abs(diff), np.minimum(head_after, head_before))
    return _capped_cost(apart, tolerance_m, weight, cap_m)
