"""Roles checked against the distances between markers seen together (pair_distances).

The scene of a real-oval replay (20_2 from 30 s, seed 4): a walker stepping 0.25 m
across the lane in a second is seen through its left shoulder alone, which its
offset across the lane names R; it shares three frames with the walker's N, 0.3 m
away, where R would be 8 cm away. Only L fits.
"""

from __future__ import annotations

import numpy as np

from crowdmocap.data import Capture
from crowdmocap.labeling.pair_distances import (
    co_visible_distances,
    duplicate_points,
    rename_by_pair_distances,
    second_points,
)

RATE = 120.0
H, L, R, N = range(4)
#: Lateral offset (left), height, forward offset of H, L, R, N (the scenes' skeleton).
TEMPLATE = np.array([[0.0, 0.22, 0.03], [0.19, 0.0, 0.0], [-0.2, 0.0, -0.01], [-0.1, 0.03, 0.02]])
#: Naming costs that prefer the head for everything (only the distances decide).
HEAD_FIRST = np.tile([0.0, 1.0, 2.0, 3.0], (4, 1))


def _capture(pieces: list[tuple[int, int, tuple[float, float, float]]]) -> Capture:
    """One point per piece: ``(first, stop, offset)`` walking 1 m/s along x."""
    n = max(stop for _, stop, _ in pieces)
    x = np.arange(n) / RATE
    dense = np.full((n, len(pieces), 3), np.nan)
    for k, (a, b, offset) in enumerate(pieces):
        dense[a:b, k] = np.column_stack((x, np.zeros(n), np.full(n, 1.4)))[a:b] + offset
    return Capture.from_dense(dense, [f"*{k}" for k in range(len(pieces))], RATE, units="m")


def test_co_visible_pairs_and_their_distances():
    """Three pieces: 0 and 1 share frames 50-59 at 0.3 m, 1 and 2 share 100-119 at
    0.08 m, 0 and 2 share nothing."""
    cap = _capture([(0, 60, (0, 0, 0)), (50, 120, (0, 0.3, 0)), (100, 200, (0, 0.38, 0))])
    a, b, dist, n_common, spread = co_visible_distances(cap, np.arange(cap.n_fragments))
    got = sorted(
        zip(a.tolist(), b.tolist(), np.round(dist, 6).tolist(), n_common.tolist(), strict=True)
    )
    assert got == [(0, 1, 0.3, 10), (1, 2, 0.08, 20)]
    assert np.allclose(spread, 0.0, atol=1e-9)  # side by side at one speed: rigid


def test_a_shoulder_named_r_03_m_from_n_is_renamed_l():
    """N seen on frames 0-99 (with R beside it, 8 cm away, on 0-49); the lone shoulder
    named R on 97-199 lies 0.29 m from N on their three common frames. L fits, and so
    does the head (0.30 m from R, which N may be): the naming cost (its height) picks
    L; a cost preferring the head would pick the head."""
    cap = _capture([(0, 100, (0, -0.1, 0.03)), (0, 50, (0, -0.18, 0)), (97, 200, (0, 0.19, 0))])
    marker = np.array([N, R, R])
    support = np.array([100.0, 50.0, 3.0])
    by_height = np.tile([0.5, 0.2, 0.1, 0.3], (3, 1))  # a shoulder's height: H costly
    for cost, role in ((by_height, L), (HEAD_FIRST[:3], H)):
        out = rename_by_pair_distances(
            cap, np.arange(3), marker, TEMPLATE, support, cost,
            mismatch_m=0.1, match_m=0.05, interchangeable=(R, N),
        )  # fmt: skip
        assert out.tolist() == [N, R, role]
    # L held meanwhile by another fragment (a point beside the shoulder): L is taken and
    # the head misfits that point, so no free role fits and the names stay.
    held = _capture([*[(0, 100, (0, -0.1, 0.03)), (0, 50, (0, -0.18, 0))], (97, 200, (0, 0.19, 0)),
                     (150, 200, (0, 0.19, 0.001))])  # fmt: skip
    out = rename_by_pair_distances(
        held, np.arange(4), np.array([N, R, R, L]), TEMPLATE, np.array([100.0, 50, 3, 50]),
        np.tile([9.0, 0.2, 0.1, 0.3], (4, 1)),
        mismatch_m=0.1, match_m=0.05, interchangeable=(R, N),
    )  # fmt: skip
    assert out.tolist() == [N, R, R, L]


def test_the_weaker_name_gives_way_and_r_n_are_interchangeable():
    """A ghost named N 6 cm from a well-supported L: the ghost fits no free role, and
    the L, the stronger name, is not moved to R to suit it. R and N seen together
    8 cm apart are left alone however they are named."""
    cap = _capture([(0, 200, (0, 0.19, 0)), (80, 90, (0, 0.13, 0.0))])
    out = rename_by_pair_distances(
        cap, np.arange(2), np.array([L, N]), TEMPLATE, np.array([200.0, 10.0]), HEAD_FIRST,
        mismatch_m=0.1, match_m=0.05, interchangeable=(R, N),
    )  # fmt: skip
    assert out.tolist() == [L, N]
    pair = _capture([(0, 100, (0, -0.2, 0)), (0, 100, (0, -0.12, 0.02))])
    for names in ([R, N], [N, R]):
        out = rename_by_pair_distances(
            pair, np.arange(2), np.array(names), TEMPLATE, np.array([100.0, 100.0]),
            HEAD_FIRST, mismatch_m=0.1, match_m=0.05, interchangeable=(R, N),
        )  # fmt: skip
        assert out.tolist() == names


