"""Proofs that a slice has at least N cusps, by interval arithmetic alone (no msolve).

For a rational rho1 = v and a candidate cusp (a box from ``cusps()``, or any approximation),
the square system F = {E1 - v^2, E4, J, M_k} in (x, y, c, s), with b = b3y enclosed in a
rational interval B (b3y = sigma*sqrt(beta) is irrational), is tested with the Krawczyk
operator on a box X around the candidate:

    K(X) = m - Y F(m) + (I - Y F'(X)) (X - m),    m the centre of X, Y ~ F'(m)^-1 (any matrix).

If K(X) lies in the interior of X for every b in B, X holds exactly one solution of F for the
true b (Krawczyk 1969, Moore 1977).  That solution is a cusp of the slice when, over X, the rows
{dE_i : i != k} of the Jacobian of the pose equations are independent (then J = 0 and M_k = 0
force every minor M_j to vanish: the point lies on the cusp curve C) and E2, E3 > 0 (rho2, rho3
are defined).  Pairwise disjoint boxes then prove at least as many distinct real cusps as boxes:
``>= N cusps`` holds on its own, whatever msolve said.  Enclosures of the polynomials over a box
are the exact value at its centre plus a rigorous majorant (module ``enclosure``); everything
else is arb ball arithmetic.
"""
from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import flint

from ..analysis.cusp import cusps as slice_cusps
from ..analysis.cusp import parse_rho1
from ..arith.balls import PRECISION, arb_precision, ball, bounds, fmpq as _fmpq
from ..arith.enclosure import Majorant, box_point, minors
from ..arith.exact import Bounds, sqrt_interval, to_str
from ..arith.krawczyk import inside, krawczyk
from ..errors import CertificationError
from ..model import POSE, Geometry

__all__ = ["CuspCertificate", "SliceProof", "prove_cusps"]

_RADII = (Fraction(1, 2 ** 100), Fraction(1, 2 ** 80), Fraction(1, 2 ** 60))


@dataclass(frozen=True)
class CuspCertificate:
    """One proven cusp: the box X (exact, in x, y, c, s) holding exactly one solution of
    {E1 - rho1^2, E4, J, M_k} (``minor`` = k), which lies on the cusp curve, and rational
    enclosures of rho2 and rho3 over X."""
    box: tuple[Bounds, Bounds, Bounds, Bounds]
    minor: int
    rho2: Bounds
    rho3: Bounds

    def to_dict(self) -> dict:
        return {"box": {v: [to_str(lo), to_str(hi)] for v, (lo, hi) in zip(POSE, self.box)},
                "minor": self.minor + 1,
                "rho2": [to_str(self.rho2[0]), to_str(self.rho2[1])],
                "rho3": [to_str(self.rho3[0]), to_str(self.rho3[1])]}


@dataclass(frozen=True)
class SliceProof:
    """``count`` distinct real cusps at rho1, proven by the Krawczyk certificates (pairwise
    disjoint boxes)."""
    geometry: Geometry
    rho1: Fraction
    certificates: tuple[CuspCertificate, ...]

    @property
    def count(self) -> int:
        return len(self.certificates)

    def to_dict(self) -> dict:
        return {"rho1": to_str(self.rho1), "cusps": self.count,
                "certificates": [c.to_dict() for c in self.certificates]}


def _pose_derivatives(m: Majorant) -> list:
    """The majorants of the derivatives in the pose (the first four variables)."""
    return [m.derivative(i) for i in range(4)]


class _Slice:
    """The polynomials of the square systems of one slice, with their majorants."""

    def __init__(self, g: Geometry, v: Fraction):
        eq = g.equations
        self.g = g
        self.E = [Majorant(p) for p in (eq.E[0] - _fmpq(v * v), eq.E[1], eq.E[2])]
        self.dE = [_pose_derivatives(Majorant(e)) for e in eq.E]
        self.F = {}
        for k in range(4):
            system = [Majorant(p) for p in (eq.E[0] - _fmpq(v * v), eq.E[3], eq.J, eq.M[k])]
            self.F[k] = (system, [_pose_derivatives(m) for m in system])
        self.degree = max(p.total_degree() for p in (*eq.E, eq.J, *eq.M))
        self.b = g.b3y_bounds()


def _prove_one(sl: _Slice, centre: list[Fraction]) -> CuspCertificate | None:
    blo, bhi = sl.b
    bmid = (blo + bhi) / 2
    for r in _RADII:
        box = [(c - r, c + r) for c in centre]
        rb = (bhi - blo) / 2
        at_centre = box_point(centre + [bmid], rb, sl.degree)  # only b varies
        whole = box_point(centre + [bmid], max(r, rb), sl.degree)
        over_box = lambda m: m.enclose(whole)  # noqa: E731
        # cusp-ness and leg lengths over the box, independent of k's square system
        for k in range(4):
            rows = [[over_box(m) for m in sl.dE[i]] for i in range(4) if i != k]
            if not any(not d.contains(0) for d in minors(rows)):
                continue
            F, dF = sl.F[k]
            f0 = [m.enclose(at_centre) for m in F]
            jac = [[over_box(m) for m in row] for row in dF]
            image = krawczyk(centre, f0, jac, [ball(-r, r)] * 4)
            if image is None or not inside(image[0], [lo for lo, _ in box],
                                           [hi for _, hi in box]):
                continue
            E2, E3 = (over_box(m) for m in sl.E[1:])
            if not (E2 > 0 and E3 > 0):
                continue
            return CuspCertificate(tuple(box), k, _sqrt_bounds(E2), _sqrt_bounds(E3))
    return None


def _sqrt_bounds(a: flint.arb) -> Bounds:
    """Rational bounds of sqrt over the (positive) ball ``a``."""
    return sqrt_interval(bounds(a), 64)


def prove_cusps(g: Geometry, rho1, points=None) -> SliceProof:
    """Krawczyk certificates of the cusps of the slice rho1 of ``g`` (around ``points``, by
    default the boxes of ``cusps(g, rho1)``).  Raises ``CertificationError`` when a point
    cannot be certified or two boxes overlap.  Guarantee: at least ``count`` distinct real
    cusps at rho1, by interval arithmetic only."""
    v = parse_rho1(rho1)
    if points is None:
        points = slice_cusps(g, v)
    sl = _Slice(g, v)
    certs = []
    with arb_precision(PRECISION["proof"]):
        for n, p in enumerate(points, 1):
            centre = [(lo + hi) / 2 for lo, hi in (p.B1x_box, p.B1y_box, p.alpha_x_box,
                                                   p.alpha_y_box)]
            cert = _prove_one(sl, centre)
            if cert is None:
                raise CertificationError(f"cusp #{n} at rho1={to_str(v)} (rho2~{p.rho2:.6g}, "
                                         f"rho3~{p.rho3:.6g}): no Krawczyk certificate")
            certs.append(cert)
    for i in range(len(certs)):
        for j in range(i):
            if all(a[0] <= b[1] and b[0] <= a[1] for a, b in zip(certs[i].box, certs[j].box)):
                raise CertificationError(f"the boxes of cusps #{j + 1} and #{i + 1} overlap")
    return SliceProof(g, v, tuple(certs))
