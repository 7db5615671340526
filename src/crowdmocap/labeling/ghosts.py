"""Ghost markers: what the cameras saw that is on no participant (paper section 3.2).

Two rules are offered (``LabelingOptions.ghost_rule``):

``"duration"``
    The paper's: every fragment shorter than ``ghost_min_duration_s`` is a ghost.
``"comotion"`` (default)
    A fragment is a ghost only when it moves with no participant. Short fragments that
    follow a participant's track are kept (the assignment stage decides). Before that,
    markers that cannot be on a body (too low or too high, or outside the lane) are
    ghosts, and long-lived *static* lone markers are reflections when the crowd around
    them moves, or when they sit off the body heights or outside the lane. A participant
    standing still in a jam is not mistaken for one: its markers come several at a time
    (co-motion of a group), at body heights, inside the lane, and the crowd around it is
    still too.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from crowdmocap.data import Capture
from crowdmocap.labeling._tables import SampleTable, fragment_mean
from crowdmocap.labeling.options import LabelingOptions
from crowdmocap.labeling.tracks import FlowField, GroupTracks

__all__ = [
    "implausible_fragments",
    "short_fragments",
    "static_fragments",
    "static_reflections",
    "still_in_moving_crowd",
]

BoolArray = NDArray[np.bool_]


def short_fragments(capture: Capture, min_duration_s: float) -> BoolArray:
    """The paper's rule: True for fragments lasting less than ``min_duration_s``."""
    return capture.fragment_length / capture.frame_rate < min_duration_s


def implausible_fragments(
    capture: Capture, table: SampleTable, options: LabelingOptions
) -> BoolArray:
    """True for fragments no body can carry: off the body heights or outside the lane."""
    offset = capture.fragment_offset
    z = fragment_mean(table.z, offset)
    d = fragment_mean(np.abs(table.d), offset)
    low, high = options.body_height_range_m
    return (z < low) | (z > high) | (d > options.lane_half_width_m + 0.3)


def static_fragments(capture: Capture, options: LabelingOptions) -> BoolArray:
    """True for fragments that last ``static_min_duration_s`` and never move.

    Static: never farther than ``static_radius_m`` from the fragment's median position.
    """
    duration = capture.fragment_length / capture.frame_rate
    out = np.zeros(capture.n_fragments, dtype=bool)
    for f in np.flatnonzero(duration >= options.static_min_duration_s).tolist():
        xy = capture.fragment_samples(f)[:, :2]
        spread = np.linalg.norm(xy - np.median(xy, axis=0), axis=1).max()
        out[f] = bool(spread < options.static_radius_m)
    return out


def still_in_moving_crowd(
    capture: Capture,
    table: SampleTable,
    static: BoolArray,
    flow: FlowField,
    options: LabelingOptions,
) -> BoolArray:
    """True for static fragments while the crowd at their place moves on: reflections.

    A walker standing in a jam stands in a still crowd: the crowd's flow, followed from
    the fragment's first frame to its last, barely moves either. A reflection stays
    while the flow around it carries the walkers on (more than three times
    ``static_radius_m``).
    """
    out = np.zeros(capture.n_fragments, dtype=bool)
    idx = np.flatnonzero(static)
    if idx.size == 0:
        return out
    first = capture.fragment_offset[idx]
    t0 = capture.fragment_start[idx] / capture.frame_rate
    t1 = (capture.fragment_stop[idx] - 1) / capture.frame_rate
    s0 = table.s[first]
    carried = np.abs(flow.advect(s0, t0, t1) - s0)
    out[idx] = carried > 3 * options.static_radius_m
    return out


def static_reflections(
    tracks: GroupTracks,
    flow: FlowField,
    frame_rate: float,
    options: LabelingOptions,
) -> BoolArray:
    """True for groups that are long-lived static reflections.

    A group is a reflection when it lasts at least ``static_group_min_duration_s``, never
    holds more than one marker at once, barely moves along the lane (slower than
    ``static_speed_m_per_s`` on average), and the crowd's flow at its place is moving
    (a participant standing in a jam stands in a still crowd).
    """
    n = tracks.n_groups
    out = np.zeros(n, dtype=bool)
    if n == 0:
        return out
    duration = (tracks.stop - tracks.start) / frame_rate
    candidates = np.flatnonzero(duration >= options.static_group_min_duration_s)
    for g in candidates.tolist():
        rows = tracks.block(g)
        if tracks.count[rows].max() > 1:
            continue
        s = tracks.s[rows]
        if abs(s[-1] - s[0]) / duration[g] > options.static_speed_m_per_s:
            continue
        t = (tracks.start[g] + np.arange(s.size)) / frame_rate
        crowd = np.abs(flow.at(t, np.mod(s, tracks.period)))
        if np.median(crowd) > 4 * options.static_speed_m_per_s:
            out[g] = True
    return out
