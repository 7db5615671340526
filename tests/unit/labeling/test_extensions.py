"""A kept track extended by the short pieces that continue it, and what that does to a link."""

from __future__ import annotations

import numpy as np

from crowdmocap.geometry.lane import CircleLane
from crowdmocap.labeling.extensions import track_extensions
from crowdmocap.labeling.linking import score_candidates
from crowdmocap.labeling.options import LabelingOptions
from crowdmocap.labeling.tracks import GroupTracks

RATE = 120.0
LANE = CircleLane(2.0)


def _tracks(spans: list[tuple[int, int, float, float]]) -> GroupTracks:
    """Tracks from ``(start, stop, s at start, speed in m per frame)``."""
    start = np.array([a for a, _, _, _ in spans])
    stop = np.array([b for _, b, _, _ in spans])
    s = np.concatenate([s0 + v * np.arange(b - a) for a, b, s0, v in spans])
    size = int((stop - start).sum())
    return GroupTracks(
        start=start,
        stop=stop,
        offset=np.concatenate(([0], np.cumsum(stop - start))),
        s=s,
        d=np.zeros(size),
        count=np.ones(size, dtype=np.int64),
        n_samples=stop - start,
        period=LANE.length,
    )


def test_short_pieces_continuing_a_track_extend_it():
    """Track 0 walks to s = 1.495 m by frame 99; piece 1 (frames 130-159) starts 2 cm on
    and piece 2 (170-189) where piece 1 stopped: track 0 is last seen on frame 189.
    Piece 3 starts 1 m away: it continues no one. Track 4, not kept, is not extended."""
    tracks = _tracks(
        [
            (0, 100, 1.0, 0.005),
            (130, 160, 1.515, 0.0),
            (170, 190, 1.52, 0.0),
            (200, 230, 2.5, 0.0),
            (0, 100, 5.0, 0.005),
        ]
    )
    ext = track_extensions(tracks, np.array([0]), np.array([1, 2, 3]), RATE)
    assert ext.last.tolist() == [189, 159, 189, 229, 99]
    assert ext.s[0] == np.float64(1.52)
    assert ext.s[4] == tracks.s[tracks.offset[5] - 1]


def test_a_piece_between_two_walkers_extends_neither():
    """Two kept tracks end on frame 99 at 1.495 and 1.535 m; a piece starts between them
    20 frames later: either could be seen there, so neither is extended. A walker seen
    where the piece starts is a rival too."""
    tracks = _tracks([(0, 100, 1.0, 0.005), (0, 100, 1.04, 0.005), (120, 150, 1.515, 0.0)])
    ext = track_extensions(tracks, np.array([0, 1]), np.array([2]), RATE)
    assert ext.last.tolist() == [99, 99, 149]
    # Track 1, 9 cm behind track 0 and still seen, is at 1.51 m on frame 120.
    seen = _tracks([(0, 100, 1.0, 0.005), (0, 300, 0.91, 0.005), (120, 150, 1.5, 0.0)])
    ext = track_extensions(seen, np.array([0, 1]), np.array([2]), RATE)
    assert ext.last[0] == 99


def test_a_piece_behind_a_walking_track_is_the_followers():
    """Track 0 walks at 0.48 m/s to s = 1.48 m (frame 99); 0.9 s later a piece of the
    walker behind it, hidden meanwhile, shows 0.22 m back: a walker does not step back,
    so it does not extend track 0 (it did before, and the walker's link to where it
    reappeared 0.35 s on then needed a run). The same piece 0.22 m back behind a
    standing track, or 0.22 m ahead of the walking one, extends it."""
    walking = _tracks([(0, 100, 1.084, 0.004), (208, 228, 1.26, 0.0)])
    ext = track_extensions(walking, np.array([0]), np.array([1]), RATE)
    assert ext.last[0] == 99
    standing = _tracks([(0, 100, 1.48, 0.0), (208, 228, 1.26, 0.0)])
    assert track_extensions(standing, np.array([0]), np.array([1]), RATE).last[0] == 227
    ahead = _tracks([(0, 100, 1.084, 0.004), (208, 228, 1.70, 0.0)])
    assert track_extensions(ahead, np.array([0]), np.array([1]), RATE).last[0] == 227


def test_link_needing_a_run_from_where_the_walker_was_last_seen_is_out_of_the_gate():
    """Track 0 walks at 0.6 m/s to s = 1.495 m (frame 99); a piece shows it stopped at
    1.5 m on frames 110-139; track 2 starts on frame 160 at 2.1 m. From the track's end
    the link fits (0.3 m off over 0.5 s); from frame 139 it would need 0.6 m in 0.18 s,
    0.5 m off: outside the gate (0.42 m), so no candidate."""
    tracks = _tracks([(0, 100, 1.0, 0.005), (110, 140, 1.5, 0.0), (160, 260, 2.1, 0.005)])
    keep = np.array([0, 2])
    options = LabelingOptions(
        link_predictor="linear", link_order_penalty_m=0.0,
        link_cost_in_gates=False, link_gap_cost_m=0.0,  # the mismatch in metres
    )  # fmt: skip
    plain = score_candidates(tracks, keep, None, RATE, options)  # type: ignore[arg-type]
    assert plain.before.tolist() == [0]
    assert plain.after.tolist() == [2]
    np.testing.assert_allclose(plain.cost, [0.3], atol=0.01)
    ext = track_extensions(tracks, keep, np.array([1]), RATE)
    assert ext.last[0] == 139
    scored = score_candidates(tracks, keep, None, RATE, options, extensions=ext)  # type: ignore[arg-type]
    assert scored.before.size == 0
