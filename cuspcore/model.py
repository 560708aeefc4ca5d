"""The GSR model of a 3-RPR manipulator: the exact geometry, and the robot's equations written
once.

Pose X = (x, y, c, s): B1 = (x, y), (c, s) = (cos a, sin a).  The platform coordinate
b3y = sigma * sqrt(d3^2 - b3x^2) is usually irrational; the polynomials keep it as an unknown
``b`` with ``b^2 = beta`` (beta = d3^2 - b3x^2), so that every coefficient is a small rational.
A solution with b > 0 belongs to the robot with sigma = +1, one with b < 0 to sigma = -1: the
algebra is exact over Q and both platform orientations are solved at once.  When b3y is
rational (beta a square in Q) the equation is b = b3y instead, and only this robot is solved.

The equations are written once, for any number type: ``legs`` (E1..E4: the squared leg
lengths and c^2 + s^2 - 1) and ``leg_jacobian`` (their derivatives in the pose) take the pose
and the ``Coefficients`` of the geometry in one number type (flint polynomials, rationals, arb
balls, floats, numpy arrays); ``cusp_determinants`` builds J and the minors M_k, and
``dv_determinant`` the D_k, from E and a gradient.  ``PoseEquations`` (one exact design, in
Q[x, y, c, s, b]), the segments of designs (``cuspcore.family.system``, in Q[x, y, c, s, b,
b3x, t]), the certified motions (arb), the checks and the pictures (floats) specialise them.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from fractions import Fraction
from functools import cached_property
from math import isqrt
from typing import ClassVar

import flint

from .errors import GeometryError
from .arith.balls import fmpq as _q
from .arith.exact import check_common_size, parse_rational, sqrt_interval, to_str

__all__ = ["Geometry", "PAPER_ROBOT", "VARIABLES", "POSE", "Coefficients", "legs", "leg_jacobian",
           "determinant", "cusp_determinants", "dv_determinant", "gradient", "PoseEquations"]

VARIABLES = ("x", "y", "c", "s", "b")
POSE = VARIABLES[:4]


@dataclass(frozen=True)
class Geometry:
    """A 3-RPR design, exact: A1=(0,0), A2=(A2x,0), A3=(A3x,A3y), platform sides d1=|B1B2|,
    d2=|B2B3|, d3=|B3B1|, orientation sigma (+1: B3 left of B1->B2).  Values are Fractions;
    construction parses strings exactly and validates (raises ``GeometryError``), the input
    size limit of ``cuspcore.arith.exact`` included (each value, and the six over their common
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
        # the input size limit of cuspcore.arith.exact, for the six values together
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

    def b3y_bounds(self, bits: int = 320) -> tuple[Fraction, Fraction]:
        """Exact rational bounds of b3y = sigma sqrt(beta), about 2^-bits apart (equal when b3y
        is rational)."""
        b3y = self.b3y_rational
        if b3y is not None:
            return b3y, b3y
        lo, hi = sqrt_interval((self.beta, self.beta), bits)
        return (lo, hi) if self.sigma > 0 else (-hi, -lo)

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


@dataclass(frozen=True)
class Coefficients:
    """The coefficients of the pose equations in one number type: the base joints A2x, A3x,
    A3y, the platform side d1, the platform coordinates b3x and b (b3y itself, or an unknown
    with b^2 = beta)."""
    A2x: object
    A3x: object
    A3y: object
    d1: object
    b3x: object
    b: object

    @staticmethod
    def of(g: Geometry, kind, b=None) -> "Coefficients":
        """``g``'s coefficients converted by ``kind`` (e.g. ``float``, ``fmpq``, ``ball``); ``b``: the
        value or unknown to use for b3y (default: sigma sqrt(beta) in floats when ``kind`` is
        float; required otherwise, b3y being irrational in general)."""
        if b is None:
            if kind is not float:
                raise ValueError("b: give b3y's value or unknown in this number type")
            b = g.sigma * float(g.beta) ** 0.5
        return Coefficients(*(kind(v) for v in (g.A2x, g.A3x, g.A3y, g.d1, g.b3x)), b)


def legs(X, k: Coefficients) -> tuple:
    """(E1, E2, E3, E4) at the pose X = (x, y, c, s): the squared leg lengths |B_i - A_i|^2 and
    c^2 + s^2 - 1, in the number type of X and k."""
    x, y, c, s = X
    u2, v2 = x + k.d1 * c - k.A2x, y + k.d1 * s
    u3, v3 = x + k.b3x * c - k.b * s - k.A3x, y + k.b3x * s + k.b * c - k.A3y
    return (x * x + y * y, u2 * u2 + v2 * v2, u3 * u3 + v3 * v3, c * c + s * s - 1)


def leg_jacobian(X, k: Coefficients) -> tuple:
    """The rows dE_i / d(x, y, c, s) of ``legs`` at X (b held fixed), in X's number type."""
    x, y, c, s = X
    u2, v2 = x + k.d1 * c - k.A2x, y + k.d1 * s
    u3, v3 = x + k.b3x * c - k.b * s - k.A3x, y + k.b3x * s + k.b * c - k.A3y
    zero = 0 * x
    return ((2 * x, 2 * y, zero, zero),
            (2 * u2, 2 * v2, 2 * k.d1 * u2, 2 * k.d1 * v2),
            (2 * u3, 2 * v3, 2 * (k.b3x * u3 + k.b * v3), 2 * (k.b3x * v3 - k.b * u3)),
            (zero, zero, 2 * c, 2 * s))


def determinant(rows):
    """Determinant by cofactor expansion along the first row (matrices here are at most 4x4)."""
    if len(rows) == 1:
        return rows[0][0]
    total = 0
    for j, entry in enumerate(rows[0]):
        if entry == 0:
            continue
        minor = determinant([r[:j] + r[j + 1:] for r in rows[1:]])
        total = total + entry * minor if j % 2 == 0 else total - entry * minor
    return total


def cusp_determinants(E, grad) -> tuple:
    """(J, M, grads): J = det[dE1..dE4], the four minors M_k of [dE1; dE2; dE3; dE4; dJ] that
    contain dJ (M_k leaves dE_k out), and the gradient rows of E (``grad(p)``: the derivatives
    of p in x, y, c, s).  Exact polynomials: J and the M_k do not depend on the R_i."""
    grads = [grad(e) for e in E]
    J = determinant(grads)
    gJ = grad(J)
    M = tuple(determinant([grads[i] for i in range(4) if i != k] + [gJ]) for k in range(4))
    return J, M, grads


def dv_determinant(grads, J, Mk, grad):
    """D_k = det[grad E4; grad J; grad M_k; grad E1] (``grads``: the rows of E): zero at a
    critical point of rho1 on the curve {E4 = J = M_k = 0} (docs/design.md section 3)."""
    return determinant([grads[3], grad(J), grad(Mk), grads[0]])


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
        E = legs((x, y, c, s), Coefficients.of(g, _q, b))
        J, M, _ = cusp_determinants(E, gradient)
        # A rational b3y is fixed exactly: solving both orientations at once would let a
        # degenerate mirror platform (e.g. one directly similar to the base) poison this robot.
        b3y = g.b3y_rational
        beta_eq = b ** 2 - _q(g.beta) if b3y is None else b - _q(b3y)
        return PoseEquations(ctx, E, beta_eq, J, M)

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
