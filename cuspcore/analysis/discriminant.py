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
from dataclasses import dataclass, field, replace
from fractions import Fraction

from .. import msolve
from ..arith.exact import Bounds, i_add, i_sq, sqrt_interval, to_ratio
from ..errors import DegenerateGeometry, MsolveError, PositiveDimensional
from ..model import VARIABLES, Geometry, dv_determinant, gradient
from .cusp import own_boxes

__all__ = ["DVPoint", "DVSolutions", "SharedDV", "dv_polynomials", "dv_system", "dv_solutions",
           "discriminant_variety"]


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
        return [to_ratio(self.lo), to_ratio(self.hi)]


def dv_polynomials(g: Geometry, minors=(0, 1), combination: random.Random | None = None) -> list:
    """The D_k for the chosen minors M_k; with ``combination``, two random integer combinations
    of all four D_k instead (a fallback when the chosen pair leaves a positive-dimensional set)."""
    eq = g.equations
    grads = [gradient(e) for e in eq.E]
    if combination is None:
        return [dv_determinant(grads, eq.J, eq.M[k], gradient) for k in minors]
    D = [dv_determinant(grads, eq.J, eq.M[k], gradient) for k in range(4)]
    return [sum((combination.randint(1, 97) * d for d in D), 0 * D[0]) for _ in range(2)]


def dv_system(g: Geometry, **choice) -> list:
    """The DV system sent to msolve: the cusp curve's generators and the D_k (``choice`` as for
    ``dv_polynomials``), reduced modulo the curve's generators (same ideal, smaller input)."""
    eq = g.equations
    reduced = (eq.reduce(d) for d in dv_polynomials(g, **choice))
    return [*eq.solving_curve, *(d for d in reduced if not d.is_zero())]  # 0 generates nothing


def _rho1_interval(box, bits: int) -> Bounds:
    r = i_add(i_sq(box.interval(0)), i_sq(box.interval(1)))
    return sqrt_interval(r, bits)


def _dv_boxes(g: Geometry, workers: int, timeout: float | None, precision: int):
    """Boxes of the DV system's real solutions and the minors k whose D_k vanish on all of them."""
    attempts = [dict(minors=(0, 1)), dict(minors=(2, 3)), dict(combination=random.Random(1)),
                dict(combination=random.Random(2))]
    for attempt in attempts:
        try:
            boxes = msolve.real_solutions(VARIABLES, dv_system(g, **attempt),
                                          precision=precision, threads=workers, timeout=timeout)
            return boxes, attempt.get("minors", ())
        except PositiveDimensional:
            continue
    raise DegenerateGeometry("the critical set of rho1 on the cusp curve is not finite "
                             "(the DV system stays positive-dimensional with every choice of "
                             "minors): this design is degenerate, e.g. platform similar to base")


@dataclass(frozen=True)
class DVSolutions:
    """The DV points with, for each, the isolating boxes (x, y, c, s, b) of its solutions, and
    the minors k for which D_k vanishes exactly at every solution.  ``origin``: the solutions
    whose box holds B1 = A1 (x = y = 0; rho1 = 0, not a DV point rho1 > 0).  The real points of
    the cusp curve with B1 = A1 are solutions of the DV system (grad(x^2+y^2) = 0 there), so
    ``origin == 0`` proves that the cusp curve has no real point over rho1 = 0."""
    points: tuple[DVPoint, ...]
    boxes: tuple[tuple, ...]
    vanishing: tuple[int, ...]
    origin: int = 0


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


def _groups(g: Geometry, boxes, precision: int):
    """This robot's DV solutions (sign(b) = sigma, rho1 > 0) grouped by overlapping rho1, and
    the number of its solutions whose box holds B1 = A1."""
    found, origin = [], 0
    for box in own_boxes(g, boxes):
        (xl, xh), (yl, yh) = box.interval(0), box.interval(1)
        if xl <= 0 <= xh and yl <= 0 <= yh:
            origin += 1
            continue  # B1 = A1: rho1 = 0, which is always a boundary
        found.append((_rho1_interval(box, precision + 32), box))
    found.sort(key=lambda ib: ib[0])
    return _clusters(found), origin


