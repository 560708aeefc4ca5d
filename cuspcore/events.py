"""The DV system along a segment of designs, and Krawczyk certificates of its events.

A design is the vector p = (A2x, A3x, A3y, d1, d2, d3) with an orientation sigma.  Along the
segment p(t) = p0 + t dp (exact rationals, t in [0, 1]) the model of ``cuspcore.model`` becomes
polynomial once the platform coordinates are unknowns too: variables (x, y, c, s, b, b3x, t)
with

    BX = 2 d1(t) b3x - (d1(t)^2 + d3(t)^2 - d2(t)^2) = 0,     B = b^2 + b3x^2 - d3(t)^2 = 0

(b3x and b^2 = beta are those of the design p(t)), and E1..E4, J, M_k, D_k built exactly as in
``PoseEquations.of`` / ``dv_polynomials`` (same determinants, same order), with A2x(t), A3x(t),
A3y(t), d1(t) linear in t.  At a rational t and with b3x substituted, they *are* the polynomials
of the design p(t) (``tests/test_family.py`` checks it at t = 0 and 1 with flint).

Local system of one DV point (docs/design.md section 9): G_k = (E4, J, M_k, D_k, BX, B) in
Z = (x, y, c, s, b, b3x) at fixed t.  A DV point at which G_k is regular moves smoothly with t.

Events, as square systems (unknowns u):

* swap of DV points i, j (minors k_i, k_j): G_{k_i}(Z_i; t), G_{k_j}(Z_j; t) sharing b, b3x,
  and x_i^2 + y_i^2 - x_j^2 - y_j^2, in u = (X_i, X_j, b, b3x, t) (11 x 11);
* fold of a DV point (minor k): G_k(Z; t) and det F_X (F = (E4, J, M_k, D_k), F_X its 4x4
  Jacobian in X = (x, y, c, s)), in u = (X, b, b3x, t) (7 x 7).

``certify_swap`` / ``certify_fold`` run the Krawczyk test (as ``cuspcore.proof`` does for cusps)
on a box of radius r around a refined centre: polynomial values at the centre are exact
(integers, through the homogenised polynomial) turned into arb balls; the Jacobian over the box
is the exact value at a nearby short centre widened by the rigorous majorant of
``cuspcore.enclosure`` (radius enlarged to cover the box); the rest is arb at 512 bits.  If
K(box) lies in the interior of the box, the box holds exactly one solution of the event system
(Krawczyk 1969, Moore 1977), and the system's Jacobian is invertible on it (the solution is
isolated).  The certificate also checks over the box: sign(b) = sigma, the rows
{dE_i : i != k} independent (so that the solution lies on the cusp curve C: section 11, step
1), the tangent of Gamma_k non-zero (so D_k = 0 makes it a critical point of rho1 on C, a DV
point: section 11, step 2), and, for a swap, that the two pose boxes are disjoint (two
distinct DV points).  Not proven here: that the order of rho1 really changes at a swap (that
would need the two local systems regular over the box and the sign of d(rho_i - rho_j)/dt),
nor that a fold is a birth or a death (the exact analyses on both sides say which).  The exact
enclosure [t_lo, t_hi] of t* is the box's t-interval.  What is *not* proven here: that the two
certified solutions are the DV points the float tracking followed (they are where it led), and
that no other event lies elsewhere.
"""
from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from functools import cached_property
from math import lcm

import flint
import numpy as np

from .enclosure import box_point, det3, minors
from .errors import GeometryError
from .exact import Interval, arb_precision, to_str
from .model import Geometry, _det

__all__ = ["PARAMS", "SEG_VARIABLES", "SegmentSystem", "FloatSystem", "EventCertificate",
           "certify_swap", "certify_fold", "design_vector"]

PARAMS = Geometry.FIELDS                       # A2x, A3x, A3y, d1, d2, d3
SEG_VARIABLES = ("x", "y", "c", "s", "b", "b3x", "t")
_POSE = SEG_VARIABLES[:4]
_PREC = 512


def _q(v) -> flint.fmpq:
    v = Fraction(v)
    return flint.fmpq(v.numerator, v.denominator)


def design_vector(g: Geometry) -> tuple[Fraction, ...]:
    """(A2x, A3x, A3y, d1, d2, d3) of ``g`` (exact)."""
    return tuple(getattr(g, f) for f in PARAMS)


