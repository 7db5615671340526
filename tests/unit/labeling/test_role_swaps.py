"""Exchanging the names of two chains of markers seen together.

Hand-built roles and costs (H, L, R, N = 0..3), as naming's greedy pass leaves them.
"""

from __future__ import annotations

import numpy as np

from crowdmocap.labeling.role_swaps import swap_overlapping_chains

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
