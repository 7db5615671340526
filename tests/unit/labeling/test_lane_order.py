"""Fragments placed by the single file's order: between two known walkers, one unseen."""

from __future__ import annotations

import numpy as np
import pytest

from crowdmocap.data import Capture
from crowdmocap.errors import ConfigError
from crowdmocap.geometry.lane import CircleLane
from crowdmocap.labeling._tables import SampleTable
from crowdmocap.labeling.assignment import ParticipantTracks
from crowdmocap.labeling.lane_order import claim_between_neighbours, lane_order
from crowdmocap.labeling.options import LabelingOptions

LANE = CircleLane(2.0)
RATE = 120.0
N_FRAMES = 60
SPEED = 0.6
#: Five walkers 1 m apart; walker 2, hidden, walks 0.45 m behind its guessed centre.
START = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
GUESS_OFF = 0.45


def _scene(
    extra: dict[str, tuple[float, float, float]],
    *,
    unseen: tuple[int, ...] = (2,),
    start: np.ndarray = START,
) -> tuple[Capture, SampleTable, ParticipantTracks, np.ndarray, list[str]]:
    """One marker per walker plus ``extra`` points ``name: (s0, speed, height)``.

    The walkers in ``unseen`` have no marker and a centre guessed ``GUESS_OFF`` ahead
    of where they are. Returns the capture, its table, the participant tracks, the
    participant of every fragment (-1 for the extra points) and the extra names.
    """
    t = np.arange(N_FRAMES) / RATE
    s_true = start[None, :] + SPEED * t[:, None]
    seen = [p for p in range(start.size) if p not in unseen]
    points = [(s_true[:, p], 1.4) for p in seen]
    points += [(s0 + v * t, z) for s0, v, z in extra.values()]
    dense = np.full((N_FRAMES, len(points), 3), np.nan)
    for k, (s, z) in enumerate(points):
        dense[:, k, :2] = LANE.from_lane(s, np.zeros(N_FRAMES))
        dense[:, k, 2] = z
    cap = Capture.from_dense(dense, [f"*{k}" for k in range(len(points))], RATE, units="m")
    guess = s_true.copy()
    guess[:, list(unseen)] += GUESS_OFF
    measured = np.ones(s_true.shape, dtype=bool)
    measured[:, list(unseen)] = False
    ptracks = ParticipantTracks(guess, np.zeros_like(guess), measured, LANE.length)
    participant = np.array(seen + [-1] * len(extra), dtype=np.int64)
    return cap, SampleTable.build(cap, LANE), ptracks, participant, list(extra)


def _placed(extra, options=None, **kw) -> dict[str, int]:
    cap, table, ptracks, participant, names = _scene(extra, **kw)
    out = claim_between_neighbours(
        cap, table, ptracks, participant, participant < 0, options or LabelingOptions()
    )
    return dict(zip(names, out[-len(names) :].tolist(), strict=True))


def test_a_hidden_walkers_marker_far_from_its_guess_is_placed_by_the_order():
    """Walker 2 is hidden and guessed 0.45 m ahead of where it walks.

    Its marker lies between walkers 1 and 3 (1 m from each), travels with them at
    shoulder height: it can be walker 2's only. A static point between them (a ghost
    the crowd walks past), a moving point at 2.6 m height (above every marker) and a
    moving point 0.2 m ahead of walker 1 (too near a known walker to say) are
    nobody's.
    """
    placed = _placed(
        {
            "marker": (3.0, SPEED, 1.4),
            "still": (2.6, 0.0, 1.4),
            "high": (3.0, SPEED, 2.6),
            "near": (2.2, SPEED, 1.4),
        }
    )
    assert placed == {"marker": 2, "still": -1, "high": -1, "near": -1}


def test_two_hidden_walkers_between_the_known_ones_leave_the_marker_alone():
    """Walkers 2 and 3 hidden: between walkers 1 and 4 the marker may be either's."""
    assert _placed({"marker": (3.0, SPEED, 1.4)}, unseen=(2, 3)) == {"marker": -1}


def test_a_crowd_out_of_its_order_places_nothing():
    """Walkers 0 and 4, far from the marker, have exchanged places after the first frame.

    The order is taken on the frame where most are measured (the first here, all
    frames tie), so on the marker's later frames the known walkers stand out of it
    and it says nothing, although walkers 1 and 3 still bracket the marker.
    """
    cap, table, ptracks, participant, _ = _scene({"marker": (3.0, SPEED, 1.4)})
    s = ptracks.s.copy()
    s[1:, 0], s[1:, 4] = ptracks.s[1:, 4], ptracks.s[1:, 0]
    swapped = ParticipantTracks(s, ptracks.d, ptracks.measured, ptracks.period)
    assert lane_order(swapped).tolist() == [0, 1, 2, 3, 4]
    options = LabelingOptions()
    out = claim_between_neighbours(cap, table, swapped, participant, participant < 0, options)
    assert out[-1] == -1
    out = claim_between_neighbours(cap, table, ptracks, participant, participant < 0, options)
    assert out[-1] == 2


def test_a_marker_slower_than_the_crowd_by_more_than_the_ratio_is_nobodys():
    """Travel within a factor 2 of the neighbours' (either way) passes, beyond it not."""
    extra = {
        "half": (3.0, 0.55 * SPEED, 1.4),
        "double": (3.0, 1.9 * SPEED, 1.4),
    }
    assert _placed(extra) == {"half": 2, "double": 2}
    extra = {"third": (3.0, SPEED / 3, 1.4), "triple": (3.0, 3 * SPEED, 1.4)}
    assert _placed(extra) == {"third": -1, "triple": -1}


def test_the_clearance_and_the_options_checked():
    """A clearance wider than the gap places nothing; bad values name the option."""
    options = LabelingOptions(order_clearance_m=1.1)  # more than the walkers' spacing
    assert _placed({"marker": (3.0, SPEED, 1.4)}, options) == {"marker": -1}
    with pytest.raises(ConfigError, match="order_travel_ratio"):
        LabelingOptions(order_travel_ratio=1.0)
    with pytest.raises(ConfigError, match="order_clearance_m"):
        LabelingOptions(order_clearance_m=0.0)
    with pytest.raises(ConfigError, match="order_min_samples"):
        LabelingOptions(order_min_samples=1)