def _grad(p) -> list:
    return [p.derivative(v) for v in _POSE]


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
        E1 = x ** 2 + y ** 2
        E2 = (x + d1 * c - A2x) ** 2 + (y + d1 * s) ** 2
        E3 = (x + bx * c - b * s - A3x) ** 2 + (y + bx * s + b * c - A3y) ** 2
        E4 = c ** 2 + s ** 2 - 1
        grads = [_grad(e) for e in (E1, E2, E3, E4)]
        J = _det(grads)
        gJ = _grad(J)
        M = tuple(_det([grads[i] for i in range(4) if i != k] + [gJ]) for k in range(4))
        D = tuple(_det([grads[3], gJ, _grad(M[k]), grads[0]]) for k in range(4))
        self.E, self.J, self.M, self.D = (E1, E2, E3, E4), J, M, D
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

    def floats(self, k: int) -> "FloatSystem":
        """G_k evaluated in floats (value and Jacobian in the 7 variables)."""
        if k not in self._float:
            self._float[k] = FloatSystem(self.local(k))
        return self._float[k]

    @cached_property
    def rows_float(self) -> "FloatSystem":
        """The gradient rows dE_1..dE_4 in X, in floats (16 polynomials)."""
        return FloatSystem([q for e in self.E for q in _grad(e)])

    @cached_property
    def _exact(self) -> dict:
        return {}

    def exact(self, k: int) -> "_ExactLocal":
        if k not in self._exact:
            self._exact[k] = _ExactLocal(self, k)
        return self._exact[k]


class FloatSystem:
    """Polynomials of Q[x, y, c, s, b, b3x, t] evaluated in floats with their gradients, all at
    once (steering only: no guarantee)."""

    def __init__(self, polys):
        exps, coeffs, owner = [], [], []
        for n, p in enumerate(polys):
            for e, cf in zip(p.monoms(), p.coeffs()):
                exps.append([int(v) for v in e])
                coeffs.append(float(cf))
                owner.append(n)
        self.n = len(polys)
        # long double residuals (x87: 64-bit mantissa where the platform has it): the values
        # of these large polynomials cancel a lot, and Newton stalls at their noise floor
        self.coeffs_long = np.array([np.longdouble(int(cf.p)) / np.longdouble(int(cf.q))
                                     for p in polys for cf in p.coeffs()], dtype=np.longdouble)
        self.exps = np.array(exps, dtype=np.int64).reshape(-1, len(SEG_VARIABLES))
        self.coeffs = np.array(coeffs)
        self.owner = np.array(owner, dtype=np.int64)
        self.top = int(self.exps.max()) if len(exps) else 0
        self.starts = np.searchsorted(self.owner, np.arange(self.n))
        if len(set(self.starts.tolist())) != self.n:
            self.starts = None      # a zero polynomial: ``batch`` falls back to ``__call__``

    def values(self, z) -> np.ndarray:
        """The values (n,) at z (7 floats), without the Jacobian, computed in long double
        (returned as floats)."""
        z = np.asarray(z, dtype=np.longdouble)
        pw = z[:, None] ** np.arange(self.top + 1)[None, :]
        with np.errstate(over="ignore", invalid="ignore"):   # a diverging corrector: inf/nan
            mono = self.coeffs_long.copy()
            for v in range(len(z)):
                mono *= pw[v, self.exps[:, v]]
            out = np.zeros(self.n, dtype=np.longdouble)
            np.add.at(out, self.owner, mono)
            return out.astype(float)

    def batch(self, Z) -> tuple[np.ndarray, np.ndarray]:
        """(values (P, n), Jacobians (P, n, 7)) at the P points of Z (P x 7 floats)."""
        Z = np.asarray(Z, dtype=float)
        if self.starts is None:
            out = [self(z) for z in Z]
            return np.array([v for v, _ in out]), np.array([j for _, j in out])
        P, nv = Z.shape
        pw = Z[:, :, None] ** np.arange(self.top + 1)[None, None, :]
        cols = [pw[:, v, :][:, self.exps[:, v]] for v in range(nv)]
        pre = [np.ones((P, len(self.coeffs)))]
        for v in range(nv):
            pre.append(pre[-1] * cols[v])
        suf = [np.ones((P, len(self.coeffs)))]
        for v in reversed(range(nv)):
            suf.append(suf[-1] * cols[v])
        suf = suf[::-1]
        val = np.add.reduceat(self.coeffs * pre[nv], self.starts, axis=1)
        jac = np.empty((P, self.n, nv))
        for v in range(nv):
            e = self.exps[:, v]
            d = pw[:, v, :][:, np.maximum(e - 1, 0)] * np.where(e > 0, e, 0)
            jac[:, :, v] = np.add.reduceat(self.coeffs * pre[v] * suf[v + 1] * d, self.starts,
                                           axis=1)
        return val, jac

    def __call__(self, z) -> tuple[np.ndarray, np.ndarray]:
        """(values (n,), Jacobian (n, 7)) at the point z (7 floats)."""
        z = np.asarray(z, dtype=float)
        nv = len(z)
        pw = z[:, None] ** np.arange(self.top + 1)[None, :]
        cols = [pw[v, self.exps[:, v]] for v in range(nv)]
        pre = [np.ones(len(self.coeffs))]
        for v in range(nv):
            pre.append(pre[-1] * cols[v])
        suf = [np.ones(len(self.coeffs))]
        for v in reversed(range(nv)):
            suf.append(suf[-1] * cols[v])
        suf = suf[::-1]   # suf[v] = prod_{w >= v}
        val = np.bincount(self.owner, self.coeffs * pre[nv], minlength=self.n)
        jac = np.empty((self.n, nv))
        for v in range(nv):
            e = self.exps[:, v]
            d = np.where(e > 0, pw[v, np.maximum(e - 1, 0)], 0.0) * e
            jac[:, v] = np.bincount(self.owner, self.coeffs * pre[v] * suf[v + 1] * d,
                                    minlength=self.n)
        return val, jac


