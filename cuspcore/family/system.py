"""The DV system along a segment of designs: the model of ``cuspcore.model`` with the design moving.

A design is the vector p = (A2x, A3x, A3y, d1, d2, d3) with an orientation sigma.  Along the
segment p(t) = p0 + t dp (exact rationals, t in [0, 1]) the model of ``cuspcore.model`` becomes
polynomial once the platform coordinates are unknowns too: variables (x, y, c, s, b, b3x, t)
with

    BX = 2 d1(t) b3x - (d1(t)^2 + d3(t)^2 - d2(t)^2) = 0,     B = b^2 + b3x^2 - d3(t)^2 = 0

(b3x and b^2 = beta are those of the design p(t)), and E1..E4, J, M_k, D_k built by the same
functions as for one design (``model.legs``, ``cusp_determinants``, ``dv_determinant``), with
A2x(t), A3x(t), A3y(t), d1(t) linear in t.  At a rational t and with b3x substituted, they
*are* the polynomials of the design p(t) (``tests/cuspcore/test_family.py`` checks it at t = 0
and 1 with flint).

Local system of one DV point (docs/design.md section 9): G_k = (E4, J, M_k, D_k, BX, B) in
Z = (x, y, c, s, b, b3x) at fixed t.  A DV point at which G_k is regular moves smoothly with t.
"""
from __future__ import annotations

from fractions import Fraction
from functools import cached_property

import flint

from ..arith.balls import arb_precision, ball, bounds, fmpq as _q
from ..arith.exact import Bounds
from ..arith.enclosure import BoxPoint, Majorant, box_point
from ..arith.floats import FloatPolynomials
from ..errors import GeometryError
from ..model import Coefficients, Geometry, cusp_determinants, dv_determinant, legs

__all__ = ["PARAMS", "SEG_VARIABLES", "SegmentSystem", "ExactLocal", "design_vector",
           "similar_designs", "vertex_designs", "edge_designs", "leg_terms"]

PARAMS = Geometry.FIELDS                       # A2x, A3x, A3y, d1, d2, d3
SEG_VARIABLES = ("x", "y", "c", "s", "b", "b3x", "t")
POSE = SEG_VARIABLES[:4]


def design_vector(g: Geometry) -> tuple[Fraction, ...]:
    """(A2x, A3x, A3y, d1, d2, d3) of ``g`` (exact)."""
    return tuple(getattr(g, f) for f in PARAMS)


def gradient(p) -> list:
    """The derivatives of p in the pose (x, y, c, s)."""
    return [p.derivative(v) for v in POSE]


