"""Rigorous enclosures of a polynomial over a box, for every certified step of interval
arithmetic (crossings, Krawczyk proofs of cusps and of events).

A box is given by its centre m (rationals) and a radius rho: the same in every variable, or
one radius rho_i per variable.  Each polynomial p is evaluated exactly at m and widened by the
bound (the mean value theorem, monomial by monomial)

    |p(z) - p(m)| <= sum_a |c_a| sum_i a_i rho_i K^(|a|-1),   |z_i - m_i| <= rho_i,
                                                              K = max |m_i| + rho_i,

everything after that is arb ball arithmetic.  The exact value is computed in integers: with
m = N / D (N integers, D a common denominator), p(m) = P(N, D) / (den * D^deg) for the
homogenised integer polynomial P(z, h) = den * h^deg * p(z / h), which flint evaluates ~4x
faster than p over Q.  A ``Majorant`` works in the variables of its polynomial's own context
(the five of ``cuspcore.model``, or the seven of a segment of designs).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from functools import lru_cache
from math import lcm

import flint

from .balls import fmpq

__all__ = ["Majorant", "BoxPoint", "box_point", "det3", "minors", "excludes_zero"]


@lru_cache(maxsize=16)
def _homogeneous(names: tuple[str, ...]):
    return flint.fmpz_mpoly_ctx.get((*names, "h"), "degrevlex")


class Majorant:
    """One polynomial, ready to be evaluated exactly at a box's centre and enclosed over it."""
    __slots__ = ("P", "den", "deg", "terms", "zero", "per_variable", "_without")

    def __init__(self, p):
        monoms = p.monoms()
        self.zero = p.is_zero()
        self.deg = max((sum(int(v) for v in e) for e in monoms), default=0)
        self.den = lcm(1, *(int(cf.q) for cf in p.coeffs()))
        nvars = len(p.context().names())
        by_degree, by_var, hom = {}, {}, {}   # den * p has integer coefficients
        for exps, cf in zip(monoms, (p * self.den).coeffs()):
            exps = [int(v) for v in exps]
            n, d = int(cf), sum(exps)
            hom[(*exps, self.deg - d)] = n
            if d:
                by_degree[d] = by_degree.get(d, 0) + abs(n)
                w = by_var.setdefault(d, [0] * nvars)
                for i, a in enumerate(exps):
                    w[i] += a * abs(n)
        self.P = _homogeneous(tuple(p.context().names())).from_dict(hom)
        # |c_a| |a| summed by degree (one radius), and |c_a| a_i by degree and variable
        self.terms = [(d - 1, flint.fmpq(d * w, self.den)) for d, w in by_degree.items()]
        self.per_variable = [(d - 1, [flint.fmpq(x, self.den) for x in w])
                             for d, w in by_var.items()]
        self._without = {}

    def _terms_without(self, fixed: int) -> list:
        """``terms`` without the variable ``fixed``'s part (a box of radius 0 in it)."""
        out = self._without.get(fixed)
        if out is None:
            out = self._without[fixed] = [(j, sum(ws, flint.fmpq(0)) - ws[fixed])
                                          for j, ws in self.per_variable]
        return out

    def exact(self, pt: BoxPoint) -> flint.fmpq:
        """p at the box's centre, exactly."""
        if self.zero:
            return flint.fmpq(0)
        return flint.fmpq(self.P(*pt.integers), self.den * pt.D_powers[self.deg])

    def enclose(self, pt: BoxPoint) -> flint.arb:
        """A ball holding p(z) for every z of the box ``pt`` (memoised per box)."""
        out = pt.memo.get(id(self))
        if out is None:
            value = flint.arb(self.exact(pt))
            if self.zero or (pt.radii is None and pt.rho == 0):
                out = value
            else:
                if pt.radii is None:
                    terms = self.terms if pt.fixed is None else self._terms_without(pt.fixed)
                    bound = pt.rho * sum((dw * pt.K_powers[j] for j, dw in terms),
                                         flint.fmpq(0))
                else:
                    bound = sum((pt.K_powers[j] * sum((w * r for w, r in zip(ws, pt.radii)
                                                       if w and r), flint.fmpq(0))
                                 for j, ws in self.per_variable), flint.fmpq(0))
                out = value + flint.arb(0, flint.arb(bound).upper())
            pt.memo[id(self)] = out
        return out


@dataclass
class BoxPoint:
    """A box as centre N / D (``integers`` = N and D), its radius (``rho``, or one per variable
    in ``radii``; with ``fixed``, rho in every variable but that one, where it is 0) and the
    exact powers of D and of K = max |centre_i| + rho_i the majorants need, with the
    enclosures computed so far."""
    integers: list
    D_powers: list
    centre: list
    rho: flint.fmpq
    K_powers: list
    memo: dict = field(default_factory=dict)
    radii: list | None = None
    fixed: int | None = None


def box_point(centre: list[Fraction], rho, degree: int, fixed: int | None = None) -> BoxPoint:
    """The box around ``centre`` (one value per variable of the polynomials) of radius ``rho``
    (one rational, or one per variable; with ``fixed`` one rational, and 0 in that variable),
    for polynomials of total degree at most ``degree``."""
    q = fmpq
    centre = [Fraction(c) for c in centre]
    D = lcm(*(c.denominator for c in centre))
    integers = [flint.fmpz(c.numerator * (D // c.denominator)) for c in centre] + [flint.fmpz(D)]
    centre_q = [q(c) for c in centre]
    radii = None
    if isinstance(rho, (list, tuple)):
        radii = [q(Fraction(r)) for r in rho]
        rho_q = max(radii)
        K = max(abs(c) + r for c, r in zip(centre_q, radii))
    else:
        rho_q = q(Fraction(rho))
        K = max(abs(c) for c in centre_q) + rho_q
    powers, D_powers = [flint.fmpq(1)], [flint.fmpz(1)]
    for _ in range(degree):
        powers.append(powers[-1] * K)
        D_powers.append(D_powers[-1] * D)
    return BoxPoint(integers, D_powers, centre_q, rho_q, powers, radii=radii,
                    fixed=None if radii is not None else fixed)


def det3(m):
    return (m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]))


def minors(rows):
    """The four signed 3x3 minors of a 3x4 matrix (a vector orthogonal to its rows)."""
    return [(-1) ** j * det3([[r[i] for i in range(4) if i != j] for r in rows]) for j in range(4)]


def excludes_zero(a: flint.arb) -> bool:
    return not a.contains(0)
