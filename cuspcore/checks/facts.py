"""The paper's structural facts, established by elimination modulo primes.

* P_sing(rho1, rho2, rho3): eliminating the pose from {E1-R1, E2-R2, E3-R3, E4, J} gives the
  singular surface; we report its total degree in the rho_i (twice its degree in the R_i).
* Q(rho1, t1), t1 = y/x: the eliminant of the cusp curve onto (rho1, t1); we report its degree
  in t1 and in rho1 and whether it is irreducible.

Working modulo a prime p where beta = b3y^2 is a square (p splits in Q(b3y)) puts b3y in F_p,
so the computation is the reduction of the one over Q(b3y) at a degree-one prime.  Degrees are
kept for all but finitely many primes, and an irreducible reduction of the same degree proves
irreducibility over Q(b3y) (= Q when b3y is rational).  The facts are computed at two primes and
must agree; they are Monte-Carlo facts (a degree could drop at an unlucky prime, never rise),
not certified like the counts.
"""
from __future__ import annotations

from dataclasses import dataclass

import flint

from .. import msolve
from ..errors import CertificationError, MsolveError
from ..model import VARIABLES, Geometry, lift

__all__ = ["SingularSurface", "CuspEliminant", "singular_surface", "cusp_eliminant", "split_primes"]


def split_primes(g: Geometry, count: int = 2, start: int = (1 << 30)) -> list[tuple[int, int]]:
    """``count`` primes p = 3 mod 4 below ``start`` with beta a non-zero square mod p, each with
    a square root of beta mod p: the image of b3y (when b3y is irrational, either root is the
    image of b3y under one of the two primes above p, and the facts do not depend on it)."""
    out, p = [], start | 1
    beta = g.beta
    while len(out) < count:
        p -= 2
        if p % 4 != 3 or not flint.fmpz(p).is_prime() or beta.denominator % p == 0:
            continue
        a = beta.numerator * pow(beta.denominator, -1, p) % p
        if a and pow(a, (p - 1) // 2, p) == 1:
            root = pow(a, (p + 1) // 4, p)
            exact = g.b3y_rational
            if exact is not None:  # both roots are rational robots: take this one's
                root = exact.numerator * pow(exact.denominator, -1, p) % p
            out.append((p, root))
    return out


def _parse_mod(text: str, ctx, names):
    """One polynomial as msolve prints it modulo p ('3*R1^2*R2^1+5') into ``ctx``."""
    index = {n: i for i, n in enumerate(names)}
    terms = {}
    for term in text.replace(" ", "").split("+"):
        coeff, exps = 1, [0] * len(names)
        for factor in term.split("*"):
            if factor.isdigit():
                coeff *= int(factor)
            else:
                name, _, e = factor.partition("^")
                if name not in index:
                    raise MsolveError(f"unknown variable {name!r} in msolve output")
                exps[index[name]] += int(e or 1)
        key = tuple(exps)
        terms[key] = terms.get(key, 0) + coeff
    return ctx.from_dict(terms)


def _eliminant(g: Geometry, polys_of, kept: tuple[str, ...], p: int, b0: int, workers: int,
               timeout: float | None):
    """Generators (nmod_mpoly in ``kept``) of the elimination ideal onto ``kept``, modulo p."""
    names = VARIABLES + kept
    qctx = flint.fmpq_mpoly_ctx.get(names, "degrevlex")
    polys = polys_of(qctx)
    polys.append(qctx.gens()[4] - b0)
    basis = msolve.modular_basis(names, polys, p, eliminate=len(VARIABLES), threads=workers,
                                 timeout=timeout)
    kctx = flint.nmod_mpoly_ctx.get(kept, ordering="degrevlex", modulus=p)
    full = flint.nmod_mpoly_ctx.get(names, ordering="degrevlex", modulus=p)
    out = []
    for text in basis:
        poly = _parse_mod(text, full, names)
        degs = poly.degrees()
        if any(degs[:len(VARIABLES)]):
            continue  # still involves the pose: not in the elimination ideal
        out.append(kctx.from_dict({tuple(m[len(VARIABLES):]): int(c) for m, c in poly.to_dict().items()}))
    if not out:
        raise MsolveError("msolve returned no eliminant")
    return out


@dataclass(frozen=True)
class SingularSurface:
    """P_sing: total degree in (rho1, rho2, rho3), in (R1, R2, R3), number of terms."""
    degree_rho: int
    degree_R: int
    terms: int
    primes: tuple[int, ...]


@dataclass(frozen=True)
class CuspEliminant:
    """Q(rho1, t1): degrees, and irreducibility (over Q(b3y)) of the factor carrying the cusps."""
    degree_t1: int
    degree_rho1: int
    irreducible: bool
    primes: tuple[int, ...]


def _agree(values, what):
    if len(set(values)) != 1:
        raise CertificationError(f"{what} differs between primes: {values}")
    return values[0]


def singular_surface(g: Geometry, *, workers: int = 1, timeout: float | None = None) -> SingularSurface:
    """The singular surface polynomial P_sing's degrees (Monte-Carlo over two primes)."""
    primes, results = split_primes(g), []

    def polys(ctx):
        eq = g.equations
        *_, R1, R2, R3 = ctx.gens()
        E = [lift(e, ctx) for e in eq.E]
        return [E[0] - R1, E[1] - R2, E[2] - R3, E[3], lift(eq.J, ctx)]

    for p, b0 in primes:
        gens = _eliminant(g, polys, ("R1", "R2", "R3"), p, b0, workers, timeout)
        if len(gens) != 1:
            raise CertificationError("the singular locus does not project onto a hypersurface")
        P = gens[0]
        results.append((2 * P.total_degree(), P.total_degree(), len(P)))
    d_rho, d_R, terms = _agree(results, "P_sing")
    return SingularSurface(d_rho, d_R, terms, tuple(p for p, _ in primes))


def cusp_eliminant(g: Geometry, *, workers: int = 1, timeout: float | None = None) -> CuspEliminant:
    """Q(rho1, t1)'s degrees and irreducibility (Monte-Carlo over two primes).

    The elimination ideal onto (rho1, t1) is principal; factors free of t1 (from B1 = A1, where
    t1 = y/x is undefined) are dropped, and Q is what carries the cusps."""
    primes, results = split_primes(g), []

    def polys(ctx):
        eq = g.equations
        x, y = ctx.gens()[:2]
        r, t = ctx.gens()[-2:]
        curve = [lift(p, ctx) for p in eq.cusp_curve[:-1]]  # b is fixed mod p instead
        return [*curve, x ** 2 + y ** 2 - r ** 2, t * x - y]

    for p, b0 in primes:
        gens = _eliminant(g, polys, ("rho1", "t1"), p, b0, workers, timeout)
        if len(gens) != 1:
            raise CertificationError("the cusp curve's projection onto (rho1, t1) is not a curve")
        _, factors = gens[0].factor()
        carrying = [(f, e) for f, e in factors if f.degrees()[1] > 0]
        Q = 1
        for f, e in carrying:
            Q = Q * f ** e
        irreducible = len(carrying) == 1 and carrying[0][1] == 1
        results.append((Q.degrees()[1], Q.degrees()[0], irreducible))
    d_t, d_r, irr = _agree(results, "Q(rho1, t1)")
    return CuspEliminant(d_t, d_r, irr, tuple(p for p, _ in primes))
