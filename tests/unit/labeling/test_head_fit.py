"""Heads standing off their walker's head place are ghosts beside the head."""

from __future__ import annotations

import numpy as np

from crowdmocap.data import Capture
from crowdmocap.geometry.lane import CircleLane
from crowdmocap.labeling import LabelingOptions
from crowdmocap.labeling._tables import SampleTable
from crowdmocap.labeling.head_fit import misplaced_heads

LANE = CircleLane(2.0)
RATE = 120.0


def _capture(pieces: list[tuple[int, int, float, float, float]]) -> Capture:
    """One point per piece ``(first, stop, s, d, z)``, walking along the lane at 1 m/s."""
    n = max(stop for _, stop, *_ in pieces)
    dense = np.full((n, len(pieces), 3), np.nan)
    for k, (a, b, s, d, z) in enumerate(pieces):
        s_t = s + np.arange(a, b) / RATE
        dense[a:b, k, :2] = LANE.from_lane(s_t, np.full(b - a, d))
        dense[a:b, k, 2] = z
    return Capture.from_dense(dense, [f"*{k}" for k in range(len(pieces))], RATE, units="m")


def test_a_short_head_beside_the_walkers_head_place_is_a_ghost():
    """One walker, shoulders L and R (d = +-0.2 m) seen for 4 s, its head 2 cm ahead of
    their middle for the first 2 s. Then, the head hidden: a piece 0.2 s long 10 cm
    beside the head's place (a reflection: misplaced), one 0.2 s 3 cm from it (the head:
    kept), one 1.2 s long 10 cm off (too long to judge: kept), and one 10 cm off after
    the shoulders are gone (nothing to judge it by: kept). The head's place is the median
    over all the head samples. With the check off, none is misplaced."""
    pieces = [
        (0, 480, 1.0, 0.2, 1.45), (0, 480, 1.0, -0.2, 1.45),  # L, R
        (0, 240, 1.02, 0.0, 1.70),  # the head
        (250, 274, 1.02, 0.1, 1.70),  # a reflection beside it
        (280, 304, 1.02, 0.03, 1.70),  # the head again, a little off
        (320, 464, 1.02, -0.1, 1.70),  # a long piece off the place
        (490, 514, 1.02, 0.1, 1.70),  # off, with no shoulders seen
    ]  # fmt: skip
    cap = _capture(pieces)
    table = SampleTable.build(cap, LANE)
    participant = np.zeros(len(pieces), dtype=np.int64)
    marker = np.array([1, 2, 0, 0, 0, 0, 0])
    off = misplaced_heads(cap, table, participant, marker, LabelingOptions())
    assert off.tolist() == [3]
    # A piece named for another role, or a fragment of nobody, is left alone.
    marker_n = marker.copy()
    marker_n[3] = 3
    assert misplaced_heads(cap, table, participant, marker_n, LabelingOptions()).size == 0
    nobody = participant.copy()
    nobody[3] = -1
    assert misplaced_heads(cap, table, nobody, marker, LabelingOptions()).size == 0
    off_check = LabelingOptions(name_head_max_miss_m=0.0)
    assert misplaced_heads(cap, table, participant, marker, off_check).size == 0
