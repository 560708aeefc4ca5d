"""The direct kinematics of one design as a univariate polynomial: the classical sextic.

At fixed leg lengths the assembly modes are the real solutions of E1..E4 in the pose.  E2 - E1
and E3 - E1 are linear in (x, y): solved by Cramer's rule and substituted into E1, with (c, s)
written rationally in t = tan(a / 2), they leave a polynomial P(t; b, R1, R2, R3) of degree 6 in
t whose real roots are the modes.  Built from E alone (never from J or the minors M_k), so it is
an independent route to the cusps (``cuspcore.checks.verify``: a cusp is a triple root) and a
float count of the modes (``FloatDK``: the motions' loop search and pictures).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from functools import lru_cache

import flint
import numpy as np

from .arith.balls import fmpq as _fmpq
from .model import Geometry

__all__ = ["DKPolynomial", "dk_polynomial", "FloatDK"]


@lru_cache(maxsize=8)
def _dk_ctx():
    return flint.fmpq_mpoly_ctx.get(("t", "b", "R1", "R2", "R3"), "lex")


@dataclass(frozen=True)
class DKPolynomial:
    """The direct kinematics of one geometry as P(t; b, R1, R2, R3) over Q with b^2 = beta
    reduced: t = tan(a/2) (``rotated``: a = pi + 2 atan t, for angles near pi).  ``D`` is the
    Cramer determinant (times a power of 1+t^2): where D != 0 the real roots t of P are exactly
    the assembly modes, with the same multiplicities."""
    rotated: bool
    P: object
    D: object
    degree: int


@lru_cache(maxsize=64)
def dk_polynomial(g: Geometry, rotated: bool) -> DKPolynomial:
    """Subtract E1 from E2 and E3 (linear in x, y), solve by Cramer, substitute into E1, and
    put (c, s) = ((1-t^2), 2t)/(1+t^2) (negated when ``rotated``).  Every quantity is first
    multiplied by (1+t^2)^2 to stay polynomial; all factors 1+t^2 (never zero for real t) are
    divided out at the end, leaving the classical sextic."""
    ctx = _dk_ctx()
    t, b, R1, R2, R3 = ctx.gens()
    w = 1 + t ** 2
    sign = -1 if rotated else 1
    C, S = sign * (1 - t ** 2), sign * 2 * t
    eq = g.equations
    x, y = eq.ctx.gens()[:2]

    def homog(p):   # p(c, s, b) of degree <= 2 in (c, s), times w^2, in t
        out = 0 * t
        for (ex, ey, ec, es, eb), cf in p.to_dict().items():
            if not (ex == ey == 0 and ec + es <= 2):
                raise ValueError("a leg equation is not of degree <= 2 in (c, s) without x, y")
            out += cf * C ** ec * S ** es * w ** (2 - ec - es) * b ** eb
        return out

    E1, E2, E3, _ = eq.E
    rows = []
    for L, R in ((E2 - E1, R2), (E3 - E1, R3)):     # a x + b y = R - R1 - k
        ax, ay = L.derivative("x"), L.derivative("y")
        k = L - ax * x - ay * y
        rows.append((homog(ax), homog(ay), (R - R1) * w ** 2 - homog(k)))
    (a2, b2, r2), (a3, b3, r3) = rows
    D = a2 * b3 - a3 * b2
    Nx, Ny = r2 * b3 - r3 * b2, a2 * r3 - a3 * r2
    beta_eq = b ** 2 - _fmpq(g.beta)
    P = (Nx ** 2 + Ny ** 2 - R1 * D ** 2) % beta_eq
    D = D % beta_eq
    while True:     # remove every factor w = 1 + t^2 (exact division: a single divisor is a GB)
        q, r = divmod(P, w)
        if not r.is_zero():
            break
        P = q
    return DKPolynomial(rotated, P, D, P.degrees()[0])



class FloatDK:
    """Real roots of the direct kinematics sextic (``dk_polynomial``) in floats, to count the
    real assembly modes at many leg lengths of one slice at once (steering and display only)."""

    def __init__(self, g: Geometry, rho1: Fraction):
        dk = dk_polynomial(g, False)
        b = g.sigma * math.sqrt(float(g.beta))
        R1 = float(rho1) ** 2
        self.terms = []           # (degree in t, coefficient with b and R1 substituted, e2, e3)
        acc = {}
        for (et, eb, e1, e2, e3), cf in dk.P.to_dict().items():
            key = (int(et), int(e2), int(e3))
            acc[key] = acc.get(key, 0.0) + float(cf) * b ** int(eb) * R1 ** int(e1)
        self.keys = np.array(list(acc), dtype=int).reshape(-1, 3)
        self.vals = np.array(list(acc.values()))
        self.degree = int(dk.degree)

    def count(self, rho2: np.ndarray, rho3: np.ndarray) -> np.ndarray:
        R2, R3 = np.asarray(rho2) ** 2, np.asarray(rho3) ** 2
        mono = self.vals * R2[:, None] ** self.keys[:, 1] * R3[:, None] ** self.keys[:, 2]
        co = np.zeros((len(R2), self.degree + 1))
        for j in range(self.degree + 1):
            co[:, j] = mono[:, self.keys[:, 0] == j].sum(axis=1)
        # the roots of every sextic at once: eigenvalues of the stacked companion matrices
        lead = co[:, -1:]
        n = self.degree
        C = np.zeros((len(R2), n, n))
        C[:, 0, :] = -co[:, -2::-1] / lead
        C[:, np.arange(1, n), np.arange(n - 1)] = 1.0
        r = np.linalg.eigvals(C)
        return np.sum(np.abs(r.imag) <= 1e-7 * np.maximum(1.0, np.abs(r)), axis=1).astype(int)
