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
faster than p over Q.  The weights sum_{|a| = d} |c_a| a_i are summed in floats and rounded up
to rationals by a factor that covers every rounding (exactly, in Fractions, for coefficients
out of the floats' range), and a derivative's majorant is derived from its polynomial's
exponents and weights (``Majorant.derivative``), so no majorant loops over terms in Python
(the 64 of a segment's G_k took 0.3-0.5 s to build that way, 0.11 s now).  A ``Majorant``
works in the variables of its polynomial's own context (the five of ``cuspcore.model``, or the
seven of a segment of designs).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from functools import lru_cache
from math import lcm

import flint
import numpy as np

from .balls import fmpq

__all__ = ["Majorant", "BoxPoint", "box_point", "FloatBox", "FloatTerms", "float_up", "det3",
           "minors", "excludes_zero"]


def _sizes(ints: list, den: int) -> np.ndarray:
    """|n| / den for each n: floats (each within 3 roundings of the exact value), or exact
    Fractions (an object array) when a float would overflow or lose its relative accuracy."""
    limit = 2 ** 1000
    if den < limit and all(abs(n) < limit for n in ints):
        sizes = np.abs(np.array([float(n) for n in ints], dtype=float)) / float(den)
        if np.all(sizes[sizes > 0] > 1e-290):
            return sizes
    return np.array([Fraction(abs(n), den) for n in ints], dtype=object)


def _sums(degrees: np.ndarray, weighted: np.ndarray, deg: int) -> np.ndarray:
    """out[d][i] = the sum of weighted[k][i] over the terms k of degree d."""
    out = np.zeros((deg + 1, weighted.shape[1]), dtype=weighted.dtype)
    if weighted.dtype == object:
        out[...] = Fraction(0)
    np.add.at(out, degrees, weighted)
    return out


def _upper(value, n_terms: int) -> flint.fmpq:
    """A rational upper bound of the exact sum of n_terms non-negative terms whose sum in
    floats (each term within a few roundings of its |c_a| times small integers) is ``value``:
    every operation rounds by at most 2^-53 relative, so (1 + (n + 6) 2^-52) covers them; an
    exact Fraction is returned as it is."""
    if isinstance(value, Fraction):
        return fmpq(value)
    q = Fraction(value)
    return fmpq(q + q * Fraction(n_terms + 6, 2 ** 52))


@lru_cache(maxsize=16)
def _homogeneous(names: tuple[str, ...]):
    return flint.fmpz_mpoly_ctx.get((*names, "h"), "degrevlex")


class Majorant:
    """One polynomial, ready to be evaluated exactly at a box's centre and enclosed over it."""
    __slots__ = ("P", "den", "deg", "terms", "zero", "per_variable", "_without", "_moments",
                 "_floats")

    def __init__(self, p):
        monoms = p.monoms()
        self.zero = p.is_zero()
        self.den = lcm(1, *(int(cf.q) for cf in p.coeffs()))
        ints = [int(cf) for cf in (p * self.den).coeffs()]   # den * p: integer coefficients
        exps = np.array(monoms, dtype=np.int64).reshape(len(monoms), len(p.context().names()))
        degrees = exps.sum(axis=1)
        self.deg = int(degrees.max(initial=0))
        self.P = _homogeneous(tuple(p.context().names())).from_dict(
            {(*e, self.deg - d): n for e, d, n in zip(monoms, degrees.tolist(), ints)})
        # the bounds need sums of |c_a| a_i by degree: in floats, made upper bounds in
        # ``_upper`` (exact Fractions when a coefficient is out of the floats' range); the
        # exponents and sizes are kept for the derivatives
        self._moments = (exps, degrees, _sizes(ints, self.den))
        self._set_bounds(_sums(degrees, self._moments[2][:, None] * exps, self.deg),
                         len(ints))
        self._without = {}
        size = self._moments[2]
        # the signed coefficients in floats, each within 3 roundings of the exact one (none
        # when a size is an exact Fraction: out of the floats' range)
        self._floats = None if size.dtype == object else \
            FloatTerms.of(exps, size * np.sign(np.array(ints, dtype=float)), 3)

    def _set_bounds(self, by_var: np.ndarray, n_terms: int) -> None:
        """``terms`` and ``per_variable`` from by_var[d][i], the sum over the n_terms terms of
        degree d of |c_a| a_i (floats or Fractions; upper bounds of the exact sums here)."""
        self.terms, self.per_variable = [], []
        for d in range(1, by_var.shape[0]):
            row = by_var[d]
            if not any(row):
                continue
            ws = [_upper(v, n_terms) for v in row.tolist()]
            self.terms.append((d - 1, sum(ws, flint.fmpq(0))))
            self.per_variable.append((d - 1, ws))

    def derivative(self, i: int) -> "Majorant":
        """The majorant of dp/dz_i (z_i the i-th variable of p's context), from this one's data:
        the homogenised polynomial differentiated, the bounds from the terms' exponents and
        sizes (no pass over the derivative's terms in Python)."""
        exps, degrees, size = self._moments
        out = Majorant.__new__(Majorant)
        out.P = self.P.derivative(i)
        out.zero = out.P.is_zero()
        out.den, out.deg = self.den, max(self.deg - 1, 0)
        # the term c_a z^a gives a_i c_a z^(a - e_i), of degree |a| - 1
        weight = size * exps[:, i]
        lowered = exps.copy()
        lowered[:, i] -= 1
        keep = weight > 0
        out._moments = (lowered[keep], degrees[keep] - 1, weight[keep])
        out._set_bounds(_sums(out._moments[1], out._moments[2][:, None] * out._moments[0],
                              out.deg), int(keep.sum()))
        out._without = {}
        f = self._floats
        out._floats = None if f is None else \
            FloatTerms.of(out._moments[0], (f.coeffs * exps[:, i])[keep], f.rounds + 1)
        return out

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
        """A ball holding p(z) for every z of the box ``pt`` (memoised per box); for a box made
        with ``floats=True``, from floats over its float superset when the floats' range
        allows (``FloatTerms``), else as for any box."""
        out = pt.memo.get(id(self))
        if out is None and pt.floats is not None and self._floats is not None:
            out = self._floats.enclose(pt.floats)
            if out is not None:
                pt.memo[id(self)] = out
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


@dataclass(frozen=True)
class FloatBox:
    """A box in floats: centre m, radii r >= 0 (floats), M = |m| + r rounded up, and the powers
    m_j^e, M_j^e (e = 0 .. degree) by repeated multiplication (each one rounding more than the
    last): ``FloatTerms.enclose`` counts those roundings."""
    m: np.ndarray
    r: np.ndarray
    M: np.ndarray
    pm: np.ndarray
    pM: np.ndarray

    @classmethod
    def around(cls, centre: list[Fraction], radii: list[Fraction], degree: int) -> "FloatBox":
        """The float box holding the box (centre +- radii) (exact): centre rounded to floats,
        radii enlarged by the rounding and rounded up."""
        m = np.array([float(c) for c in centre])
        r = np.array([float_up(rad + abs(c - Fraction(x))) for c, rad, x in
                      zip(centre, radii, m.tolist())])
        # round to nearest, then one ulp up (0 where the box is the point 0 in a variable)
        M = np.where((m == 0) & (r == 0), 0.0, np.nextafter(np.abs(m) + r, np.inf))
        return cls(m, r, M, _powers(m, degree), _powers(M, degree))


def float_up(q: Fraction) -> float:
    """The least float >= q (q >= 0, in the floats' range)."""
    x = float(q)
    return x if Fraction(x) >= q else float(np.nextafter(x, np.inf))


def _powers(x: np.ndarray, degree: int) -> np.ndarray:
    """out[j, e] = x_j^e by repeated multiplication (x_j^e within e - 1 roundings)."""
    out = np.ones((len(x), degree + 1))
    out[:, 1:] = x[:, None]
    with np.errstate(over="ignore"):     # powers beyond the floats: never used (``_in_range``)
        return np.multiply.accumulate(out, axis=1)


class FloatTerms:
    """A polynomial's terms in floats, for enclosures over a ``FloatBox`` with every rounding
    bounded: floats replace the exact value at the centre where a box is wide enough that the
    rounding of that value does not matter (a Krawczyk test's Jacobian).

    The coefficients c~ are each within ``rounds`` roundings of c; with N terms, n variables
    and D = sum_j (the largest exponent of z_j), each term c~ m^a, computed as a product, is
    within R = rounds + D + n roundings of c m^a.  So (Higham, Accuracy and Stability of
    Numerical Algorithms, lemma 3.1 and (4.4), any order of the sum; gamma_k = k u / (1 - k u),
    u = 2^-53) |fl(p(m)) - p(m)| <= gamma_(R + N) sum |c m^a|, below (R + N) 2^-52 times the
    computed sum of |terms| (k u < 2^-30 here).  Over the box, by the mean value theorem on
    each monomial, |p(z) - p(m)| <= sum_a |c_a| sum_j a_j r_j M^(a - e_j) = sum_a |c_a| M^a
    sum_j a_j (r_j / M_j) (M_j >= |m_j| + r_j; this per-variable bound is much tighter than the
    majorants' single K where some variables are small, as c, s and t are): in floats, all
    terms positive, within R + N + n + 3 roundings, made an upper bound by (1 + (R + N + n + 4)
    2^-52) (``variation``).  The floats' range is checked (no intermediate result below
    2^-960 unless exactly 0, none above 2^960, so that every rounding is relative): else
    ``enclose`` returns None and the caller takes the exact route."""
    __slots__ = ("exps", "coeffs", "rounds", "top", "log_c", "owner")

    @classmethod
    def of(cls, exps: np.ndarray, coeffs: np.ndarray, rounds: int,
           owner: np.ndarray | None = None) -> "FloatTerms":
        """Terms (exponents (N, n), coefficients in floats within ``rounds`` roundings);
        ``owner``: for several polynomials side by side, the index of each term's."""
        out = cls()
        out.exps, out.coeffs, out.rounds = exps, coeffs, rounds
        out.owner = owner
        out.top = exps.max(axis=0) if len(exps) else np.zeros(exps.shape[1], dtype=np.int64)
        nz = np.abs(coeffs[coeffs != 0])
        out.log_c = (float(np.log2(nz.min())), float(np.log2(nz.max()))) if len(nz) else None
        return out

    @classmethod
    def of_poly(cls, p, absolute: bool = False) -> "FloatTerms | None":
        """The terms of a flint polynomial over Q (their absolute values with ``absolute``),
        each coefficient correctly rounded to a float; None when one is out of the floats'
        range."""
        try:
            coeffs = np.array([int(c.p) / int(c.q) for c in p.coeffs()])  # correctly rounded
        except OverflowError:
            return None
        size = np.abs(coeffs)
        if not np.all((size > 2.0 ** -900) & (size < 2.0 ** 900)):
            return None
        n = len(p.context().names())
        exps = np.array(p.monoms(), dtype=np.int64).reshape(len(coeffs), n)
        return cls.of(exps, np.abs(coeffs) if absolute else coeffs, 1)

    def derivative(self, j: int) -> "FloatTerms":
        """The terms of d/dz_j (one rounding more: the coefficient times the exponent)."""
        e = self.exps[:, j]
        keep = e > 0
        exps = self.exps[keep].copy()
        exps[:, j] -= 1
        return FloatTerms.of(exps, (self.coeffs * e)[keep], self.rounds + 1,
                             None if self.owner is None else self.owner[keep])

    @staticmethod
    def side_by_side(polys: list["FloatTerms"]) -> "FloatTerms":
        """Several polynomials (same variables) as one, each term owned by its polynomial."""
        exps = np.concatenate([p.exps for p in polys])
        owner = np.concatenate([np.full(len(p.coeffs), i, dtype=np.int64)
                                for i, p in enumerate(polys)])
        return FloatTerms.of(exps, np.concatenate([p.coeffs for p in polys]),
                             max(p.rounds for p in polys), owner)

    def variation(self, box: "FloatBox", weights=None) -> float | None:
        """An upper bound (a float) of sum_i w_i sum_a |c_a| sum_j a_j r_j M^(a - e_j) over the
        polynomials i side by side (``weights`` w_i >= 0, floats, default 1): for each, a bound
        of |p_i(z) - p_i(m)| over ``box``, and of |P_i|(M) - |P_i|(M - r) for |P_i| its
        absolute polynomial.  Rounding as in the class docstring; None out of the floats'
        range."""
        if self.log_c is None:
            return 0.0
        return self._variation(box, weights) if self._in_range(box) else None

    def _variation(self, box: "FloatBox", weights) -> float | None:
        N, n = self.exps.shape
        W = np.abs(self.coeffs)
        for j in range(n):
            W *= box.pM[j, self.exps[:, j]]
        live = box.r > 0
        q = np.where(live, box.r / np.where(live, box.M, 1.0), 0.0)
        if np.any(q[live] < 2.0 ** -960):
            return None            # (no rounding below the floats' range: it is not relative)
        slope = self.exps @ q                  # sum_j a_j q_j, per term (n + 1 roundings)
        parts = W * slope
        if weights is not None:
            w = np.asarray(weights, dtype=float)[self.owner]
            parts *= w
        else:
            w = 1.0
        if np.any((parts < 2.0 ** -960) & (W > 0) & (slope > 0) & (w > 0)):
            return None
        bound = float(np.sum(parts))
        R = self.rounds + int(self.top.sum()) + n
        # R for W, n + 1 for the slope, 2 for the products, N for the sum; then one more
        out = bound * (1 + (R + N + n + 4) * 2.0 ** -52) * (1 + 2.0 ** -50)
        return out if np.isfinite(out) else None

    def _in_range(self, box: FloatBox) -> bool:
        if np.any(self.top >= box.pM.shape[1]):
            return False                       # (powers beyond the box's tables)
        lo_c, hi_c = self.log_c
        small = np.where(box.m != 0, np.minimum(np.abs(box.m), box.M), box.M)
        small = np.where(small > 0, small, 1.0)
        big = np.maximum(np.maximum(np.abs(box.m), box.M), 1.0)
        with np.errstate(divide="ignore"):
            lo = lo_c + float(np.sum(self.top * np.minimum(0.0, np.log2(small))))
            hi = hi_c + float(np.sum(self.top * np.log2(big))) + np.log2(len(self.coeffs) + 1) + 8
        return lo > -960 and hi < 960

    def enclose(self, box: FloatBox) -> flint.arb | None:
        """A ball holding p(z) for every z of ``box``, or None (out of the floats' range)."""
        N, n = self.exps.shape
        if self.log_c is None:
            return flint.arb(0)
        if not self._in_range(box):
            return None
        mono = self.coeffs.copy()
        for j in range(n):
            mono *= box.pm[j, self.exps[:, j]]
        value, size = float(np.sum(mono)), float(np.sum(np.abs(mono)))
        spread = self._variation(box, None)
        if spread is None or not (np.isfinite(value) and np.isfinite(size)):
            return None
        R = self.rounds + int(self.top.sum()) + n
        # the rounding of the value, then the spread over the box; the two operations below
        # and the last product, each within 2^-53, are covered by its factor
        rad = (size * ((R + N) * 2.0 ** -52) + spread) * (1 + 2.0 ** -50)
        return flint.arb(value, rad) if np.isfinite(rad) else None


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
    floats: FloatBox | None = None


def box_point(centre: list[Fraction], rho, degree: int, fixed: int | None = None,
              floats: bool = False) -> BoxPoint:
    """The box around ``centre`` (one value per variable of the polynomials) of radius ``rho``
    (one rational, or one per variable; with ``fixed`` one rational, and 0 in that variable),
    for polynomials of total degree at most ``degree``.  With ``floats``, enclosures over it
    are made in floats over a float box holding it (``FloatTerms``): wider by ~2^-52 of the
    centre and by the floats' rounding of the values, for boxes much wider than that."""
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
    box = None
    if floats and all(abs(c) < 2 ** 900 for c in centre):
        each = [Fraction(r) for r in rho] if radii is not None else \
            [Fraction(0) if i == fixed else Fraction(rho) for i in range(len(centre))]
        box = FloatBox.around(centre, each, degree)
    return BoxPoint(integers, D_powers, centre_q, rho_q, powers, radii=radii,
                    fixed=None if radii is not None else fixed, floats=box)


def det3(m):
    return (m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]))


def minors(rows):
    """The four signed 3x3 minors of a 3x4 matrix (a vector orthogonal to its rows)."""
    return [(-1) ** j * det3([[r[i] for i in range(4) if i != j] for r in rows]) for j in range(4)]


def excludes_zero(a: flint.arb) -> bool:
    return not a.contains(0)
