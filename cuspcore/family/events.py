"""Krawczyk certificates of the events of a family: swaps and folds of DV points.

Events, as square systems (unknowns u):

* swap of DV points i, j (minors k_i, k_j): G_{k_i}(Z_i; t), G_{k_j}(Z_j; t) sharing b, b3x,
  and x_i^2 + y_i^2 - x_j^2 - y_j^2, in u = (X_i, X_j, b, b3x, t) (11 x 11);
* fold of a DV point (minor k): G_k(Z; t) and det F_X (F = (E4, J, M_k, D_k), F_X its 4x4
  Jacobian in X = (x, y, c, s)), in u = (X, b, b3x, t) (7 x 7).

``certify_swap`` / ``certify_fold`` run the Krawczyk test (as ``cuspcore.checks.proof`` does for
cusps) on a box of radius r around a refined centre: polynomial values at the centre are exact
(integers, through the homogenised polynomial) turned into arb balls; the Jacobian over the box
is the exact value at a nearby short centre widened by the rigorous majorant of
``cuspcore.arith.enclosure`` (radius enlarged to cover the box); the rest is arb at 512 bits.  If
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

import flint
import numpy as np

from ..arith.balls import PRECISION, arb_precision, ball, fmpq as _q
from ..arith.enclosure import det3, minors
from ..arith.exact import Bounds, to_str
from ..arith.floats import newton
from ..arith.krawczyk import inside, krawczyk
from .system import ExactLocal, SegmentSystem

__all__ = ["EventCertificate", "certify_swap", "certify_fold", "certify_fold_near",
           "fold_point", "fold_float_eval",
           "fold_det", "fold_gradient", "on_curve"]


# -- exact enclosures ------------------------------------------------------------------------

def _dyadic(v: float | Fraction, bits: int) -> Fraction:
    return Fraction(round(Fraction(v) * (1 << bits)), 1 << bits)


@dataclass(frozen=True)
class EventCertificate:
    """A Krawczyk certificate: ``box`` (exact, one interval per unknown of the event system,
    ``variables`` names them) holds exactly one solution of the event system, with the checks
    of the module docstring; ``t`` = (t_lo, t_hi) encloses t*; ``minors`` the k used (0-based).
    ``singular`` (a fold only): every check but the tangent's holds, the tangent of Gamma_k
    is not proven non-zero over the box (``certify_fold`` says what is proven then)."""
    kind: str
    variables: tuple[str, ...]
    box: tuple[Bounds, ...]
    minors: tuple[int, ...]
    radius: Fraction
    singular: bool = False

    @property
    def t(self) -> Bounds:
        return self.box[-1]

    def to_dict(self) -> dict:
        out = {"kind": self.kind, "minors": [k + 1 for k in self.minors],
               "radius": to_str(self.radius),
               "box": {v: [to_str(lo), to_str(hi)]
                       for v, (lo, hi) in zip(self.variables, self.box)}}
        return out | ({"singular": True} if self.singular else {})


# -- the event systems ------------------------------------------------------------------------

class SwapSystem:
    """u = (X_i, X_j, b, b3x, params...): G_{k_i}(X_i, b, b3x, params) (6), the first 4 of
    G_{k_j}(X_j, ...), and |P_i|^2 - |P_j|^2 (``params``: ("t",) on a segment, ("t", "u") in
    a plane, ``cuspcore.family.plane``)."""
    kind = "swap"

    def __init__(self, seg: SegmentSystem, ki: int, kj: int, params=("t",)):
        self.seg, self.minors = seg, (ki, kj)
        self.fi, self.fj = seg.floats(ki), seg.floats(kj)
        self.variables = ("x_i", "y_i", "c_i", "s_i", "x_j", "y_j", "c_j", "s_j", "b", "b3x",
                          *params)
        n = self.n = len(self.variables)
        self.ci, self.cj = [0, 1, 2, 3, *range(8, n)], [4, 5, 6, 7, *range(8, n)]

    def blocks(self, u):
        return [*u[0:4], *u[8:self.n]], [*u[4:8], *u[8:self.n]]

    def float_eval(self, u):
        zi, zj = self.blocks(u)
        vi, Ji = self.fi(zi)
        vj, Jj = self.fj(zj)
        swap = u[0] ** 2 + u[1] ** 2 - u[4] ** 2 - u[5] ** 2
        f = np.concatenate([vi[:4], vj[:4], vi[4:6], [swap]])
        A = np.zeros((11, self.n))
        A[np.ix_(range(4), self.ci)] = Ji[:4]
        A[np.ix_(range(4, 8), self.cj)] = Jj[:4]
        A[np.ix_(range(8, 10), self.ci)] = Ji[4:6]
        A[10, [0, 1, 4, 5]] = [2 * u[0], 2 * u[1], -2 * u[4], -2 * u[5]]
        return f, A

    def exact_f(self, centre):
        """Exact values (fmpq) of the system at a rational centre."""
        zi, zj = self.blocks(centre)
        Ei, Ej = self.seg.exact(self.minors[0]), self.seg.exact(self.minors[1])
        pi, pj = Ei.point(zi, Fraction(0)), Ej.point(zj, Fraction(0))
        f = [m.exact(pi) for m in Ei.G[:4]] + [m.exact(pj) for m in Ej.G[:4]]
        f += [m.exact(pi) for m in Ei.G[4:6]]
        f.append(_q(centre[0] ** 2 + centre[1] ** 2 - centre[4] ** 2 - centre[5] ** 2))
        return f

    def jac_enclosure(self, centre, rho, floats: bool = False):
        zi, zj = self.blocks(centre)
        Ei, Ej = self.seg.exact(self.minors[0]), self.seg.exact(self.minors[1])
        pi, pj = Ei.point(zi, rho, floats=floats), Ej.point(zj, rho, floats=floats)
        zero = flint.arb(0)
        A = [[zero] * self.n for _ in range(11)]
        for r in range(4):
            for a, col in enumerate(self.ci):
                A[r][col] = Ei.dG[r][a].enclose(pi)
            for a, col in enumerate(self.cj):
                A[4 + r][col] = Ej.dG[r][a].enclose(pj)
        for r in (4, 5):
            for a, col in enumerate(self.ci):
                A[4 + r][col] = Ei.dG[r][a].enclose(pi)
        X = [ball(c - rho, c + rho) for c in centre]
        A[10][0], A[10][1], A[10][4], A[10][5] = 2 * X[0], 2 * X[1], -2 * X[4], -2 * X[5]
        return A

    def side_checks(self, centre, rho, floats: bool = False) -> bool:
        zi, zj = self.blocks(centre)
        ok = _on_curve(self.seg.exact(self.minors[0]), zi, rho, self.seg.sigma, floats=floats) \
            and _on_curve(self.seg.exact(self.minors[1]), zj, rho, self.seg.sigma, floats=floats)
        # two distinct DV points: the pose boxes are disjoint
        return ok and any(abs(centre[a] - centre[a + 4]) > 2 * rho for a in range(4))


def fold_det(E: ExactLocal, pt) -> flint.fmpq:
    """det F_X at the centre of ``pt``, exactly (F = (E4, J, M_k, D_k), X the pose)."""
    return flint.fmpq_mat(4, 4, [E.dG[i][j].exact(pt) for i in range(4) for j in range(4)]).det()


def fold_gradient(E: ExactLocal, pt) -> list:
    """Enclosures over the box ``pt`` of the gradient of det F_X in every variable of ``E``
    (Jacobi's formula: sum of the cofactors of F_X times the second derivatives of F)."""
    FX = [[E.dG[i][j].enclose(pt) for j in range(4)] for i in range(4)]
    cof = [[(-1) ** (i + j) * det3([[FX[r][c] for c in range(4) if c != j]
                                    for r in range(4) if r != i]) for j in range(4)]
           for i in range(4)]
    d2 = E.d2F
    return [sum((cof[i][j] * d2[i][j][l].enclose(pt) for i in range(4) for j in range(4)),
                flint.arb(0)) for l in range(len(d2[0][0]))]


def fold_float_eval(fl, u):
    """The fold system in floats at u (the local system ``fl``, then det F_X): values and
    Jacobian, the last row by central differences of the float Jacobian (steering only)."""
    v, J = fl(u)
    row = np.empty(len(u))
    # a diverging Newton iterate overflows the determinants: inf/nan, which newton refuses
    with np.errstate(over="ignore", invalid="ignore"):
        for a in range(len(u)):
            h = 1e-7 * (1 + abs(u[a]))
            up, dn = np.array(u, float), np.array(u, float)
            up[a] += h
            dn[a] -= h
            row[a] = (np.linalg.det(fl(up)[1][:4, :4]) -
                      np.linalg.det(fl(dn)[1][:4, :4])) / (2 * h)
        return np.concatenate([v, [np.linalg.det(J[:4, :4])]]), np.vstack([J, row])


class FoldSystem:
    """u = (X, b, b3x, t): G_k (6) and det F_X."""
    kind = "fold"
    variables = ("x", "y", "c", "s", "b", "b3x", "t")

    def __init__(self, seg: SegmentSystem, k: int):
        self.seg, self.minors = seg, (k,)
        self.fl = seg.floats(k)

    def float_eval(self, u):
        return fold_float_eval(self.fl, u)

    def exact_f(self, centre):
        E = self.seg.exact(self.minors[0])
        pt = E.point(centre, Fraction(0))
        return [m.exact(pt) for m in E.G] + [fold_det(E, pt)]

    def jac_enclosure(self, centre, rho, floats: bool = False):
        E = self.seg.exact(self.minors[0])
        pt = E.point(centre, rho, floats=floats)
        A = [[E.dG[r][a].enclose(pt) for a in range(7)] for r in range(6)]
        return A + [fold_gradient(E, pt)]

    def side_checks(self, centre, rho, tangent: bool = True, floats: bool = False) -> bool:
        return _on_curve(self.seg.exact(self.minors[0]), list(centre), rho, self.seg.sigma,
                         tangent, floats)


def on_curve(E: ExactLocal, pt, b_bounds, sigma: int, tangent: bool = True) -> bool:
    """Over the box ``pt``: sign(b) = sigma (``b_bounds`` its bounds), the rows
    {dE_i : i != k} independent (the solution lies on the cusp curve C, which is Gamma_k =
    {E4 = J = M_k = 0} there: section 11, step 1) and (``tangent``) the tangent T of Gamma_k
    (the 3x3 minors of [dE4; dJ; dM_k]) non-zero, so that D_k = grad r . T = 0 makes the
    solution a critical point of rho1 on C: a DV point."""
    blo, bhi = b_bounds
    if not ((blo > 0) if sigma > 0 else (bhi < 0)):
        return False
    rows = [[m.enclose(pt) for m in E.rows[i]] for i in range(4) if i != E.k]
    if not any(not d.contains(0) for d in minors(rows)):
        return False
    if not tangent:
        return True
    tangent_rows = [[E.dG[i][j].enclose(pt) for j in range(4)] for i in range(3)]
    return any(not d.contains(0) for d in minors(tangent_rows))


def _on_curve(E: ExactLocal, z, rho, sigma, tangent: bool = True, floats: bool = False) -> bool:
    """``on_curve`` over the box of radius rho around z (its enclosures in floats: ``floats``)."""
    return on_curve(E, E.point(z, rho, floats=floats), (z[4] - rho, z[4] + rho), sigma,
                    tangent)


def _refined(system, u0, *, float_steps: int = 8, exact_steps: int = 4, bits: int = 120):
    """Newton in floats from u0, then Newton with exact residuals at dyadic centres (2^-bits)
    and the float Jacobian: (a rational centre within ~2^-(bits - 8) of the solution
    (steering), the exact values of the system there when known, else None), or None.  The
    last exact step's correction, below 2^-(bits - 8), is not applied: its residuals serve the
    Krawczyk test."""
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
        if np.max(np.abs(du)) < 2.0 ** -(bits - 8):
            return centre, f
        centre = [_dyadic(c - Fraction(float(d)), bits) for c, d in zip(centre, du)]
    return centre, None


def _krawczyk(system, centre, r: Fraction, f=None) -> tuple | None:
    """K(box) in the interior of the box of radius r around ``centre`` (``f``: the exact
    values of the system there, when known)?  Then (centre, radius, floats) of the box,
    containing it, over which the Jacobian was enclosed; else None.  The Jacobian is enclosed
    in floats first (over the float box holding this one: ~2^-52 of the centre wider, its
    values ~1e-14 apart from their rounding, far inside what the test needs, and no exact
    evaluation of its ~100 derivatives at the ~120-bit centre); when that does not pass,
    exactly from a shorter centre."""
    with arb_precision(PRECISION["events"]):
        f0 = [flint.arb(v) for v in (system.exact_f(centre) if f is None else f)]
        bits = (r.denominator // r.numerator).bit_length() + 16
        short = [_dyadic(c, bits) for c in centre]          # 2^-16 r from the centre
        for z, rho, floats in ((centre, r, True),
                               (short, r + max(abs(a - b) for a, b in zip(centre, short)),
                                False)):
            image = krawczyk(centre, f0, system.jac_enclosure(z, rho, floats),
                             [ball(-r, r)] * len(centre))
            if image is not None and inside(image[0], [c - r for c in centre],
                                            [c + r for c in centre]):
                return z, rho, floats
        return None


_RADII = (Fraction(1, 2 ** 90), Fraction(1, 2 ** 80), Fraction(1, 2 ** 70))


def certify_system(system, u0, radii=_RADII) -> EventCertificate | None:
    """The certificate of an event system (``SwapSystem``, ``FoldSystem`` or one built like
    them) near the floats u0: a refined centre, then Krawczyk and the side checks on boxes of
    the radii in turn; None when none passes."""
    refined = _refined(system, u0)
    if refined is None:
        return None
    centre, values = refined
    if values is None:
        values = system.exact_f(centre)
    for r in radii:
        wider = _krawczyk(system, centre, r, values)
        if wider is None:
            continue
        box = tuple((c - r, c + r) for c in centre)
        # the checks over the Jacobian's box (it holds this one): its enclosures serve again;
        # after floats, exactly over this box when they do not pass
        z, rho, floats = wider
        over = [(z, rho, True), (centre, r, False)] if floats else [(z, rho, False)]
        if any(system.side_checks(z, rho, floats=fl) for z, rho, fl in over):
            return EventCertificate(system.kind, system.variables, box, system.minors, r)
        if system.kind == "fold" and any(system.side_checks(z, rho, tangent=False, floats=fl)
                                         for z, rho, fl in over):
            # the tangent only is not proven non-zero (the larger boxes next prove no more)
            return EventCertificate(system.kind, system.variables, box, system.minors, r,
                                    singular=True)
    return None


def certify_swap(seg: SegmentSystem, ki: int, kj: int, u0) -> EventCertificate | None:
    """Krawczyk certificate of a swap near u0 = (X_i, X_j, b, b3x, t) (floats), or None.

    Proven when returned: the box holds exactly one solution of the swap system, i.e. a t* in
    [t_lo, t_hi] at which two distinct real points of the cusp curve of p(t*) (sign(b) =
    sigma, disjoint pose boxes), each a critical point of rho1 on C (a DV point), have the
    same rho1; the system's Jacobian is invertible on the box (the solution is isolated: a
    transversal event of the square system)."""
    return certify_system(SwapSystem(seg, ki, kj), u0)


def fold_point(seg: SegmentSystem, k: int, u0) -> np.ndarray | None:
    """Newton in floats on the fold system of minor ``k`` from u0 = (X, b, b3x, t): the fold
    point (7 floats), or None when Newton fails (steering only)."""
    out = newton(FoldSystem(seg, k).float_eval, u0, iters=12, tol=1e-14)
    return None if out is None else out[0]


def certify_fold(seg: SegmentSystem, k: int, u0) -> EventCertificate | None:
    """Krawczyk certificate of a fold near u0 = (X, b, b3x, t) (floats), or None.

    Proven when returned: the box holds exactly one solution of {G_k, det F_X}: a t* in
    [t_lo, t_hi] and a real point of the cusp curve of p(t*) (sign(b) = sigma), a critical
    point of rho1 on C with F_X = d(E4, J, M_k, D_k)/dX singular (a degenerate critical
    point: where two DV points merge), the fold system being regular there (isolated).  With
    ``singular`` the tangent of Gamma_k is not proven non-zero: the solution is a point of C
    where D_k = grad r . T = 0 and F_X is singular, a degenerate critical point of rho1 on C
    or a point where [dE4; dJ; dM_k] has rank 2 (a singular point of C: near one, as C
    resolves into two branches, a pair of DV points, one on each, is born or dies as at a
    fold; found on the 14-cusp plane, docs/design.md section 9)."""
    return certify_system(FoldSystem(seg, k), u0)


def certify_fold_near(seg: SegmentSystem, u0, minors=(0, 1, 2, 3),
                      accept=lambda cert: True) -> EventCertificate | None:
    """The first certificate of a fold near the floats u0 that ``accept`` takes, in each of
    ``minors`` in turn (Newton on that minor's fold system from u0, then ``certify_fold``), or
    None.  Proven when returned: as ``certify_fold`` says."""
    for k in minors:
        u = fold_point(seg, k, u0)
        cert = None if u is None else certify_fold(seg, k, u)
        if cert is not None and accept(cert):
            return cert
    return None
