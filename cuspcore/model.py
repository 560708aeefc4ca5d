"""The GSR model of a 3-RPR manipulator: exact geometry and the pose equations E1..E4.

Pose X = (x, y, c, s): B1 = (x, y), (c, s) = (cos a, sin a).  The platform coordinate
b3y = sigma * sqrt(d3^2 - b3x^2) is usually irrational; the polynomials keep it as an unknown
``b`` with ``b^2 = beta`` (beta = d3^2 - b3x^2), so that every coefficient is a small rational.
A solution with b > 0 belongs to the robot with sigma = +1, one with b < 0 to sigma = -1: the
algebra is exact over Q and both platform orientations are solved at once.  When b3y is
rational (beta a square in Q) the equation is b = b3y instead, and only this robot is solved.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from fractions import Fraction
from functools import cached_property
from math import isqrt
from typing import ClassVar

import flint

from .errors import GeometryError
from .exact import check_common_size, parse_rational, to_str

__all__ = ["Geometry", "PAPER_ROBOT", "VARIABLES", "PoseEquations"]

VARIABLES = ("x", "y", "c", "s", "b")
POSE = VARIABLES[:4]


def _q(v: Fraction) -> flint.fmpq:
    return flint.fmpq(v.numerator, v.denominator)


@dataclass(frozen=True)
class Geometry:
    """A 3-RPR design, exact: A1=(0,0), A2=(A2x,0), A3=(A3x,A3y), platform sides d1=|B1B2|,
    d2=|B2B3|, d3=|B3B1|, orientation sigma (+1: B3 left of B1->B2).  Values are Fractions;
    construction parses strings exactly and validates (raises ``GeometryError``), the input
    size limit of ``cuspcore.exact`` included (each value, and the six over their common
    denominator, at most 10^30)."""
    A2x: Fraction
    A3x: Fraction
    A3y: Fraction
    d1: Fraction
    d2: Fraction
    d3: Fraction
    sigma: int = 1

    FIELDS: ClassVar[tuple[str, ...]] = ("A2x", "A3x", "A3y", "d1", "d2", "d3")

    def __post_init__(self):
        for name in self.FIELDS:
            object.__setattr__(self, name, parse_rational(getattr(self, name), name, GeometryError))
        # the input size limit of cuspcore.exact, for the six values together
        check_common_size(((f, getattr(self, f)) for f in self.FIELDS), GeometryError)
        if self.sigma not in (1, -1) or isinstance(self.sigma, bool):
            raise GeometryError(f"sigma: must be +1 or -1, got {self.sigma!r}")
        for name in ("A2x", "d1", "d2", "d3"):
            if getattr(self, name) <= 0:
                raise GeometryError(f"{name}: must be a positive length, got {to_str(getattr(self, name))}")
        if self.A3y == 0:
            raise GeometryError("A3y: must be non-zero (A3y = 0 puts A1, A2, A3 on one line: "
                                "collinear base)")
        d1, d2, d3 = self.d1, self.d2, self.d3
        for name, side, others in (("d1", d1, d2 + d3), ("d2", d2, d1 + d3), ("d3", d3, d1 + d2)):
            if side >= others:
                kind = "degenerate (flat) platform" if side == others else "no such triangle"
                raise GeometryError(f"{name}: {to_str(side)} violates the strict triangle "
                                    f"inequality with the other sides ({kind})")

    # -- derived exact quantities -------------------------------------------------------
    @property
    def b3x(self) -> Fraction:
        """x-coordinate of B3 in the platform frame (exact)."""
        return (self.d1 ** 2 + self.d3 ** 2 - self.d2 ** 2) / (2 * self.d1)

    @property
    def beta(self) -> Fraction:
        """b3y^2 = d3^2 - b3x^2 > 0 (exact)."""
        return self.d3 ** 2 - self.b3x ** 2

    @property
    def b3y_rational(self) -> Fraction | None:
        """b3y itself when it is rational (beta a square in Q), else None."""
        beta = self.beta
        n, d = isqrt(beta.numerator), isqrt(beta.denominator)
        if n * n == beta.numerator and d * d == beta.denominator:
            return self.sigma * Fraction(n, d)
        return None

    # -- transformations ---------------------------------------------------------------
    def mirror(self) -> "Geometry":
        """The whole robot reflected in the x-axis (A3y -> -A3y, sigma -> -sigma): same cusps."""
        return replace(self, A3y=-self.A3y, sigma=-self.sigma)

    def platform_mirror(self) -> "Geometry":
        """The same base with the mirror platform (sigma -> -sigma): a different robot."""
        return replace(self, sigma=-self.sigma)

    def scaled(self, k) -> "Geometry":
        """Every length multiplied by the exact positive rational k (the same robot, at another
        size: counts unchanged, DV scaled by k).  Raises ``GeometryError`` when the scaled design
        exceeds the input size limit (as if it had been typed in)."""
        k = parse_rational(k, "k", GeometryError)
        if k <= 0:
            raise GeometryError(f"k: scale factor must be positive, got {to_str(k)}")
        return replace(self, **{f: getattr(self, f) * k for f in self.FIELDS})

    # -- views -------------------------------------------------------------------------
    def as_strings(self) -> dict:
        """The exact geometry as JSON-ready strings (sigma as int)."""
        out = {f: to_str(getattr(self, f)) for f in self.FIELDS}
        out["sigma"] = self.sigma
        return out

    def __str__(self):
        s = self.as_strings()
        return ("Geometry(" + ", ".join(f"{f}={s[f]}" for f in self.FIELDS)
                + f", sigma={self.sigma:+d})")

    @cached_property
    def equations(self) -> "PoseEquations":
        return PoseEquations.of(self)


PAPER_ROBOT = Geometry("15.91", "0", "10", "17.04", "16.54", "20.84", 1)


def _det(rows):
    """Determinant by cofactor expansion along the first row (matrices here are at most 4x4)."""
    if len(rows) == 1:
        return rows[0][0]
    total = 0
    for j, entry in enumerate(rows[0]):
        if entry == 0:
            continue
        minor = _det([r[:j] + r[j + 1:] for r in rows[1:]])
        total = total + entry * minor if j % 2 == 0 else total - entry * minor
    return total


def lift(poly, ctx):
    """A polynomial of Q[x, y, c, s, b] in a context ``ctx`` whose first variables are those and
    that has more variables after them (e.g. R1, R2, R3)."""
    extra = ctx.nvars() - len(VARIABLES)
    return ctx.from_dict({tuple(m) + (0,) * extra: c for m, c in poly.to_dict().items()})


def remainder(p, divisors):
    """The remainder of p by repeated multivariate division by ``divisors`` (flint's ``%``, on
    the leading terms of the context's order) until no division changes it: p minus a
    polynomial combination of the divisors.  Terminates: each division is a chain of
    reduction steps, and reduction modulo a finite set is well-founded."""
    while True:
        q = p
        for d in divisors:
            q = q % d
        if q == p:
            return p
        p = q


def gradient(p) -> list:
    return [p.derivative(v) for v in POSE]


@dataclass(frozen=True)
class PoseEquations:
    """Exact polynomials in Q[x, y, c, s, b] for one geometry (the R_i are not variables: E1..E3
    are given without them, so E_i = R_i on a pose).  J and M_k do not depend on the R_i."""
    ctx: object
    E: tuple        # (|B1-A1|^2, |B2-A2|^2, |B3-A3|^2, c^2+s^2-1)
    beta_eq: object  # b^2 - beta, or b - b3y when b3y is rational
    J: object
    M: tuple        # the 4 minors of [dE1; dE2; dE3; dE4; dJ] containing dJ

    @staticmethod
    def of(g: Geometry) -> "PoseEquations":
        ctx = flint.fmpq_mpoly_ctx.get(VARIABLES, "degrevlex")
        x, y, c, s, b = ctx.gens()
        A2x, A3x, A3y, d1, b3x = map(_q, (g.A2x, g.A3x, g.A3y, g.d1, g.b3x))
        E1 = x ** 2 + y ** 2
        E2 = (x + d1 * c - A2x) ** 2 + (y + d1 * s) ** 2
        E3 = (x + b3x * c - b * s - A3x) ** 2 + (y + b3x * s + b * c - A3y) ** 2
        E4 = c ** 2 + s ** 2 - 1
        grads = [gradient(e) for e in (E1, E2, E3, E4)]
        J = _det(grads)
        gJ = gradient(J)
        M = tuple(_det([grads[i] for i in range(4) if i != k] + [gJ]) for k in range(4))
        # A rational b3y is fixed exactly: solving both orientations at once would let a
        # degenerate mirror platform (e.g. one directly similar to the base) poison this robot.
        b3y = g.b3y_rational
        beta_eq = b ** 2 - _q(g.beta) if b3y is None else b - _q(b3y)
        return PoseEquations(ctx, (E1, E2, E3, E4), beta_eq, J, M)

    @property
    def cusp_curve(self) -> list:
        """Generators of the cusp curve C in pose space (both orientations): E4, J, M_1..M_4, b^2-beta."""
        return [self.E[3], self.J, *self.M, self.beta_eq]

    @cached_property
    def curve_divisors(self) -> tuple:
        """(b^2-beta, c^2+s^2-1, J reduced by both): what ``reduce`` divides by (a J that
        reduces to 0, which no real design has, is left out)."""
        side = [self.beta_eq, self.E[3]]
        J = remainder(self.J, side)
        return (*side, J) if not J.is_zero() else tuple(side)

    def reduce(self, p):
        """p reduced modulo b^2-beta (or b-b3y), c^2+s^2-1 and J: p minus a combination of
        generators of the curve's ideal, so it generates the same ideal together with them."""
        return remainder(p, self.curve_divisors)

    @cached_property
    def solving_curve(self) -> list:
        """The ideal of ``cusp_curve`` on smaller generators (J and the M_k reduced by
        ``reduce``): what msolve is given.  Same ideal, so the same complex and real solutions;
        msolve's output (a rational parametrization of the ideal's solutions, then isolating
        boxes) depends on the ideal, not its generators: the boxes were identical on every
        design benchmarked, and msolve is ~10% faster on these (bench/bench_dv_variants.py)."""
        M = (m for m in (self.reduce(p) for p in self.M) if not m.is_zero())
        return [self.E[3], *self.curve_divisors[2:], *M, self.beta_eq]

    def rho_squared(self, value: Fraction):
        """The polynomial x^2 + y^2 - value (the slice R1 = value)."""
        return self.E[0] - _q(value)