class SegmentSystem:
    """The exact polynomials of the designs p(t) = p0 + t dp, in Q[x, y, c, s, b, b3x, t].

    Attributes: ``E`` (E1..E4 as in ``PoseEquations``: squared distances), ``J``, ``M`` (the
    four minors), ``D`` (the four D_k of ``dv_polynomials``), ``BX`` and ``B`` (the platform
    equations above).  ``local(k)`` is G_k = (E4, J, M_k, D_k, BX, B)."""

    def __init__(self, p0, dp, sigma: int):
        self.p0 = tuple(Fraction(v) for v in p0)
        self.dp = tuple(Fraction(v) for v in dp)
        self.sigma = sigma
        ctx = self.ctx = flint.fmpq_mpoly_ctx.get(SEG_VARIABLES, "degrevlex")
        x, y, c, s, b, bx, t = ctx.gens()
        A2x, A3x, A3y, d1, d2, d3 = (_q(a) + _q(d) * t for a, d in zip(self.p0, self.dp))
        E = legs((x, y, c, s), Coefficients(A2x, A3x, A3y, d1, bx, b))
        J, M, grads = cusp_determinants(E, gradient)
        D = tuple(dv_determinant(grads, J, M[k], gradient) for k in range(4))
        self.E, self.J, self.M, self.D = E, J, M, D
        self.BX = 2 * d1 * bx - (d1 ** 2 + d3 ** 2 - d2 ** 2)
        self.B = b ** 2 + bx ** 2 - d3 ** 2

    @classmethod
    def between(cls, g0: Geometry, g1: Geometry) -> "SegmentSystem":
        """The segment from g0 (t = 0) to g1 (t = 1); both must have the same sigma."""
        if g0.sigma != g1.sigma:
            raise GeometryError("a family joins two designs of the same sigma")
        p0, p1 = design_vector(g0), design_vector(g1)
        return cls(p0, [b - a for a, b in zip(p0, p1)], g0.sigma)

    @classmethod
    def along(cls, g: Geometry, direction) -> "SegmentSystem":
        """p(t) = p(g) + t * direction (a dict {param: value} or a 6-vector): d/dt at t = 0 is
        the directional derivative along ``direction``."""
        if isinstance(direction, dict):
            unknown = set(direction) - set(PARAMS)
            if unknown:
                raise ValueError(f"direction: unknown parameters {sorted(unknown)}")
            direction = [direction.get(f, 0) for f in PARAMS]
        return cls(design_vector(g), direction, g.sigma)

    def design(self, t) -> tuple[Fraction, ...]:
        t = Fraction(t)
        return tuple(a + t * d for a, d in zip(self.p0, self.dp))

    def geometry(self, t) -> Geometry:
        """The exact design p(t) (validated: raises ``GeometryError`` when it is not a robot)."""
        return Geometry(*self.design(t), self.sigma)

    def local(self, k: int) -> tuple:
        return (self.E[3], self.J, self.M[k], self.D[k], self.BX, self.B)

    @cached_property
    def _float(self) -> dict:
        return {}

    def floats(self, k: int) -> FloatPolynomials:
        """G_k evaluated in floats (value and Jacobian in the 7 variables)."""
        if k not in self._float:
            self._float[k] = FloatPolynomials(self.local(k))
        return self._float[k]

    @cached_property
    def rows_float(self) -> FloatPolynomials:
        """The gradient rows dE_1..dE_4 in X, in floats (16 polynomials)."""
        return FloatPolynomials([q for e in self.E for q in gradient(e)])

    @cached_property
    def _exact(self) -> dict:
        return {}

    def exact(self, k: int) -> "ExactLocal":
        """G_k ready for exact values and enclosures."""
        if k not in self._exact:
            self._exact[k] = ExactLocal(self, k)
        return self._exact[k]


class ExactLocal:
    """G_k, its Jacobian in the variables of its system (the 7 of a segment, or the 8 of a
    plane), the rows dE_i in X and (for folds) the second derivatives of F = (E4, J, M_k, D_k),
    ready for enclosures."""

    def __init__(self, system, k: int, variables=SEG_VARIABLES):
        self.k = k
        self.variables = tuple(variables)
        polys = system.local(k)
        self.G = [Majorant(p) for p in polys]
        names = polys[0].context().names()
        self._index = [names.index(v) for v in self.variables]
        self.dG = [[g.derivative(i) for i in self._index] for g in self.G]
        self.rows = [[Majorant(q) for q in gradient(e)] for e in system.E]
        self.degree = max(p.total_degree() for p in polys)
        self._points: dict = {}

    @cached_property
    def d2F(self):
        """d2F[i][j][l] = d^2 F_i / dX_j du_l (F the first 4 polynomials of G_k)."""
        out = [[[None] * len(self.variables) for _ in range(4)] for _ in range(4)]
        for i in range(4):
            for j in range(4):
                first = self.dG[i][self.variables.index(POSE[j])]
                for l, v in enumerate(self._index):
                    # d^2 / dX_j dX_l = d^2 / dX_l dX_j: one majorant for both
                    out[i][j][l] = out[i][l][j] if l < j else first.derivative(v)
        return out

    def point(self, z, rho, fixed: int | None = None, floats: bool = False) -> BoxPoint:
        """The box of radius ``rho`` (one, or one per variable; ``fixed``: a variable where it
        is 0) around ``z`` (one value per variable), for these polynomials (``floats``: its
        enclosures in floats, ``box_point``); the last few are kept, so that the checks made
        over the box a Krawczyk test used reuse its enclosures."""
        key = (tuple(z), tuple(rho) if isinstance(rho, (list, tuple)) else rho, fixed, floats)
        pt = self._points.get(key)
        if pt is None:
            if len(self._points) >= 8:
                self._points.pop(next(iter(self._points)))
            pt = self._points[key] = box_point(list(z), rho, self.degree, fixed, floats)
        return pt


