"""Cusp points of one slice rho1 = v: the real points of the cusp curve C with x^2 + y^2 = v^2.

The 9-equation cusp system {E1..E4, J, M_1..M_4} of the paper only reads rho2, rho3 off the pose,
so the slice is the zero-dimensional system {x^2+y^2-v^2, E4, J, M_1..M_4, b^2-beta}: msolve
isolates all its real solutions; those with sign(b) = sigma belong to this robot.
"""
from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

from .. import msolve
from ..arith.balls import PRECISION, arb_precision, ball, bounds
from ..arith.exact import Bounds, parse_rational, sqrt_interval, to_str
from ..errors import CertificationError, DegenerateGeometry, GeometryError, PositiveDimensional
from ..model import VARIABLES, Coefficients, Geometry, legs

__all__ = ["CuspPoint", "slice_boxes", "slice_solutions", "own_boxes", "cusps", "parse_rho1",
           "leg_squares"]


def parse_rho1(rho1) -> Fraction:
    v = parse_rational(rho1, "rho1", GeometryError)
    if v <= 0:
        raise GeometryError(f"rho1: must be positive, got {to_str(v)}")
    return v


def own_boxes(g: Geometry, boxes) -> list:
    """The boxes whose b has the sign sigma (the other ones belong to the mirror platform)."""
    mine = []
    for box in boxes:
        blo, bhi = box.interval(4)
        if blo <= 0 <= bhi:
            raise CertificationError("an isolating box does not fix the sign of b3y")
        if (blo > 0) == (g.sigma > 0):
            mine.append(box)
    return mine


def slice_solutions(g: Geometry, v: Fraction, *, workers: int = 1, timeout: float | None = None,
                    precision: int = 128) -> list:
    """Certified isolating boxes (x, y, c, s, b) of all real solutions of the slice system at
    rho1 = v: both platform orientations when b3y is irrational (``own_boxes`` picks one)."""
    eq = g.equations
    try:
        return msolve.real_solutions(VARIABLES, [eq.rho_squared(v * v), *eq.solving_curve],
                                     precision=precision, threads=workers, timeout=timeout)
    except PositiveDimensional:
        raise DegenerateGeometry(f"the cusp set of the slice rho1={to_str(v)} is not finite: "
                                 "this design is degenerate (e.g. platform similar to base)") from None


def slice_boxes(g: Geometry, v: Fraction, *, workers: int = 1, timeout: float | None = None,
                precision: int = 128) -> list:
    """Certified isolating boxes (x, y, c, s, b) of this robot's real cusps at rho1 = v."""
    return own_boxes(g, slice_solutions(g, v, workers=workers, timeout=timeout,
                                        precision=precision))


def leg_squares(g: Geometry, box) -> tuple[Bounds, Bounds]:
    """Exact bounds of R2 = |B2 - A2|^2 and R3 = |B3 - A3|^2 over the box (x, y, c, s, b)."""
    with arb_precision(PRECISION["proof"]):
        X = [ball(*box.interval(i)) for i in range(4)]
        k = Coefficients.of(g, ball, ball(*box.interval(4)))
        _, R2, R3, _ = legs(X, k)
        return bounds(R2), bounds(R3)


@dataclass(frozen=True)
class CuspPoint:
    """One cusp configuration: its isolating box in (B1x, B1y, alpha_x, alpha_y) and exact
    enclosures of rho2, rho3 (rational bounds).  The floats are midpoints, for display."""
    B1x_box: Bounds
    B1y_box: Bounds
    alpha_x_box: Bounds
    alpha_y_box: Bounds
    rho2_box: Bounds
    rho3_box: Bounds

    @staticmethod
    def _mid(iv: Bounds) -> float:
        return float((iv[0] + iv[1]) / 2)

    rho2 = property(lambda self: self._mid(self.rho2_box))
    rho3 = property(lambda self: self._mid(self.rho3_box))
    B1x = property(lambda self: self._mid(self.B1x_box))
    B1y = property(lambda self: self._mid(self.B1y_box))
    alpha_x = property(lambda self: self._mid(self.alpha_x_box))
    alpha_y = property(lambda self: self._mid(self.alpha_y_box))

    FIELDS = ("rho2", "rho3", "B1x", "B1y", "alpha_x", "alpha_y")

    def to_dict(self, exact: bool = True) -> dict:
        out = {f: getattr(self, f) for f in self.FIELDS}
        if exact:
            out["box"] = {f: [to_str(a), to_str(b)] for f, (a, b) in
                          ((f, getattr(self, f + "_box")) for f in self.FIELDS)}
        return out


def cusps(g: Geometry, rho1, *, workers: int = 1, timeout: float | None = None
          ) -> tuple[CuspPoint, ...]:
    """All real cusp configurations of the robot at leg length rho1 (> 0), sorted by rho2.

    Guarantee: exactly one cusp lies in each returned box and every real cusp of the slice is
    returned (certified isolation over Q by msolve)."""
    v = parse_rho1(rho1)
    points = []
    for box in slice_boxes(g, v, workers=workers, timeout=timeout):
        r2, r3 = leg_squares(g, box)
        points.append(CuspPoint(box.interval(0), box.interval(1), box.interval(2), box.interval(3),
                                sqrt_interval(r2, 64), sqrt_interval(r3, 64)))
    return tuple(sorted(points, key=lambda p: p.rho2_box))
