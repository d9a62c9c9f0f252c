"""The threshold search on a force lattice, as pure logic over known outcomes (no simulation).

Forces are ``k * resolution`` for whole numbers k. The sequential search doubles k from a start
value until the robot falls, then bisects the last survive/fall bracket until its two ends are one
lattice step apart: ``replay`` says which k it needs next given the outcomes known so far.
``speculate`` lists the k it may need after that, breadth-first over its possible outcomes
("survive" first), so that parallel workers can run them before they are asked for; since the
search is replayed over everything known, its answer does not depend on how many ran.
"""

from __future__ import annotations

from collections import deque

__all__ = ["replay", "speculate"]


def replay(outcome: dict[int, bool], start: int, cap: int) -> tuple[int | None, int, int]:
    """The sequential search replayed over known outcomes (k -> survived).

    Returns (next k to simulate or None when done, lo, hi): lo survived, hi fell (when known).
    """
    k = start
    if k not in outcome:
        return k, -1, -1
    if outcome[k]:  # survived: double until a fall
        lo = k
        while True:
            if lo >= cap:
                return None, lo, -1  # survives the largest allowed push
            hi = min(2 * lo, cap)
            if hi not in outcome:
                return hi, lo, -1
            if not outcome[hi]:
                break
            lo = hi
    else:  # fell: halve until a survival
        hi = k
        while True:
            if hi == 0:
                return None, -1, 0  # falls without a push
            lo = hi // 2
            if lo not in outcome:
                return lo, -1, hi
            if outcome[lo]:
                break
            hi = lo
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if mid not in outcome:
            return mid, lo, hi
        if outcome[mid]:
            lo = mid
        else:
            hi = mid
    return None, lo, hi


def speculate(
    outcome: dict[int, bool], start: int, cap: int, n: int, skip: frozenset[int] = frozenset()
) -> list[int]:
    """The next ``n`` distinct forces the sequential search may ask for, breadth-first over its
    possible outcomes ("survive" first), leaving out those in ``skip`` (already running)."""
    queries: list[int] = []
    frontier = deque([outcome])
    pops = 0
    while frontier and len(queries) < n and pops < 64 * (n + len(skip)):
        known = frontier.popleft()
        pops += 1
        k = replay(known, start, cap)[0]
        if k is None:
            continue
        if k not in queries and k not in skip:
            queries.append(k)
        frontier.append({**known, k: True})
        frontier.append({**known, k: False})
    return queries