class SharedDV:
    """The DV system of a design, solved at most once per precision for all the orientations it
    holds.  With b^2 = beta (b3y irrational) one system holds both platform orientations
    (b > 0: sigma = +1, b < 0: sigma = -1), so each msolve call serves both; with a rational
    b3y the system holds only ``g``'s orientation.  The precision (128 bits, then 512 when this
    orientation's rho1 intervals overlap) is decided per orientation, exactly as for one robot
    alone: an orientation's result is the same whether the other one is asked for or not.  A
    failed call raises its exception to every orientation that needs that call."""

    PRECISIONS = (128, 512)

    def __init__(self, g: Geometry, *, workers: int = 1, timeout: float | None = None):
        self.g, self.workers, self.timeout = g, workers, timeout
        self._calls: dict = {}    # precision -> (boxes, vanishing) or the exception raised
        self._grouped: dict = {}  # (sigma, precision) -> groups

    def holds(self, sigma: int) -> bool:
        return sigma == self.g.sigma or self.g.b3y_rational is None

    def _call(self, precision: int):
        if precision not in self._calls:
            try:
                self._calls[precision] = _dv_boxes(self.g, self.workers, self.timeout, precision)
            except (ArithmeticError, MsolveError) as exc:
                self._calls[precision] = exc
        result = self._calls[precision]
        if isinstance(result, BaseException):
            raise result
        return result

    def _groups(self, sigma: int, precision: int):
        key = (sigma, precision)
        if key not in self._grouped:
            boxes, _ = self._call(precision)
            self._grouped[key] = _groups(replace(self.g, sigma=sigma), boxes, precision)
        return self._grouped[key]

    def solutions(self, sigma: int) -> DVSolutions:
        """The DV points rho1 > 0 of the robot with orientation ``sigma`` (as ``dv_solutions``)."""
        if not self.holds(sigma):
            raise ValueError(f"sigma: {sigma} is not held by this DV system (b3y is rational)")
        for precision in self.PRECISIONS:
            groups, origin = self._groups(sigma, precision)
            if all(len(members) == 1 for *_, members in groups):
                break
        points = tuple(DVPoint(lo, hi, len(members)) for lo, hi, members in groups)
        return DVSolutions(points, tuple(tuple(members) for *_, members in groups),
                           self._call(precision)[1], origin)

    def span(self, sigma: int) -> tuple[Fraction, Fraction] | None:
        """(smallest lo, largest hi) of the DV points of ``sigma`` over the calls made so far,
        without a new msolve call; None when there are none (or those calls failed).  Every DV
        value rho1 > 0 of ``sigma`` lies in [lo, hi], whatever the precision finally used."""
        spans = []
        for precision in self.PRECISIONS:
            if precision in self._calls:
                try:
                    groups, _ = self._groups(sigma, precision)
                except (ArithmeticError, MsolveError):
                    return None
                if groups:
                    spans.append((groups[0][0], max(hi for _, hi, _ in groups)))
        if not spans:
            return None
        return min(lo for lo, _ in spans), max(hi for _, hi in spans)


def dv_solutions(g: Geometry, *, workers: int = 1, timeout: float | None = None) -> DVSolutions:
    """The DV points rho1 > 0 of this robot, sorted, as pairwise disjoint exact intervals.

    Guarantee: every real critical value of rho1 on C and every real singular point of C with
    sign(b) = sigma lies in one returned interval, and the intervals are disjoint.  A point
    with ``solutions == 1`` is one DV value (certified); with more, that many DV solutions
    whose rho1 could not be told apart at 2^-512.  Raises ``DegenerateGeometry`` for degenerate
    designs (positive-dimensional critical set)."""
    return SharedDV(g, workers=workers, timeout=timeout).solutions(g.sigma)


def discriminant_variety(g: Geometry, *, workers: int = 1, timeout: float | None = None
                         ) -> tuple[DVPoint, ...]:
    """The DV points rho1 > 0 (see ``dv_solutions`` for the guarantee)."""
    return dv_solutions(g, workers=workers, timeout=timeout).points