# -- exact enclosures ------------------------------------------------------------------------

_HOM = flint.fmpz_mpoly_ctx.get((*SEG_VARIABLES, "h"), "degrevlex")


class _Majorant:
    """As ``cuspcore.enclosure.Majorant``, for polynomials of Q[x, y, c, s, b, b3x, t]: exact
    value at a box's centre (homogenised integer polynomial) plus the rigorous bound
    rho * sum_a |c_a| |a| K^(|a|-1)."""
    __slots__ = ("P", "den", "deg", "terms", "zero")

    def __init__(self, p):
        monoms = p.monoms()
        self.zero = p.is_zero()
        self.deg = max((sum(int(v) for v in e) for e in monoms), default=0)
        self.den = lcm(1, *(int(cf.q) for cf in p.coeffs()))
        by_degree, hom = {}, {}
        for exps, cf in zip(monoms, (p * self.den).coeffs()):
            n, d = int(cf), sum(int(v) for v in exps)
            hom[(*(int(v) for v in exps), self.deg - d)] = n
            if d:
                by_degree[d] = by_degree.get(d, 0) + abs(n)
        self.P = _HOM.from_dict(hom) if hom else _HOM.from_dict({})
        self.terms = [(d - 1, flint.fmpq(d * w, self.den)) for d, w in by_degree.items()]

    def exact(self, pt) -> flint.fmpq:
        if self.zero:
            return flint.fmpq(0)
        return flint.fmpq(self.P(*pt.integers), self.den * pt.D_powers[self.deg])

    def enclose(self, pt) -> flint.arb:
        out = pt.memo.get(id(self))
        if out is None:
            value = flint.arb(self.exact(pt))
            if pt.rho == 0 or self.zero:
                out = value
            else:
                bound = pt.rho * sum((dw * pt.K_powers[j] for j, dw in self.terms),
                                     flint.fmpq(0))
                out = value + flint.arb(0, flint.arb(bound).upper())
            pt.memo[id(self)] = out
        return out


class _ExactLocal:
    """G_k, its Jacobian in the 7 variables, the rows dE_i in X and (for folds) the second
    derivatives of F = (E4, J, M_k, D_k), ready for enclosures."""

    def __init__(self, seg: SegmentSystem, k: int):
        self.k = k
        polys = seg.local(k)
        self.G = [_Majorant(p) for p in polys]
        self.dG = [[_Majorant(p.derivative(v)) for v in SEG_VARIABLES] for p in polys]
        self.rows = [[_Majorant(q) for q in _grad(e)] for e in seg.E]
        self._polys = polys
        self.degree = max(p.total_degree() for p in polys)

    @cached_property
    def d2F(self):
        """d2F[i][j][l] = d^2 F_i / dX_j du_l (F the first 4 polynomials of G_k)."""
        return [[[_Majorant(self._polys[i].derivative(_POSE[j]).derivative(v))
                  for v in SEG_VARIABLES] for j in range(4)] for i in range(4)]