def test_two_lone_names_beside_each_other_are_mended_when_only_one_can_be():
    """The end of a short-fragment circle trial (seed 5): a walker's R named N and its N
    named L, each seen only with the other, three frames 8.7 cm apart. Neither name has
    support apart from the pair; the one that can take a free role fitting the distance
    does (L -> R: N is held), the other cannot (nothing is 8.7 cm from L). One common
    frame (a ghost's flicker beside a marker) mends nothing."""
    for common, expected in ((3, [N, R]), (1, [N, L])):
        cap = _capture([(0, 40, (0, -0.1, 0.03)), (40 - common, 80, (0, -0.187, 0.03))])
        out = rename_by_pair_distances(
            cap, np.arange(2), np.array([N, L]), TEMPLATE, np.full(2, float(common)),
            np.tile([0.5, 0.1, 0.2, 0.3], (2, 1)),
            mismatch_m=0.1, match_m=0.05, interchangeable=(R, N),
        )  # fmt: skip
        assert out.tolist() == expected


def test_a_fitting_lone_name_is_not_mended_to_suit_a_ghost_beside_it():
    """A 20_2 replay (from 40 s, seed 12): a lone left shoulder whose name fits its place
    on the body shares four frames with a ghost named N 8 cm from it (the distance of R
    and N, rigid); neither is seen with anything else. Renaming the shoulder R would
    suit the ghost; a name that fits is kept (``fitting``). A misfitting name beside
    the same point is still mended."""
    cap = _capture([(0, 184, (0, 0.19, 0.0)), (100, 104, (0, 0.11, 0.03))])
    marker = np.array([L, N])
    cost = np.tile([0.5, 0.1, 0.2, 0.3], (2, 1))
    kw = {"mismatch_m": 0.1, "match_m": 0.05, "interchangeable": (R, N)}
    support = np.full(2, 4.0)
    out = rename_by_pair_distances(cap, np.arange(2), marker, TEMPLATE, support, cost, **kw)
    assert out.tolist() == [R, N]  # without ``fitting``: renamed to suit the ghost
    fits = np.array([True, True])
    out = rename_by_pair_distances(
        cap, np.arange(2), marker, TEMPLATE, support, cost, **kw, fitting=fits
    )
    assert out.tolist() == [L, N]
    out = rename_by_pair_distances(
        cap, np.arange(2), marker, TEMPLATE, support, cost, **kw, fitting=~fits
    )
    assert out.tolist() == [R, N]


def test_a_second_point_on_a_marker_is_no_marker_of_the_body():
    """R on frames 0-199 and N beside it (8 cm; the template's closest roles 0.11 m);
    a point 2 cm from R on frames 50-79 (named L by the naming) is a second point on R,
    the weaker of the two; one 6 cm from R (beyond half the R-N distance) is not; two
    unnamed points are never judged; a point beside nothing is kept."""
    cap = _capture([
        (0, 200, (0, -0.2, 0)), (0, 200, (0, -0.12, 0.0)), (50, 80, (0, -0.2, 0.02)),
        (90, 120, (0, -0.2, 0.06)), (130, 160, (0, 0.6, 0)),
    ])  # fmt: skip
    frags = np.arange(cap.n_fragments)
    support = np.array([200.0, 200.0, 30.0, 30.0, 30.0])
    twin = duplicate_points(cap, frags, np.array([R, N, L, L, H]), TEMPLATE, support)
    assert twin.tolist() == [False, False, True, False, False]
    unnamed = duplicate_points(cap, frags, np.array([R, N, -1, L, H]), TEMPLATE, support)
    assert not unnamed.any()
    # Equal support: the shorter one goes.
    even = duplicate_points(cap, frags, np.array([R, N, L, L, H]), TEMPLATE, np.full(5, 9.0))
    assert even.tolist() == [False, False, True, False, False]


def test_second_points_without_names():
    """Before any naming: of two fragments seen together closer than the limit the
    weaker goes, whatever their names; ``candidates`` limits who is judged."""
    cap = _capture([(0, 200, (0, -0.2, 0)), (50, 80, (0, -0.2, 0.02)), (0, 200, (0, 0.2, 0))])
    frags = np.arange(cap.n_fragments)
    length = cap.fragment_length.astype(float)
    assert second_points(cap, frags, length, max_distance_m=0.035).tolist() == [False, True, False]
    assert not second_points(cap, frags, length, max_distance_m=0.01).any()
    only = np.array([True, False, True])
    assert not second_points(cap, frags, length, max_distance_m=0.035, candidates=only).any()
