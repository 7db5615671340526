"""Exchanging the names of two chains of markers seen together, and freeing a role
for a fragment left without one.

Hand-built roles and costs (H, L, R, N = 0..3), as naming's greedy pass leaves them.
"""

from __future__ import annotations

import numpy as np

from crowdmocap.labeling.role_swaps import free_roles, swap_overlapping_chains

R, N = 2, 3


def _cost(r: float, n: float) -> list[float]:
    return [0.1, 0.1, r, n]


def _swap(marker, cost, chain, start, stop, **kw):
    k = len(marker)
    return swap_overlapping_chains(
        np.array(marker),
        np.array(cost, dtype=float),
        np.array(chain),
        np.ones(k) * 100.0,
        np.array(start),
        np.array(stop),
        **kw,
    ).tolist()


def test_pair_seen_together_takes_the_cheaper_pairing():
    """The costs of a clockwise oval replay: the longer fragment (0) took N, its
    neighbour R; R / N costs 0.0029 / 0.0027 and 0.0148 / 0.0025. Together they fit
    0.0054 as (R, N) against 0.0175 as (N, R): exchanged, chain-mates with them."""
    marker = [N, R, N]
    cost = [_cost(0.0029, 0.0027), _cost(0.0148, 0.0025), _cost(0.0029, 0.0027)]
    # Fragments 0 and 2 are one chain (the marker lost for a few frames).
    out = _swap(marker, cost, [0, 1, 0], [0, 50, 110], [100, 150, 200])
    assert out == [R, N, R]


def test_no_exchange_when_it_costs_more():
    marker = [R, N]
    cost = [_cost(0.0029, 0.0027), _cost(0.0148, 0.0025)]
    assert _swap(marker, cost, [0, 1], [0, 50], [100, 150]) == [R, N]


def test_a_fragment_seen_with_one_of_them_exchanges_too():
    """Fragment 2 (R, frames 120-130, a chain of its own, no preference) is seen with
    fragment 0 only. For 0 to take R, 2 takes N: the three exchange. Limited to two
    chains, the exchange is not made (no role is ever held twice at once)."""
    marker = [N, R, R]
    cost = [_cost(0.0029, 0.0027), _cost(0.0148, 0.0025), _cost(0.003, 0.003)]
    start, stop = [0, 50, 120], [140, 110, 130]
    assert _swap(marker, cost, [0, 1, 2], start, stop) == [R, N, N]
    assert _swap(marker, cost, [0, 1, 2], start, stop, max_chains=2) == [N, R, R]


def test_chains_of_mixed_roles_are_left_alone():
    """Chain 0 holds N on fragment 0 and H on fragment 2: it has no single role to
    exchange, and the pair stays as it is."""
    marker = [N, R, 0]
    cost = [_cost(0.0029, 0.0027), _cost(0.0148, 0.0025), _cost(0.0029, 0.0027)]
    assert _swap(marker, cost, [0, 1, 0], [0, 50, 300], [100, 150, 400]) == [N, R, 0]


def _free(marker, left_out, cost, start, stop, usable=None, **kw):
    k = len(marker)
    cost = np.array(cost, dtype=float)
    if usable is None:
        usable = np.ones(k, dtype=bool)
    return free_roles(
        np.array(marker),
        np.array(left_out),
        cost,
        np.asarray(usable),
        np.ones(k) * 100.0,
        np.array(start),
        np.array(stop),
        **kw,
    ).tolist()


#: One walker's right shoulder on an independent 16-person circle (frames 1030-1656,
#: offsets from 1030): the true R is seen as fragments 0, 2, 3 and 4, the true N as 1,
#: 5 and 6. The greedy pass named 1 R (it looked the outer one) and 2, 3 N, leaving 0
#: and 4 with no free role: 266 samples of a walker's marker lost.
_RIGHT_SHOULDER = {
    "marker": [-1, R, N, N, -1, N, N],
    "start": [100, 174, 215, 238, 427, 451, 0],
    "stop": [210, 445, 235, 426, 583, 626, 154],
    "cost": [_cost(0.0006, 0.005), _cost(0.001, 0.0035), _cost(0.0035, 0.001),
             _cost(0.0035, 0.001), _cost(0.0006, 0.005), _cost(0.001, 0.0035),
             _cost(0.0035, 0.001)],
}  # fmt: skip


def _no_role_held_twice(out: list[int], start: list[int], stop: list[int]) -> bool:
    return not any(
        out[i] >= 0 and out[i] == out[j] and start[i] < stop[j] and start[j] < stop[i]
        for i in range(len(out))
        for j in range(i)
    )


def test_a_fragment_left_out_takes_the_role_its_neighbours_exchange():
    """For fragment 0 to take R, fragment 1 takes N, the fragments then clashing with
    it (2, 3) take R: the cheaper of the two ways (taking N would move fragment 6,
    which fits R badly). Fragment 4 then finds R free."""
    s = _RIGHT_SHOULDER
    left_out = [m < 0 for m in s["marker"]]
    out = _free(s["marker"], left_out, s["cost"], s["start"], s["stop"])
    assert out == [R, N, R, R, R, N, N]
    assert _no_role_held_twice(out, s["start"], s["stop"])


def test_no_role_is_freed_when_the_exchange_reaches_too_far_or_misfits():
    """Limited to one move, fragment 0 takes N from fragment 6 (one move) instead.
    With fragments 1 and 6 fitting neither R nor N well, nothing frees a role for 0."""
    s = _RIGHT_SHOULDER
    left_out = [m < 0 for m in s["marker"]]
    out = _free(s["marker"], left_out, s["cost"], s["start"], s["stop"], max_moves=1)
    assert (out[0], out[6]) == (N, R)
    assert _no_role_held_twice(out, s["start"], s["stop"])
    usable = np.ones(7, dtype=bool)
    usable[[1, 6]] = False
    out = _free(s["marker"], left_out, s["cost"], s["start"], s["stop"], usable=usable)
    assert (out[0], out[1], out[6]) == (-1, R, N)
    assert _no_role_held_twice(out, s["start"], s["stop"])


def test_a_fragment_seen_with_both_roles_taken_stays_out():
    """Fragment 2 is seen with fragments 0 (R) and 1 (N) at once, which are seen with
    each other: an exchange would leave one role held twice, so 2 stays out."""
    out = _free([R, N, -1], [False, False, True], [_cost(0.001, 0.003)] * 3,
                [0, 0, 10], [100, 100, 50])  # fmt: skip
    assert out == [R, N, -1]