def similar_designs(seg: SegmentSystem) -> list[Bounds]:
    """Exact enclosures of the t in [0, 1] where the design p(t) has its platform directly
    similar to its base (B_i <-> A_i, same orientation): the degenerate designs of
    docs/design.md section 4, where the DV and slice systems are positive-dimensional.

    In the plane, (A3 - A1) / (A2 - A1) = (B3 - B1) / (B2 - B1) reads A3x d1 = A2x b3x and
    A3y d1 = A2x b3y with b3y = sigma sqrt(beta); squared and cleared of denominators:
    2 A3x d1^2 = A2x (d1^2 + d3^2 - d2^2) and 4 A3y^2 d1^4 = A2x^2 (4 d1^2 d3^2 -
    (d1^2 + d3^2 - d2^2)^2), polynomials in t.  Their common real roots in [0, 1] (the gcd's,
    isolated by flint's certified complex root finding) where A3y has the sign of sigma are the
    similar designs; each is returned as rational bounds of width ~2^-60, or exactly when the
    root is rational."""
    t = flint.fmpq_poly([0, 1])
    A2x, A3x, A3y, d1, d2, d3 = (_q(a) + _q(d) * t for a, d in zip(seg.p0, seg.dp))
    w = d1 ** 2 + d3 ** 2 - d2 ** 2
    first = 2 * A3x * d1 ** 2 - A2x * w
    second = 4 * A3y ** 2 * d1 ** 4 - A2x ** 2 * (4 * d1 ** 2 * d3 ** 2 - w ** 2)
    if first.is_zero() and second.is_zero():
        return [(Fraction(0), Fraction(1))]          # similar all along (both ends refused)
    common = first.gcd(second) if not first.is_zero() else second
    if common.is_zero() or common.degree() < 1:
        return []
    out = []
    for lo, hi in _roots_in_unit(common):
        a3y = seg.p0[2] + seg.dp[2] * lo, seg.p0[2] + seg.dp[2] * hi
        if all((v > 0) == (seg.sigma > 0) and v != 0 for v in a3y):
            out.append((lo, hi))
    return out


def _roots_in_unit(poly: flint.fmpq_poly) -> list[Bounds]:
    """The real roots of ``poly`` (not zero, degree >= 1) in [0, 1], each as rational bounds
    of width ~2^-60 (clipped to [0, 1]), or exactly when it is rational: isolated by flint's
    certified complex root finding (a real root has an exactly zero imaginary part)."""
    out = []
    num = flint.fmpz_poly([int(c * poly.denom()) for c in poly.coeffs()])
    for root, _ in num.complex_roots():
        if not root.imag.contains(0) or not root.real.overlaps(flint.arb(0.5, 0.5)):   # [0, 1]
            continue
        lo, hi = bounds(root.real)
        cand = _short_rational(lo, hi)
        if poly(_q(cand)) == 0:
            lo = hi = cand
        if hi < 0 or lo > 1:
            continue
        out.append((max(lo, Fraction(0)), min(hi, Fraction(1))))
    return out


def leg_terms(A2x, A3x, A3y, d1, d2, d3) -> tuple:
    """The terms of the vertex and edge conditions (``vertex_designs``, ``edge_designs``), in
    whatever ring the six values live (exact polynomials in t, or float arrays for a chart):
    (H, C, vertex, edge) with H = 16 area^2 of the platform (Heron's), C = A2x A3y (the base's
    cross product), vertex[i] = (N_p, N_b) at vertex i + 1 (the squared sides there less the
    opposite one, the base's: twice the dot product of its sides, taken in cyclic order), and
    edge = [((i, j), d_ij^2 - |A_i A_j|^2)]."""
    zero = 0 * A2x
    base = ((zero, zero), (A2x, zero), (A3x, A3y))
    heron = 2 * (d1 ** 2 * d2 ** 2 + d2 ** 2 * d3 ** 2 + d3 ** 2 * d1 ** 2) - \
        d1 ** 4 - d2 ** 4 - d3 ** 4
    platform = (d1 ** 2 + d3 ** 2 - d2 ** 2, d1 ** 2 + d2 ** 2 - d3 ** 2,
                d2 ** 2 + d3 ** 2 - d1 ** 2)
    vertex = []
    for i in range(3):
        (ax, ay), (bx, by), (cx, cy) = base[i], base[(i + 1) % 3], base[(i + 2) % 3]
        vertex.append((platform[i], 2 * ((bx - ax) * (cx - ax) + (by - ay) * (cy - ay))))
    edge = []
    for (i, j), side in (((1, 2), d1), ((2, 3), d2), ((1, 3), d3)):
        (ax, ay), (bx, by) = base[i - 1], base[j - 1]
        edge.append(((i, j), side ** 2 - (bx - ax) ** 2 - (by - ay) ** 2))
    return heron, A2x * A3y, vertex, edge


