"""Heads standing off their walker's head place are ghosts beside the head."""

from __future__ import annotations

import numpy as np

from crowdmocap.data import Capture
from crowdmocap.geometry.lane import CircleLane
from crowdmocap.labeling import LabelingOptions
from crowdmocap.labeling._tables import SampleTable
from crowdmocap.labeling.head_fit import misplaced_heads

from ._scenes import lane_pieces

LANE = CircleLane(2.0)
RATE = 120.0


def _capture(pieces: list[tuple[int, int, float, float, float]]) -> Capture:
    """One point per piece, walking along the lane at 1 m/s."""
    return lane_pieces(pieces, LANE, RATE, speed_m_s=1.0)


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
