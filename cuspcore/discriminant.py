"""The discriminant variety (DV) of the cusp curve C with respect to rho1.

Over bounded rho1 the real part of C is compact, so the number of real cusps of a slice can
only change at a real critical value of rho1 on C or at a real singular point of C.  At such a
point the gradients of E4, J, M_k and x^2+y^2 are linearly dependent for every k, so both
D_k = det[grad E4; grad J; grad M_k; grad(x^2+y^2)] (k = 1, 2) vanish: the real solutions of
{C, D_1, D_2} (zero-dimensional for generic designs) contain every DV point.  A candidate that is
not critical is harmless: the counts on both of its sides are then equal.

Distinct DV solutions may share their value of rho1 (a symmetric design, e.g. an isosceles
base with an equilateral platform, maps a DV solution to another one with the same rho1).
Solutions whose rho1 enclosures still overlap at 2^-512 form one boundary that records how many
solutions it holds; the claim made is then exactly what is certified: the DV lies in the union of
the boundaries' intervals, and the counts hold on the gaps between them.
"""
from __future__ import annotations

import random
from dataclasses import dataclass, field
from fractions import Fraction

from . import msolve
from .cusp import own_boxes
from .errors import DegenerateGeometry
from .exact import Interval, i_add, i_sq, sqrt_interval, to_str
from .model import VARIABLES, Geometry, _det, gradient

__all__ = ["DVPoint", "dv_polynomials", "discriminant_variety"]


@dataclass(frozen=True, order=True)
class DVPoint:
    """One point rho1 > 0 of the DV, known by an exact isolating interval [lo, hi].  ``solutions``
    > 1: that many DV solutions whose rho1 agree to 2^-512 (equal, as symmetry makes them)."""
    lo: Fraction
    hi: Fraction
    solutions: int = field(default=1, compare=False)

    @property
    def value(self) -> float:
        return float((self.lo + self.hi) / 2)

    def exact(self) -> list[str]:
        return [to_str(self.lo), to_str(self.hi)]


def dv_polynomials(g: Geometry, minors=(0, 1), combination: random.Random | None = None) -> list:
    """The D_k for the chosen minors M_k; with ``combination``, two random integer combinations
    of all four D_k instead (a fallback when the chosen pair leaves a positive-dimensional set)."""
    eq = g.equations
    fixed = [gradient(eq.E[3]), gradient(eq.J)]
    radial = gradient(eq.E[0])
    D = [_det(fixed + [gradient(eq.M[k]), radial]) for k in range(4)]
    if combination is None:
        return [D[k] for k in minors]
    return [sum((combination.randint(1, 97) * d for d in D), 0 * D[0]) for _ in range(2)]


def _rho1_interval(box, bits: int) -> Interval:
    r = i_add(i_sq(box.interval(0)), i_sq(box.interval(1)))
    return sqrt_interval(r, bits)


def _dv_boxes(g: Geometry, threads: int, timeout: float | None, precision: int):
    """Boxes of the DV system's real solutions and the minors k whose D_k vanish on all of them."""
    eq = g.equations
    attempts = [dict(minors=(0, 1)), dict(minors=(2, 3)), dict(combination=random.Random(1)),
                dict(combination=random.Random(2))]
    for attempt in attempts:
        try:
            boxes = msolve.real_solutions(VARIABLES, [*eq.cusp_curve, *dv_polynomials(g, **attempt)],
                                          precision=precision, threads=threads, timeout=timeout)
            return boxes, attempt.get("minors", ())
        except msolve.PositiveDimensional:
            continue
    raise DegenerateGeometry("the critical set of rho1 on the cusp curve is not finite "
                             "(the DV system stays positive-dimensional with every choice of "
                             "minors): this design is degenerate, e.g. platform similar to base")


@dataclass(frozen=True)
class DVSolutions:
    """The DV points with, for each, the isolating boxes (x, y, c, s, b) of its solutions, and
    the minors k for which D_k vanishes exactly at every solution."""
    points: tuple[DVPoint, ...]
    boxes: tuple[tuple, ...]
    vanishing: tuple[int, ...]


def _clusters(found):
    """Groups (interval, box) pairs sorted by lo into runs of overlapping intervals."""
    groups = []
    for (lo, hi), box in found:
        if groups and lo <= groups[-1][1]:
            groups[-1][1] = max(groups[-1][1], hi)
            groups[-1][2].append(box)
        else:
            groups.append([lo, hi, [box]])
    return groups


def dv_solutions(g: Geometry, *, threads: int = 1, timeout: float | None = None) -> DVSolutions:
    """The DV points rho1 > 0 of this robot, sorted, as pairwise disjoint exact intervals.

    Guarantee: every real critical value of rho1 on C and every real singular point of C with
    sign(b) = sigma lies in one returned interval, and the intervals are disjoint.  A point
    with ``solutions == 1`` is one DV value (certified); with more, that many DV solutions
    whose rho1 could not be told apart at 2^-512.  Raises ``DegenerateGeometry`` for degenerate
    designs (positive-dimensional critical set)."""
    for precision in (128, 512):
        boxes, vanishing = _dv_boxes(g, threads, timeout, precision)
        found = []
        for box in own_boxes(g, boxes):
            (xl, xh), (yl, yh) = box.interval(0), box.interval(1)
            if xl <= 0 <= xh and yl <= 0 <= yh:
                continue  # B1 = A1: rho1 = 0, which is always a boundary
            found.append((_rho1_interval(box, precision + 32), box))
        found.sort(key=lambda ib: ib[0])
        groups = _clusters(found)
        if all(len(members) == 1 for *_, members in groups):
            break
    points = tuple(DVPoint(lo, hi, len(members)) for lo, hi, members in groups)
    return DVSolutions(points, tuple(tuple(members) for *_, members in groups), vanishing)


def discriminant_variety(g: Geometry, *, threads: int = 1, timeout: float | None = None
                         ) -> tuple[DVPoint, ...]:
    """The DV points rho1 > 0 (see ``dv_solutions`` for the guarantee)."""
    return dv_solutions(g, threads=threads, timeout=timeout).points