def _leg_terms(seg: SegmentSystem) -> tuple:
    t = flint.fmpq_poly([0, 1])
    return leg_terms(*(_q(a) + _q(d) * t for a, d in zip(seg.p0, seg.dp)))


def vertex_designs(seg: SegmentSystem) -> list[tuple[int, Bounds]]:
    """(i, exact enclosure of t) for the t in [0, 1] where the design p(t) is a *vertex
    design*: the platform's angle at B_i equals the base's at A_i modulo pi (so that, with B_i
    at A_i, the platform's two sides at B_i can lie along the base's two sides at A_i).  Then
    those two poses (one the other turned by pi about A_i) are points of the cusp curve, with
    leg i of length 0 (docs/design.md section 9); i is 1, 2 or 3.  The whole segment, (i, (0,
    1)), when every design of it is one.

    With the sides at vertex i taken in cyclic order (to B_i+1, then B_i+2), the signed
    cotangents agree: N_p / (sigma sqrt(H)) = N_b / (2 A2x A3y) (``leg_terms``).  Squared, a
    polynomial in t, isolated as in ``similar_designs``, its roots kept where N_p A2x A3y and
    sigma N_b have one sign (both proven non-zero of one sign, or both exactly zero)."""
    heron, cross, vertex, _ = _leg_terms(seg)
    out = []
    for i, (n_p, n_b) in enumerate(vertex):
        poly = 4 * n_p ** 2 * cross ** 2 - n_b ** 2 * heron
        if poly.is_zero():
            out.append((i + 1, (Fraction(0), Fraction(1))))
            continue
        if poly.degree() < 1:
            continue
        for lo, hi in _roots_in_unit(poly):
            left, right = (_sign_over(p, lo, hi) for p in (n_p * cross, seg.sigma * n_b))
            if left is not None and left == right:
                out.append((i + 1, (lo, hi)))
    return out


def edge_designs(seg: SegmentSystem) -> list[tuple[tuple[int, int], Bounds]]:
    """((i, j), exact enclosure of t) for the t in [0, 1] where the design p(t) is an *edge
    design*: the platform's side B_i B_j has the length of the base's side A_i A_j.  Then the
    pose with B_i at A_i and B_j at A_j is a point of the cusp curve (the rows dE_i and dE_j
    are 0 there, so J and every M_k vanish), with legs i and j of length 0; rho1 = 0 there
    when 1 is i or j.  The whole segment, ((i, j), (0, 1)), when every design of it is one.
    The roots of d_ij(t)^2 - |A_i A_j|(t)^2, isolated as in ``similar_designs``."""
    out = []
    for pair, poly in _leg_terms(seg)[3]:
        if poly.is_zero():
            out.append((pair, (Fraction(0), Fraction(1))))
        elif poly.degree() >= 1:
            out += [(pair, b) for b in _roots_in_unit(poly)]
    return out


def _sign_over(poly: flint.fmpq_poly, lo: Fraction, hi: Fraction) -> int | None:
    """The sign of ``poly`` on [lo, hi] (0 when it is zero there: at a rational root, or
    identically), or None when it is not proven."""
    if lo == hi or poly.is_zero():
        return (poly(_q(lo)) > 0) - (poly(_q(lo)) < 0)
    with arb_precision(256):
        value = flint.arb_poly(list(poly.coeffs()))(ball(lo, hi))
        return 1 if value > 0 else -1 if value < 0 else None


def _short_rational(lo: Fraction, hi: Fraction) -> Fraction:
    """The simplest rational in [lo, hi] (a root that is rational is found exactly)."""
    from ..arith.exact import simplest_between
    if lo == hi:
        return lo
    return simplest_between(lo - (hi - lo), hi + (hi - lo))