def _dyadic(v: float | Fraction, bits: int) -> Fraction:
    return Fraction(round(Fraction(v) * (1 << bits)), 1 << bits)


def _ball(lo: Fraction, hi: Fraction) -> flint.arb:
    mid, rad = (lo + hi) / 2, (hi - lo) / 2
    return flint.arb(_q(mid)) + flint.arb(0, flint.arb(_q(rad)).upper())


@dataclass(frozen=True)
class EventCertificate:
    """A Krawczyk certificate: ``box`` (exact, one interval per unknown of the event system,
    ``variables`` names them) holds exactly one solution of the event system, with the checks
    of the module docstring; ``t`` = (t_lo, t_hi) encloses t*; ``minors`` the k used (0-based)."""
    kind: str
    variables: tuple[str, ...]
    box: tuple[Interval, ...]
    minors: tuple[int, ...]
    radius: Fraction

    @property
    def t(self) -> Interval:
        return self.box[-1]

    def to_dict(self) -> dict:
        return {"kind": self.kind, "minors": [k + 1 for k in self.minors],
                "radius": to_str(self.radius),
                "box": {v: [to_str(lo), to_str(hi)]
                        for v, (lo, hi) in zip(self.variables, self.box)}}


# -- the event systems ------------------------------------------------------------------------

class _SwapSystem:
    """u = (X_i, X_j, b, b3x, t): G_{k_i}(X_i, b, b3x, t) (6), the first 4 of G_{k_j}(X_j, ...),
    and |P_i|^2 - |P_j|^2."""
    kind = "swap"
    variables = ("x_i", "y_i", "c_i", "s_i", "x_j", "y_j", "c_j", "s_j", "b", "b3x", "t")

    def __init__(self, seg: SegmentSystem, ki: int, kj: int):
        self.seg, self.minors = seg, (ki, kj)
        self.fi, self.fj = seg.floats(ki), seg.floats(kj)

    @staticmethod
    def blocks(u):
        return [*u[0:4], *u[8:11]], [*u[4:8], *u[8:11]]

    def float_eval(self, u):
        zi, zj = self.blocks(u)
        vi, Ji = self.fi(zi)
        vj, Jj = self.fj(zj)
        swap = u[0] ** 2 + u[1] ** 2 - u[4] ** 2 - u[5] ** 2
        f = np.concatenate([vi[:4], vj[:4], vi[4:6], [swap]])
        A = np.zeros((11, 11))
        ci = [0, 1, 2, 3, 8, 9, 10]
        cj = [4, 5, 6, 7, 8, 9, 10]
        A[np.ix_(range(4), ci)] = Ji[:4]
        A[np.ix_(range(4, 8), cj)] = Jj[:4]
        A[np.ix_(range(8, 10), ci)] = Ji[4:6]
        A[10, [0, 1, 4, 5]] = [2 * u[0], 2 * u[1], -2 * u[4], -2 * u[5]]
        return f, A

    def exact_f(self, centre):
        """Exact values (fmpq) of the system at a rational centre."""
        zi, zj = self.blocks(centre)
        Ei, Ej = self.seg.exact(self.minors[0]), self.seg.exact(self.minors[1])
        pi, pj = box_point(zi, Fraction(0), Ei.degree), box_point(zj, Fraction(0), Ej.degree)
        f = [m.exact(pi) for m in Ei.G[:4]] + [m.exact(pj) for m in Ej.G[:4]]
        f += [m.exact(pi) for m in Ei.G[4:6]]
        f.append(_q(centre[0] ** 2 + centre[1] ** 2 - centre[4] ** 2 - centre[5] ** 2))
        return f

    def jac_enclosure(self, centre, rho):
        zi, zj = self.blocks(centre)
        Ei, Ej = self.seg.exact(self.minors[0]), self.seg.exact(self.minors[1])
        pi, pj = box_point(zi, rho, Ei.degree), box_point(zj, rho, Ej.degree)
        zero = flint.arb(0)
        A = [[zero] * 11 for _ in range(11)]
        ci = [0, 1, 2, 3, 8, 9, 10]
        cj = [4, 5, 6, 7, 8, 9, 10]
        for r in range(4):
            for a, col in enumerate(ci):
                A[r][col] = Ei.dG[r][a].enclose(pi)
            for a, col in enumerate(cj):
                A[4 + r][col] = Ej.dG[r][a].enclose(pj)
        for r in (4, 5):
            for a, col in enumerate(ci):
                A[4 + r][col] = Ei.dG[r][a].enclose(pi)
        X = [_ball(c - rho, c + rho) for c in centre]
        A[10][0], A[10][1], A[10][4], A[10][5] = 2 * X[0], 2 * X[1], -2 * X[4], -2 * X[5]
        return A

    def side_checks(self, centre, rho) -> bool:
        zi, zj = self.blocks(centre)
        ok = _on_curve(self.seg.exact(self.minors[0]), zi, rho, self.seg.sigma) and \
            _on_curve(self.seg.exact(self.minors[1]), zj, rho, self.seg.sigma)
        # two distinct DV points: the pose boxes are disjoint
        return ok and any(abs(centre[a] - centre[a + 4]) > 2 * rho for a in range(4))


