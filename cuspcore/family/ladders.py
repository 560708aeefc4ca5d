"""The ladder of every segment of a family by arithmetic, from the ladder at t = 0 and the events.

Write the ladder as Count(rho1) = c_0 + sum of the crossings s_i of the DV points v_i < rho1
(docs/design.md section 11).  Along certified tubes the order of the DV points is fixed and each
s_i constant, so the ladder changes only at events: a swap exchanges two adjacent DV points; a
death (a fold seen from its left) removes an adjacent pair, a birth (a fold seen from its right)
inserts one, (+2 below, -2 above) at a fold of rho1 on the cusp curve (a minimum and a maximum
merging), either way round at a singular point of the cusp curve (one critical point on each of
the two branches it resolves into: a minimum below a maximum, or a maximum below a minimum).
``replay`` applies the events to the ordered labels and steps of t = 0 and returns the ladder
of every segment; an event that does not fit (a swap of points that are not adjacent, a pair
whose crossings are not those its event allows) is an ``Inconsistent`` error: the segments
after it are then in doubt, and the family re-derives them by exact analyses.
"""
from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Change", "Inconsistent", "replay", "counts_of", "FOLD_PAIRS", "SINGULAR_PAIRS"]

FOLD_PAIRS = ((2, -2),)                  # a fold of rho1 on the cusp curve
SINGULAR_PAIRS = ((2, -2), (-2, 2))      # at a singular point of the cusp curve


class Inconsistent(ValueError):
    """The events do not fit the ladder (the message says which and why)."""


@dataclass(frozen=True)
class Change:
    """One event for the arithmetic: ``kind`` "swap" (labels: the two points), "death" (the
    lower and upper point of the pair that merges) or "birth" (the new lower and upper labels,
    inserted just above the point ``after``, None: below every point); ``pairs``: the crossings
    (lower, upper) the pair of a death or birth may have."""
    kind: str
    labels: tuple
    after: int | None = None
    pairs: tuple = FOLD_PAIRS


def counts_of(c0: int, order: list[int], steps: dict[int, int]) -> tuple[int, ...]:
    """The ladder: c_0, then the count after each DV point of ``order``."""
    out, c = [c0], c0
    for label in order:
        c += steps[label]
        out.append(c)
    return tuple(out)


def replay(c0: int, order: list[int], steps: dict[int, int], changes) -> list[tuple]:
    """The ladder of each segment: before the first change, then after each (len(changes) + 1
    ladders).  ``order``: the labels of the DV points at t = 0 in increasing rho1; ``steps``:
    label -> crossing (+2, -2, 0), which may also hold those of points born later (a born pair
    must have crossings among its change's ``pairs``; one not known is the opposite of the
    other's, both not known those of a fold).  Raises ``Inconsistent`` at the first change that
    does not fit, naming it."""
    order, steps = list(order), dict(steps)
    out = [counts_of(c0, order, steps)]
    for n, ch in enumerate(changes, 1):
        if ch.kind == "swap":
            p, q = ch.labels
            if p not in order or q not in order:
                raise Inconsistent(f"event {n}: swap of {p} and {q}, not both alive")
            i, j = sorted((order.index(p), order.index(q)))
            if j != i + 1:
                raise Inconsistent(f"event {n}: swap of {p} and {q}, not adjacent")
            order[i], order[j] = order[j], order[i]
        elif ch.kind == "death":
            lo, hi = ch.labels
            if lo not in order or hi not in order:
                raise Inconsistent(f"event {n}: death of {lo} and {hi}, not both alive")
            i = order.index(lo)
            if i + 1 >= len(order) or order[i + 1] != hi or \
                    (steps[lo], steps[hi]) not in ch.pairs:
                raise Inconsistent(f"event {n}: death of {lo} and {hi}: not an adjacent "
                                   f"pair with crossings {' or '.join(map(str, ch.pairs))}")
            del order[i:i + 2]
        elif ch.kind == "birth":
            lo, hi = ch.labels
            if lo in order or hi in order:
                raise Inconsistent(f"event {n}: birth of {lo} and {hi}, already alive")
            # a crossing not known (a partner's) is the opposite of the other's; both unknown,
            # they are a fold's (+2, -2), and undecided where the pair may be either
            if lo in steps or hi in steps:
                known = steps[lo] if lo in steps else -steps[hi]
                steps.setdefault(lo, known)
                steps.setdefault(hi, -known)
            elif len(ch.pairs) == 1:
                steps[lo], steps[hi] = ch.pairs[0]
            else:
                raise Inconsistent(f"event {n}: birth of {lo} and {hi} at a singular point of "
                                   "the cusp curve, neither crossing known")
            if (steps[lo], steps[hi]) not in ch.pairs:
                raise Inconsistent(f"event {n}: birth of {lo} and {hi}: their crossings are "
                                   f"({steps[lo]}, {steps[hi]}), not "
                                   f"{' or '.join(map(str, ch.pairs))}")
            if ch.after is not None and ch.after not in order:
                raise Inconsistent(f"event {n}: birth above {ch.after}, which is not alive")
            i = 0 if ch.after is None else order.index(ch.after) + 1
            order[i:i] = [lo, hi]
        else:
            raise Inconsistent(f"event {n}: unknown kind {ch.kind!r}")
        out.append(counts_of(c0, order, steps))
    return out
