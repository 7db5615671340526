"""Options of the labeling stages (ghosts, grouping, linking, naming)."""

from __future__ import annotations

from dataclasses import dataclass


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
        Longest gap bridged by linear extrapolation along the lane (paper 2 s).
    """

    ghost_rule: str = "comotion"
    ghost_min_duration_s: float = 1.0
    group_mean_distance_m: float = 0.13
    group_max_distance_m: float = 0.33
    link_max_gap_s: float = 2.0