class _FoldSystem:
    """u = (X, b, b3x, t): G_k (6) and det F_X."""
    kind = "fold"
    variables = ("x", "y", "c", "s", "b", "b3x", "t")

    def __init__(self, seg: SegmentSystem, k: int):
        self.seg, self.minors = seg, (k,)
        self.fl = seg.floats(k)

    def float_eval(self, u):
        v, Jm = self.fl(u)
        A = Jm[:4, :4]
        det = np.linalg.det(A)
        # d det / du_l by central differences of the float Jacobian (steering only)
        row = np.empty(7)
        for l in range(7):
            h = 1e-7 * (1 + abs(u[l]))
            up, dn = np.array(u, float), np.array(u, float)
            up[l] += h
            dn[l] -= h
            row[l] = (np.linalg.det(self.fl(up)[1][:4, :4])
                      - np.linalg.det(self.fl(dn)[1][:4, :4])) / (2 * h)
        return np.concatenate([v, [det]]), np.vstack([Jm, row])

    def exact_f(self, centre):
        E = self.seg.exact(self.minors[0])
        pt = box_point(list(centre), Fraction(0), E.degree)
        f = [m.exact(pt) for m in E.G]
        A = flint.fmpq_mat(4, 4, [E.dG[i][j].exact(pt) for i in range(4) for j in range(4)])
        f.append(A.det())
        return f

    def jac_enclosure(self, centre, rho):
        E = self.seg.exact(self.minors[0])
        pt = box_point(list(centre), rho, E.degree)
        A = [[E.dG[r][a].enclose(pt) for a in range(7)] for r in range(6)]
        FX = [[A[i][j] for j in range(4)] for i in range(4)]
        cof = [[(-1) ** (i + j) * det3([[FX[r][c] for c in range(4) if c != j]
                                        for r in range(4) if r != i]) for j in range(4)]
               for i in range(4)]
        d2 = E.d2F
        row = [sum((cof[i][j] * d2[i][j][l].enclose(pt) for i in range(4) for j in range(4)),
                   flint.arb(0)) for l in range(7)]
        return A + [row]

    def side_checks(self, centre, rho) -> bool:
        return _on_curve(self.seg.exact(self.minors[0]), list(centre), rho, self.seg.sigma)


def _on_curve(E: _ExactLocal, z, rho, sigma) -> bool:
    """Over the box: sign(b) = sigma, the rows {dE_i : i != k} independent (the solution lies
    on the cusp curve C, which is Gamma_k = {E4 = J = M_k = 0} there: section 11, step 1) and
    the tangent T of Gamma_k (the 3x3 minors of [dE4; dJ; dM_k]) non-zero, so that D_k =
    grad r . T = 0 makes the solution a critical point of rho1 on C: a DV point."""
    blo, bhi = z[4] - rho, z[4] + rho
    if not ((blo > 0) if sigma > 0 else (bhi < 0)):
        return False
    pt = box_point(list(z), rho, E.degree)
    rows = [[m.enclose(pt) for m in E.rows[i]] for i in range(4) if i != E.k]
    if not any(not d.contains(0) for d in minors(rows)):
        return False
    tangent_rows = [[E.dG[i][j].enclose(pt) for j in range(4)] for i in range(3)]
    return any(not d.contains(0) for d in minors(tangent_rows))


