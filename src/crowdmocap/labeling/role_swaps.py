"""Exchange the names of two chains of markers seen together when that fits better.

Naming gives each fragment, longest first, the best role still free on its frames.
That greedy order is not invariant to a common error of the body's level: two right
shoulder markers seen side by side, the body's centre guessed 4 cm too far to the
right, both look a little like ``R``; the longer takes ``R`` and the other is left
with ``N``, even when the pair fits far better the other way round (measured on a
clockwise oval replay: costs 0.0027 / 0.0029 for the longer as ``N`` / ``R``, and
0.0148 / 0.0025 for the other as ``R`` / ``N``). The sum over a pair seen together
is invariant to such a common error, so two chains that overlap in time exchange
their roles when the exchange lowers their summed cost. Fragments of either role
seen at the same time as one of them (a few frames of the other shoulder marker in
a chain of its own) exchange too, so that every role stays held by one fragment at
a time; an exchange that would reach more than ``max_chains`` chains is not made
(it would no longer be a local repair).
"""

from __future__ import annotations

import numpy as np

from crowdmocap.labeling._tables import FloatArray, IntArray

__all__ = ["swap_overlapping_chains"]


def swap_overlapping_chains(
    marker: IntArray,
    cost: FloatArray,
    chain: IntArray,
    weight: FloatArray,
    start: IntArray,
    stop: IntArray,
    *,
    max_passes: int = 3,
    max_chains: int = 8,
) -> IntArray:
    """Roles of one participant's fragments after the exchanges that lower the cost.

    Parameters
    ----------
    marker
        ``(k,)`` role of each fragment (-1 none); no two fragments seen at the same
        time hold one role.
    cost
        ``(k, n_roles)`` cost of each role per unit of weight (the same for every
        fragment of a chain: pooled over it).
    chain
        ``(k,)`` chain id of each fragment.
    weight
        ``(k,)`` weight of each fragment's evidence.
    start, stop
        ``(k,)`` first frame and one past the last of each fragment.
    max_passes
        Rounds of exchanges (each round takes the best pairs first).
    max_chains
        Most chains one exchange may involve.

    Returns
    -------
    ``(k,)`` the roles, exchanged chain by chain; a chain whose fragments do not all
    hold one role is never exchanged.
    """
    marker = marker.copy()
    k = marker.size
    if k < 2:
        return marker
    ids, chain_of = np.unique(chain, return_inverse=True)
    n_chains = ids.size
    # A chain's role: the one all its fragments hold, else -1 (not exchanged).
    low = np.full(n_chains, np.iinfo(np.int64).max)
    high = np.full(n_chains, -2)
    np.minimum.at(low, chain_of, marker)
    np.maximum.at(high, chain_of, marker)
    role = np.where(low == high, high, -1)
    chain_weight = np.bincount(chain_of, weight, minlength=n_chains)
    first = np.zeros(n_chains, dtype=np.int64)
    first[chain_of[::-1]] = np.arange(k)[::-1]
    chain_cost = cost[first]  # (n_chains, n_roles)
    # Chains seen together (any two of their fragments overlap in time).
    seen_with = (start[:, None] < stop[None, :]) & (start[None, :] < stop[:, None])
    together = np.zeros((n_chains, n_chains), dtype=bool)
    a, b = np.nonzero(seen_with)
    together[chain_of[a], chain_of[b]] = True
    np.fill_diagonal(together, False)
    del seen_with, a, b

    def component(c1: int, c2: int, r1: int, r2: int) -> list[int] | None:
        """Chains that must exchange ``r1`` and ``r2`` with ``c1`` and ``c2``."""
        found = {c1, c2}
        todo = [c1, c2]
        while todo:
            c = todo.pop()
            for o in np.flatnonzero(together[c]).tolist():
                if o in found or role[o] not in (r1, r2):
                    continue
                if len(found) == max_chains:
                    return None
                found.add(o)
                todo.append(o)
        # A chain of mixed roles holding r1 or r2 beside them blocks the exchange.
        near = np.flatnonzero(together[list(found)].any(axis=0))
        mixed = near[role[near] < 0]
        for o in mixed.tolist():
            if np.isin(marker[chain_of == o], (r1, r2)).any():
                return None
        return sorted(found)

    pa, pb = np.nonzero(np.triu(together))
    keep = (role[pa] >= 0) & (role[pb] >= 0) & (role[pa] != role[pb])
    pa, pb = pa[keep], pb[keep]
    for _ in range(max_passes):
        if pa.size == 0:
            break
        ra, rb = role[pa], role[pb]
        gain = chain_weight[pa] * (chain_cost[pa, ra] - chain_cost[pa, rb]) + chain_weight[pb] * (
            chain_cost[pb, rb] - chain_cost[pb, ra]
        )
        gain = np.where(np.isfinite(gain), gain, -np.inf)
        swapped = False
        for i in np.argsort(-gain, kind="stable").tolist():
            if gain[i] <= 0:
                break
            c1, c2 = int(pa[i]), int(pb[i])
            r1, r2 = int(role[c1]), int(role[c2])
            if r1 != ra[i] or r2 != rb[i]:
                continue  # changed by an exchange of this pass
            chains = component(c1, c2, r1, r2)
            if chains is None:
                continue
            cs = np.array(chains)
            old = role[cs]
            new = np.where(old == r1, r2, r1)
            total = float(np.sum(chain_weight[cs] * (chain_cost[cs, old] - chain_cost[cs, new])))
            if not total > 0:
                continue
            role[cs] = new
            flip = np.isin(chain_of, cs)
            marker[flip] = np.where(marker[flip] == r1, r2, r1)
            swapped = True
        if not swapped:
            break
    return marker
