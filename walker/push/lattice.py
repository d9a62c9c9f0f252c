"""The threshold search on a force lattice, as pure logic over known outcomes (no simulation).

Forces are ``k * resolution`` for whole numbers k. The sequential search doubles k from a start
value until the robot falls, then bisects the last survive/fall bracket until its two ends are one
lattice step apart: ``replay`` says which k it needs next given the outcomes known so far.
``speculate`` lists the k it may need after that, breadth-first over its possible outcomes
("survive" first), so that parallel workers can run them before they are asked for; since the
search is replayed over everything known, its answer does not depend on how many ran.

``replay_from`` is the same search warm-started from a guess g (a neighbouring cell's threshold in
a map): it tries g, then steps away from it by s, 2 s, 4 s, ... lattice steps (s = ``step``, the
first step) until the outcome changes, then bisects. Both end on a simulated pair "k survives,
k + 1 falls". What is guaranteed: if every force either search simulates is ordered (each one
survived below each one fallen; in particular if survival is monotone in the force), both name
the same k. Proof: the cold k survived and the warm k + 1 fell, so cold k < warm k + 1, and the
other way round. Where the outcome is not monotone (a push survived above one that fell), they
may name different transitions, each of them real. The bracket search itself cannot notice: the
forces it visits are ordered by construction.
"""

from __future__ import annotations

from collections import deque

__all__ = ["next_force", "replay", "replay_from", "speculate"]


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
    return _bisect(outcome, lo, hi)


def replay_from(
    outcome: dict[int, bool], guess: int, cap: int, step: int = 1
) -> tuple[int | None, int, int]:
    """The search warm-started at ``guess``, replayed over known outcomes (k -> survived): its
    first step away from the guess is ``step`` lattice steps (at least 1), doubled each time.

    Returns (next k to simulate or None when done, lo, hi) as ``replay`` does.
    """
    k = min(max(guess, 0), cap)
    if k not in outcome:
        return k, -1, -1
    step = max(1, step)
    if outcome[k]:  # survived: step up, doubling the step, until a fall
        lo = k
        while True:
            if lo >= cap:
                return None, lo, -1  # survives the largest allowed push
            hi = min(lo + step, cap)
            if hi not in outcome:
                return hi, lo, -1
            if not outcome[hi]:
                break
            lo, step = hi, 2 * step
    else:  # fell: step down, doubling the step, until a survival
        hi = k
        while True:
            if hi == 0:
                return None, -1, 0  # falls without a push
            lo = max(hi - step, 0)
            if lo not in outcome:
                return lo, -1, hi
            if outcome[lo]:
                break
            hi, step = lo, 2 * step
    return _bisect(outcome, lo, hi)


def next_force(
    outcome: dict[int, bool], start: int, cap: int, guess: int | None = None, step: int = 1
) -> tuple[int | None, int, int]:
    """``replay_from(guess, step)`` when there is a guess, else the cold ``replay(start)``."""
    if guess is None:
        return replay(outcome, start, cap)
    return replay_from(outcome, guess, cap, step)


def speculate(
    outcome: dict[int, bool],
    start: int,
    cap: int,
    n: int,
    skip: frozenset[int] = frozenset(),
    guess: int | None = None,
    step: int = 1,
) -> list[int]:
    """The next ``n`` distinct forces the sequential search (``next_force``) may ask for,
    breadth-first over its possible outcomes ("survive" first), leaving out those in ``skip``
    (already running)."""
    queries: list[int] = []
    frontier = deque([outcome])
    pops = 0
    while frontier and len(queries) < n and pops < 64 * (n + len(skip)):
        known = frontier.popleft()
        pops += 1
        k = next_force(known, start, cap, guess, step)[0]
        if k is None:
            continue
        if k not in queries and k not in skip:
            queries.append(k)
        frontier.append({**known, k: True})
        frontier.append({**known, k: False})
    return queries


def _bisect(outcome: dict[int, bool], lo: int, hi: int) -> tuple[int | None, int, int]:
    """Bisection between a survival at ``lo`` and a fall at ``hi`` over known outcomes."""
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if mid not in outcome:
            return mid, lo, hi
        if outcome[mid]:
            lo = mid
        else:
            hi = mid
    return None, lo, hi