def _refine(system, u0, *, float_steps: int = 8, exact_steps: int = 4, bits: int = 120):
    """Newton in floats from u0, then Newton with exact residuals at dyadic centres (2^-bits)
    and the float Jacobian: a rational centre within ~2^-bits of the solution (steering)."""
    u = np.array(u0, dtype=float)
    for _ in range(float_steps):
        f, A = system.float_eval(u)
        try:
            du = np.linalg.solve(A, f)
        except np.linalg.LinAlgError:
            return None
        u = u - du
        if not np.all(np.isfinite(u)):
            return None
        if np.max(np.abs(du) / (1 + np.abs(u))) < 1e-15:
            break
    centre = [_dyadic(v, bits) for v in u]
    for _ in range(exact_steps):
        f = system.exact_f(centre)
        _, A = system.float_eval(np.array([float(c) for c in centre]))
        rhs = np.array([float(Fraction(int(v.p), int(v.q))) for v in f])
        try:
            du = np.linalg.solve(A, rhs)
        except np.linalg.LinAlgError:
            return None
        centre = [_dyadic(c - Fraction(float(d)), bits) for c, d in zip(centre, du)]
        if np.max(np.abs(du)) < 2.0 ** -(bits - 8):
            break
    return centre


def _krawczyk(system, centre, r: Fraction) -> bool:
    """K(box) in the interior of the box of radius r around ``centre``?"""
    n = len(centre)
    with arb_precision(_PREC):
        f0 = [flint.arb(v) for v in system.exact_f(centre)]
        # Jacobian over the box, from a shorter centre (2^-16 r apart) with an enlarged radius
        bits = (r.denominator // r.numerator).bit_length() + 16
        short = [_dyadic(c, bits) for c in centre]
        rho = r + max(abs(a - b) for a, b in zip(centre, short))
        jac = system.jac_enclosure(short, rho)
        mid = flint.arb_mat(n, n, [flint.arb(a.mid()) for row in jac for a in row])
        try:
            inv = mid.inv()
        except ZeroDivisionError:
            return False
        Y = [[inv[i, j].mid() for j in range(n)] for i in range(n)]
        dx = _ball(-r, r)
        for i in range(n):
            k_i = flint.arb(_q(centre[i]))
            for j in range(n):
                k_i -= Y[i][j] * f0[j]
                a_ij = (1 if i == j else 0) - sum((Y[i][l] * jac[l][j] for l in range(n)
                                                   if Y[i][l] != 0), flint.arb(0))
                k_i += a_ij * dx
            if not (k_i.lower() > _q(centre[i] - r) and k_i.upper() < _q(centre[i] + r)):
                return False
    return True


_RADII = (Fraction(1, 2 ** 90), Fraction(1, 2 ** 80), Fraction(1, 2 ** 70))


def _certify(system, u0, radii=_RADII) -> EventCertificate | None:
    centre = _refine(system, u0)
    if centre is None:
        return None
    for r in radii:
        if _krawczyk(system, centre, r) and system.side_checks(centre, r):
            return EventCertificate(system.kind, system.variables,
                                    tuple((c - r, c + r) for c in centre), system.minors, r)
    return None


def certify_swap(seg: SegmentSystem, ki: int, kj: int, u0) -> EventCertificate | None:
    """Krawczyk certificate of a swap near u0 = (X_i, X_j, b, b3x, t) (floats), or None.

    Proven when returned: the box holds exactly one solution of the swap system, i.e. a t* in
    [t_lo, t_hi] at which two distinct real points of the cusp curve of p(t*) (sign(b) =
    sigma, disjoint pose boxes), each a critical point of rho1 on C (a DV point), have the
    same rho1; the system's Jacobian is invertible on the box (the solution is isolated: a
    transversal event of the square system)."""
    return _certify(_SwapSystem(seg, ki, kj), u0)


def certify_fold(seg: SegmentSystem, k: int, u0) -> EventCertificate | None:
    """Krawczyk certificate of a fold near u0 = (X, b, b3x, t) (floats), or None.

    Proven when returned: the box holds exactly one solution of {G_k, det F_X}: a t* in
    [t_lo, t_hi] and a real point of the cusp curve of p(t*) (sign(b) = sigma), a critical
    point of rho1 on C with F_X = d(E4, J, M_k, D_k)/dX singular (a degenerate critical
    point: where two DV points merge), the fold system being regular there (isolated)."""
    return _certify(_FoldSystem(seg, k), u0)
