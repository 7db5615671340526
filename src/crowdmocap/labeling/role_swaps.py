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

The greedy order also leaves fragments without a role that a move of one of its
neighbours would have freed: ``N`` named ``R`` for a few seconds, the true ``R``
appears before it ends and the next ``N`` before the true ``R`` ends, so neither role
is free for it (measured on an independent 16-person circle: 156 samples of one
walker's ``R`` left unassigned this way). :func:`free_roles` moves the fragments
holding one of two exchangeable roles (``R`` and ``N``, which look alike and which
the estimate does not mind swapped) to the other when that frees a role for a
fragment left without one.
"""

from __future__ import annotations

import numpy as np

from crowdmocap.labeling._tables import FloatArray, IntArray

__all__ = ["free_roles", "swap_overlapping_chains"]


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


def free_roles(
    marker: IntArray,
    left_out: np.ndarray,
    cost: FloatArray,
    usable: np.ndarray,
    weight: FloatArray,
    start: IntArray,
    stop: IntArray,
    *,
    roles: tuple[int, int] = (2, 3),
    max_moves: int = 12,
) -> IntArray:
    """Roles after giving fragments left without one a role their neighbours free.

    Parameters
    ----------
    marker
        ``(k,)`` role of each fragment (-1 none); no two fragments seen at the same
        time hold one role.
    left_out
        ``(k,)`` fragments that fit a role but found none free.
    cost
        ``(k, n_roles)`` cost of each role per unit of weight.
    usable
        ``(k,)`` fragments that fit one of ``roles`` well enough to hold either (the
        two look alike: which is which is the uncertain part).
    weight
        ``(k,)`` weight of each fragment's evidence (the order: heaviest first).
    start, stop
        ``(k,)`` first frame and one past the last of each fragment.
    roles
        The two exchangeable roles.
    max_moves
        Most fragments that may change role to free one.

    Returns
    -------
    ``(k,)`` the roles. A fragment left out takes one of ``roles`` when the fragments
    holding it on its frames can take the other: they exchange the two roles, and so
    does every fragment that then clashes with one of them, as long as the exchange
    reaches at most ``max_moves`` fragments, all ``usable``, and leaves the role free
    on the fragment's frames. Of the two roles, the one whose exchange costs less is
    taken.
    """
    marker = marker.copy()

    def overlapping(g: int, role: int) -> IntArray:
        return np.flatnonzero((marker == role) & (start < stop[g]) & (stop > start[g]))

    def exchange(f: int, r: int) -> list[int] | None:
        """Fragments that exchange ``roles`` for ``f`` to take ``r`` (None: impossible)."""
        moved: set[int] = set()
        todo = overlapping(f, r).tolist()
        while todo:
            g = todo.pop()
            if g in moved:
                continue
            new = roles[1] if marker[g] == roles[0] else roles[0]
            if len(moved) == max_moves or not usable[g]:
                return None
            moved.add(g)
            todo.extend(o for o in overlapping(g, new).tolist() if o not in moved)
        # f must not clash with a fragment that takes r in the exchange.
        for g in moved:
            if marker[g] != r and start[g] < stop[f] and stop[g] > start[f]:
                return None
        return sorted(moved)

    for f in np.flatnonzero(left_out)[np.argsort(-weight[left_out], kind="stable")].tolist():
        if not usable[f]:
            continue
        best: tuple[float, int, list[int]] | None = None
        for r in roles:
            moved = exchange(f, r)
            if moved is None:
                continue
            g = np.array(moved, dtype=np.int64)
            new = np.where(marker[g] == roles[0], roles[1], roles[0])
            added = weight[f] * cost[f, r] + float(
                np.sum(weight[g] * (cost[g, new] - cost[g, marker[g]]))
            )
            if np.isfinite(added) and (best is None or added < best[0]):
                best = (added, r, moved)
        if best is not None:
            _, r, moved = best
            g = np.array(moved, dtype=np.int64)
            marker[g] = np.where(marker[g] == roles[0], roles[1], roles[0])
            marker[f] = r
    return marker
