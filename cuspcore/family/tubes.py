"""Certified tubes of DV points along a segment of designs, and the order they prove.

A DV point of minor k is a critical point of E1 = rho1^2 on the curve {E4 = J = M_k = 0}:
with Lagrange multipliers l = (l1, l2, l3) it is a solution of the square system

    L_k = (E4, J, M_k, dE1 - l1 dE4 - l2 dJ - l3 dM_k, BX, B)   (9 equations)

in w = (x, y, c, s, b, b3x, l1, l2, l3) at fixed t (d the gradient in the pose).  L_k is used
instead of the local system G_k of ``cuspcore.family.system`` because its polynomials have a
tenth of the terms of D_k and bound tightly (G_k's majorants overestimate by ~1e15 and no
piece wider than 1e-15 certified, docs/design.md section 9).  Where the Jacobian of L_k is
regular, dE4, dJ and dM_k are independent (the columns of l), so the curve is smooth and w is
a critical point of rho1 on it, a DV point of p(t) when the rows {dE_i : i != k} are independent
too (checked over the piece).

**A piece** [t_lo, t_hi] of a tube: with t = t_c + tau, the set

    S(tau) = c(tau) + U,  U = [-r, r]   (c a polynomial curve m + tau v + ..., r: exact)

holds exactly one solution w(t) of L_k for every t of the piece.  c is steering (floats: the
tangent v at the centre, and terms up to tau^CURVE_DEGREE fitted to float solutions at
CURVE_NODES); the proof does not depend on it.  Proof: a parametric Krawczyk test, for each
tau at once, of H(u; tau) = L_k(c(tau) + u; t_c + tau) on U, with the preconditioner
Y(tau) = Y0 - tau W (Y0 ~ H_u(0; 0)^-1, W ~ Y0 H_u' Y0, so that I - Y(tau) H_u is O(tau^2)):
H(0; tau) (L_k composed with the curve: the residual of c) and the Jacobian along the line
m + tau v are exact polynomials in tau, enclosed over the piece as polynomials in a ball; the
variation of the Jacobian from the line to c(tau) + U, times r, is bounded row by row by
Q_i(K + d) - Q_i(K), Q_i = sum_j r_j |P_ij| (|P| the polynomial with absolute coefficients,
K >= |m + tau v| and d >= |c(tau) - m - tau v| + r componentwise), or rather by its mean-value
bound sum_l (d_l / (K + d)_l) sum_a a_l |c_a| (K + d)^a, evaluated in floats with every
rounding bounded (``cuspcore.arith.enclosure.FloatTerms``; exactly where the floats' range
does not allow it), taken on the system Taylor-shifted to a nearby origin (``Shifted``), where
the absolute polynomials do not lose the cancellations of the unshifted ones.  If the image K
lies in the interior of U, every S(tau) holds one solution and the Jacobian is regular on it
(Krawczyk 1969, Moore 1977), and every solution of S(tau) lies in c(tau) + K.  With the
curve, K is the size of the fit's residual (~1e-12 on pieces of 1/4, against ~1e-4 with the
line alone).  The piece also checks, over every S(tau): sign(b) = sigma and one 3 x 3 minor
of the rows {dE_i : i != k} non-zero; and it encloses dw/dt = c'(tau) + u' (|u'|_r <=
|Y q|_r / (1 - |G|_r), q = d H / d tau, by the same bounds), from which d rho1^2 / dt is
enclosed.

**A tube** is a chain of pieces: consecutive pieces share their end t, and the end of one
(its image at that t) lies in the set of the other, so by uniqueness both hold the same
solution there: one continuous DV point w(t) over the chain.  A piece that does not certify is
halved; below ``FLOOR`` the rest of that side is a gap (reported, never bridged).  Near a fold
a tube cannot reach the fold (the system is singular there).  Shorter pieces inside the range
(``refine``) hold the same solution when their image at one t lies in the chain's set there:
two regular solution branches that meet at one t agree on their whole common interval.

**The order** of two tubes over a t-interval (``order_between``): their rho1^2 enclosures
separate (bisected until they do; the difference of the two centres' rho1^2 is one exact
polynomial in t, enclosed by its Taylor expansion, so two DV points close all along separate
on long intervals), or, next to a swap of the two identified as the tubes' own
points (``holds_swap``), d(rho_i^2 - rho_j^2)/dt excludes 0 (monotone, zero at the swap).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from functools import cached_property

import flint
import numpy as np

from ..arith.balls import arb_precision, ball, bounds, fmpq as _q
from ..arith.floats import FloatPolynomials, newton
from ..arith.enclosure import FloatBox, FloatTerms, det3, float_up
from ..arith.krawczyk import preconditioner
from .system import SEG_VARIABLES, SegmentSystem, gradient
from .tracking import time_left

__all__ = ["LagrangeSystem", "Shifted", "TubePiece", "Tube", "certify_piece", "tube", "refine",
           "refine_ends", "order_between", "holds_swap", "lift_box", "TUBE_VARIABLES"]

TUBE_VARIABLES = (*SEG_VARIABLES, "l1", "l2", "l3")
UNKNOWNS = (0, 1, 2, 3, 4, 5, 7, 8, 9)      # w: every variable but t (index 6)
PRECISION = 256
INFLATIONS = 3                                # widenings of r tried after a failed image
FLOOR = Fraction(1, 2 ** 16)                  # the shortest piece tried
H0 = Fraction(1, 4)                           # the first piece's length
SHIFT_REACH = Fraction(1, 2)                  # a shift serves pieces centred this near (in t)
CURVE_DEGREE = 6                              # the centre of a piece: a polynomial in tau
MARGINS = {CURVE_DEGREE: 16, 1: 2}            # r = MARGIN * |Y H(0; tau)| (plus a floor): with
                                              # the curve, room for a neighbour's image (joins)
CURVE_GAIN = 1e-3                             # a fit kept: its residual / the line's, at most
CURVE_NODES = tuple(np.cos(np.pi * (2 * np.arange(8) + 1) / 16))   # fitted there (half-lengths)
_TAU = flint.fmpq_mpoly_ctx.get(("tau",), "lex")


def _absolute(p):
    """p with its coefficients replaced by their absolute values."""
    return p.context().from_dict(dict(zip(p.monoms(), map(abs, p.coeffs()))))


def _absolute_derivatives(polys):
    """The absolute polynomials of the derivatives of ``polys`` in w and in t: the derivatives
    of their absolute polynomials (the same coefficients, as the exponents are >= 0), which
    flint computes without a Python loop over the terms."""
    absolute = [_absolute(p) for p in polys]
    return ([[a.derivative(TUBE_VARIABLES[j]) for j in UNKNOWNS] for a in absolute],
            [a.derivative("t") for a in absolute])


class LagrangeSystem:
    """L_k of the module docstring in Q[x, y, c, s, b, b3x, t, l1, l2, l3]: ``polys`` (9),
    ``jac`` (9 x 9: derivatives in w), the absolute polynomials of those and of d/dt,
    the 4 minors of the rows {dE_i : i != k}, and a float evaluator (steering)."""

    def __init__(self, seg: SegmentSystem, k: int):
        self.k, self.sigma = k, seg.sigma
        ctx = flint.fmpq_mpoly_ctx.get(TUBE_VARIABLES, "degrevlex")

        def lift(p):
            return ctx.from_dict({(*m, 0, 0, 0): c for m, c in p.to_dict().items()})
        l1, l2, l3 = ctx.gens()[7:]
        g = lambda p: [lift(q) for q in gradient(p)]  # noqa: E731
        g4, gJ, gM, g1 = g(seg.E[3]), g(seg.J), g(seg.M[k]), g(seg.E[0])
        polys = [lift(seg.E[3]), lift(seg.J), lift(seg.M[k])]
        polys += [g1[i] - l1 * g4[i] - l2 * gJ[i] - l3 * gM[i] for i in range(4)]
        polys += [lift(seg.BX), lift(seg.B)]
        rows = [g(seg.E[i]) for i in range(4) if i != k]
        minors = [(-1) ** j * det3([[r[i] for i in range(4) if i != j] for r in rows])
                  for j in range(4)]
        # the Lagrange rows whose multiplier columns certify_piece reuses (rows 0..2)
        self._finish(polys, minors, reused=(0, 1, 2, 3))
        if not all(self.jac[3 + i][6 + c] == -self.jac[c][i] for i in range(4)
                   for c in range(3)):
            raise RuntimeError("the Lagrange system's multiplier columns are not -dE4, -dJ, "
                               "-dM_k (please report this design)")

    def _finish(self, polys: list, minors: list, reused: tuple) -> None:
        """What a system derives from its 9 polynomials and 4 minors: the Jacobian in w, the
        spreads, the float evaluators; ``reused``: the Lagrange rows (3 + i) whose multiplier
        columns are -(rows 0..2)'s derivatives in X_i."""
        self.polys, self.minors, self.reused = polys, minors, reused
        self.jac = [[p.derivative(TUBE_VARIABLES[j]) for j in UNKNOWNS] for p in polys]
        self.spreads = _Spreads(polys, minors)
        self.floats = FloatPolynomials(polys)
        self.minor_floats = FloatPolynomials(minors)

    @cached_property
    def abs_jac(self) -> list:
        """The absolute polynomials of the Jacobian in w (for ``lift_box``)."""
        return _absolute_derivatives(self.polys)[0]

    @cached_property
    def abs_lagrange(self) -> list:
        """The absolute polynomials of the four Lagrange rows (for ``holds_swap``)."""
        return [_absolute(p) for p in self.polys[3:7]]

    def float_eval(self, w, t: float):
        """Values and Jacobian in w at (w, t), floats (steering)."""
        f, J = self.floats(_full(w, t))
        return f, J[:, list(UNKNOWNS)]

    def lagrange(self, w: list) -> list:
        """Balls of w in L_k's own coordinates: w itself (a ``ChartSystem`` converts)."""
        return w

    def multipliers(self, z, t: float) -> np.ndarray:
        """w = (Z, l) from a point Z = (x, y, c, s, b, b3x) at t, the multipliers l by least
        squares (floats, steering)."""
        z = np.asarray(z, dtype=float)
        # at l = 0 the Lagrange rows (3..6) are dE1, and their l-columns -dE4, -dJ, -dM_k
        f0, J = self.floats(_full([*z, 0.0, 0.0, 0.0], t))
        lam, *_ = np.linalg.lstsq(-J[3:7, 7:10], f0[3:7], rcond=None)
        return np.array([*z, *lam])

    def lift_point(self, z, t: float):
        """w from a DV point Z at t: ``multipliers``, then Newton on L_k (floats), or None."""
        out = newton(lambda w: self.float_eval(w, t), self.multipliers(z, t), iters=10,
                     tol=1e-13)
        return None if out is None else out[0]


class Shifted:
    """The absolute polynomials of the Jacobian (in w and t) and of the minors of ``ls`` in the
    coordinates u = (w, t) - origin (a Taylor shift, exact): near the origin they bound
    tightly, as the cancellations between the terms of the unshifted polynomials (a leg
    vector is a small difference of large coordinates) are gone."""

    def __init__(self, ls: LagrangeSystem, origin):
        self.origin = tuple(Fraction(x) for x in origin)
        gens = ls.polys[0].context().gens()
        subs = [g + _q(c) for g, c in zip(gens, self.origin)]
        self.spreads = _Spreads([p.compose(*subs) for p in ls.polys],
                                [m.compose(*subs) for m in ls.minors])


class _Spreads:
    """The absolute polynomials of a system's Jacobian in w (row by row), of its derivatives
    in t and of its minors, for ``_spread`` and ``_row_spread``: as float terms with every
    rounding bounded (``FloatTerms.variation``); the exact absolute polynomials are built only
    where a float bound is out of the floats' range."""

    def __init__(self, polys, minors):
        self._polys, self._minors = polys, minors
        terms = [FloatTerms.of_poly(p, absolute=True) for p in polys]
        minor_terms = [FloatTerms.of_poly(m, absolute=True) for m in minors]
        self.rows = self.dt = self.minors = None
        if all(t is not None for t in terms + minor_terms):
            self.rows = [FloatTerms.side_by_side([t.derivative(j) for j in UNKNOWNS])
                         for t in terms]
            self.dt = [t.derivative(TUBE_VARIABLES.index("t")) for t in terms]
            self.minors = minor_terms

    @cached_property
    def exact(self) -> tuple:
        """(the absolute Jacobian rows, d/dt, minors) as exact polynomials."""
        abs_jac, abs_dt = _absolute_derivatives(self._polys)
        return abs_jac, abs_dt, [_absolute(m) for m in self._minors]


def _start(ls: LagrangeSystem, point, t: Fraction):
    """The float w of the tracked ``point`` at t (steering), or None."""
    return ls.lift_point(point.state_at(float(t)), float(t))


def _shift(ls: LagrangeSystem, w0, t: Fraction) -> "Shifted":
    """``ls`` shifted to the float point w0 at t (taken exactly)."""
    return Shifted(ls, _full([Fraction(float(x)) for x in w0], t))


def _full(w, t):
    w = list(w)
    return [*w[:6], t, *w[6:]]


@dataclass(frozen=True)
class TubePiece:
    """One certified piece (module docstring): for every t in [t_lo, t_hi], exactly one
    solution w(t) of L_k lies in c(tau) + U, U = [-r, r], tau = t - t_c, and it lies in
    c(tau) + [image_lo, image_hi]; dw/dt lies in c'(tau) + [-dw, dw].  ``centre`` holds, per
    unknown, the coefficients of c in tau (exact: c_0 + c_1 tau + ... )."""
    k: int
    t_lo: Fraction
    t_hi: Fraction
    centre: tuple
    radii: tuple
    image: tuple           # (lo, hi) per unknown, exact
    dw: tuple              # radius of u' per unknown, exact

    @property
    def t_c(self) -> Fraction:
        return (self.t_lo + self.t_hi) / 2

    @property
    def degree(self) -> int:
        return len(self.centre[0]) - 1

    def _tau(self, lo: Fraction, hi: Fraction) -> flint.arb:
        return ball(lo - self.t_c, hi - self.t_c)

    def state(self, lo: Fraction, hi: Fraction, first: int | None = None) -> list:
        """Balls holding w(t) (its ``first`` coordinates) for every t in [lo, hi] (inside the
        piece)."""
        tau = self._tau(lo, hi)
        return [_horner(c, tau) + ball(a, b) for c, (a, b) in zip(self.centre[:first],
                                                                  self.image)]

    def rho2(self, lo: Fraction, hi: Fraction) -> flint.arb:
        """A ball holding rho1^2 = x^2 + y^2 of w(t) for every t in [lo, hi]."""
        x, y = self.state(lo, hi, 2)
        return x * x + y * y

    def rate(self, lo: Fraction, hi: Fraction, first: int | None = None) -> list:
        """Balls holding dw/dt (its ``first`` coordinates) for every t in [lo, hi]."""
        tau = self._tau(lo, hi)
        return [_horner(_derivative(c), tau) + ball(-d, d)
                for c, d in zip(self.centre[:first], self.dw)]

    def rho2_rate(self, lo: Fraction, hi: Fraction) -> flint.arb:
        """A ball holding d rho1^2 / dt over [lo, hi]."""
        (x, y), (dx, dy) = self.state(lo, hi, 2), self.rate(lo, hi, 2)
        return 2 * (x * dx + y * dy)

    def rho2_poly(self, lo: Fraction, hi: Fraction) -> tuple:
        """(P, E): rho1^2 of w(t) lies in P(t) + E for every t in [lo, hi], P = |c_xy(t -
        t_c)|^2 an exact polynomial in t (``flint.fmpq_poly``), E a ball (the image's part)."""
        tau = self._tau(lo, hi)
        err = flint.arb(0)
        for c, (a, b) in zip(self.centre[:2], self.image[:2]):
            e = ball(a, b)
            err += 2 * _horner(c, tau) * e + e * e
        return self._rho2_centre, err

    @cached_property
    def _rho2_centre(self) -> flint.fmpq_poly:
        shift = flint.fmpq_poly([-_q(self.t_c), 1])
        x, y = (flint.fmpq_poly([_q(a) for a in c])(shift) for c in self.centre[:2])
        return x * x + y * y


def _horner(coeffs, tau) -> flint.arb:
    out = flint.arb(0)
    for c in reversed(coeffs):
        out = out * tau + _q(c)
    return out


def _derivative(coeffs) -> tuple:
    return tuple(k * c for k, c in enumerate(coeffs) if k) or (Fraction(0),)


def _on(p: flint.fmpq_poly, lo: Fraction, hi: Fraction) -> flint.arb:
    """A ball holding p(t) for every t in [lo, hi]: p Taylor-expanded (exactly) at the middle,
    sum |p_k| rho^k around p(mid)."""
    mid, rho = (lo + hi) / 2, _q((hi - lo) / 2)
    shifted = p(flint.fmpq_poly([_q(mid), 1]))
    coeffs = shifted.coeffs() or [flint.fmpq(0)]
    spread = sum((abs(c) * rho ** k for k, c in enumerate(coeffs) if k), flint.fmpq(0))
    return flint.arb(coeffs[0]) + flint.arb(0, flint.arb(spread).upper())


def _compose(polys, curve):
    """``polys`` composed with the curve sum_k curve[k] tau^k (exact, one vector per power)."""
    tau = _TAU.gens()[0]
    subs = [sum((_q(c[i]) * tau ** k for k, c in enumerate(curve) if c[i]), 0 * tau)
            for i in range(len(curve[0]))]
    return [p.compose(*subs, ctx=_TAU) for p in polys]


def _coefficients(p, n: int) -> list:
    d = p.to_dict()
    return [d.get((i,), flint.fmpq(0)) for i in range(n)]


def _series(terms, tau):
    """sum_k terms[k] tau^k (matrices or vectors of balls) with the ball tau."""
    out, power = terms[0], tau
    for term in terms[1:]:
        out = out + term * power
        power = power * tau
    return out


def _tangent(ls: LagrangeSystem, w, t: float):
    """dw/dt of the solution through w at t (floats, steering), or None where singular."""
    J = ls.floats(_full(w, t))[1]
    try:
        return -np.linalg.solve(J[:, list(UNKNOWNS)], J[:, 6])
    except np.linalg.LinAlgError:
        return None


def _curve(ls: LagrangeSystem, w, vel, t_c: float, h2: float) -> list:
    """Float coefficients (a vector per power of tau, 2..CURVE_DEGREE) of a polynomial through
    the solutions at CURVE_NODES * h2 beyond the line w + tau vel (steering: the centre of a
    piece need not be a solution), or [] where Newton fails at a node or the fit is noise."""
    rows, resid = [], []
    for side in (1, -1):
        # outwards from the centre, each node from the last (not a jump to a close neighbour)
        prev_s, prev_w, prev_v = 0.0, w, vel
        for s in sorted((abs(x) for x in CURVE_NODES if x * side > 0)):
            u0 = prev_w + (s - prev_s) * side * h2 * prev_v
            out = newton(lambda u: ls.float_eval(u, t_c + side * s * h2), u0, iters=6,
                         tol=1e-14)
            if out is None:
                return []
            prev_v = _tangent(ls, out[0], t_c + side * s * h2)
            if prev_v is None:
                return []
            prev_s, prev_w = s, out[0]
            rows.append([(side * s) ** k for k in range(2, CURVE_DEGREE + 1)])
            resid.append(out[0] - w - side * s * h2 * vel)
    A, R = np.array(rows), np.array(resid)
    b, *_ = np.linalg.lstsq(A, R, rcond=None)
    # nodes that Newton solved poorly (a nearly singular system) show in the fit's residual:
    # a curve that does not explain the departure from the line is noise (its piece would be
    # wider than the line's)
    if np.max(np.abs(A @ b - R)) > CURVE_GAIN * np.max(np.abs(R)):
        return []
    return [b[n] / h2 ** (n + 2) for n in range(len(b))]


def certify_piece(ls: LagrangeSystem, w0, t_lo: Fraction, t_hi: Fraction,
                  shifted: Shifted | None = None, *, degree: int | None = None,
                  least=None) -> TubePiece | None:
    """A certified piece over [t_lo, t_hi] of the DV point near w0 (floats, at the piece's
    centre), or None when the test fails (the module docstring says what is proven).  With
    ``shifted`` (the same system Taylor-shifted to a nearby origin) the bounds are taken in
    its coordinates: the same proof, tighter.  The centre is the fitted curve, or the line
    where the curve's piece fails (nodes solved poorly); ``degree`` 1 or CURVE_DEGREE forces
    one.  ``least``: radii the box must have at least (room for a neighbour's image)."""
    return next((p for d in ((degree,) if degree else (CURVE_DEGREE, 1))
                 if (p := _certify_piece(ls, w0, t_lo, t_hi, shifted, d, least)) is not None),
                None)


def _certify_piece(ls: LagrangeSystem, w0, t_lo: Fraction, t_hi: Fraction,
                   shifted: Shifted | None, degree: int, least=None) -> TubePiece | None:
    t_c = (t_lo + t_hi) / 2
    h2 = (t_hi - t_lo) / 2
    out = newton(lambda w: ls.float_eval(w, float(t_c)), w0, iters=6, tol=1e-14)
    if out is None:
        return None
    w = out[0]
    vel = _tangent(ls, w, float(t_c))
    if vel is None:
        return None
    # floats are dyadic rationals: exact, and relative (the multipliers are ~1e-21)
    m = [Fraction(float(x)) for x in w]
    v = [Fraction(float(x)) for x in vel]
    fit = _curve(ls, w, vel, float(t_c), float(h2)) if degree > 1 else []
    higher = [[Fraction(float(x)) for x in a] for a in fit]
    if degree > 1 and not higher:
        return None
    curve = [m, v, *higher]                        # c(tau), a vector per power of tau
    full_curve = [_full(m, t_c), _full(v, Fraction(1)), *(_full(a, Fraction(0)) for a in higher)]
    m_full, v_full = full_curve[:2]
    n = len(UNKNOWNS)
    # the restrictions are the same polynomials of tau in any coordinates: taken from the
    # unshifted system (fewer terms); only the bounds use the shifted one.  H along the curve
    # (its values are the residual of c), the Jacobian along the line m + tau v (its variation
    # from there to c(tau) + U is bounded with the rest)
    H = _compose(ls.polys, full_curve)
    line = full_curve[:2]
    Hu = [_compose(row, line) for row in ls.jac[:3]]
    for i in range(3, 7):        # the multipliers' columns are -dE4, -dJ, -dM_k: reused
        if i - 3 in ls.reused:
            row = _compose([*ls.jac[i][:6]], line)
            Hu.append(row + [-Hu[c][i - 3] for c in range(3)])
        else:
            Hu.append(_compose(ls.jac[i], line))
    Hu += [_compose(row, line) for row in ls.jac[7:]]
    j_minor = int(np.argmax(np.abs(ls.minor_floats.values(_full(w, float(t_c))))))
    (minor,) = _compose([ls.minors[j_minor]], full_curve)
    src = shifted or ls
    if shifted is not None:
        m_full = [a - o for a, o in zip(m_full, shifted.origin)]
    deg_u = 1 + max(1, *(q.total_degree() for row in Hu for q in row))
    deg_h = 1 + max(1, *(p.total_degree() for p in H))
    with arb_precision(PRECISION):
        tau = ball(-h2, h2)
        cu = [[_coefficients(Hu[i][j], deg_u) for j in range(n)] for i in range(n)]
        ch = [_coefficients(H[i], deg_h) for i in range(n)]
        A_k = [flint.arb_mat([[cu[i][j][k] for j in range(n)] for i in range(n)])
               for k in range(deg_u)]
        h_k = [flint.arb_mat([[ch[i][k]] for i in range(n)]) for k in range(deg_h)]
        Y0 = preconditioner(A_k[0])
        if Y0 is None:
            return None
        W = _mid(Y0 * A_k[1] * Y0)
        # Y(tau) X(tau) = sum_k tau^k (Y0 X_k - W X_{k-1}), coefficient by coefficient
        YA, Yh, Yq = (_times_y(Y0, W, x) for x in
                      (A_k, h_k, [(k + 1) * h_k[k + 1] for k in range(deg_h - 1)]))
        eye = flint.arb_mat(n, n, [int(i == j) for i in range(n) for j in range(n)])
        G = eye - _series(YA, tau)
        Yh_b = _series(Yh, tau)
        Yq_b = _series(Yq, tau)
        margin = MARGINS[degree]
        r = []
        for i in range(n):
            floor = max(abs(m[i]), Fraction(1, 2 ** 200)) / 2 ** 50
            r.append(max(_to_fraction_up(_abs_upper(Yh_b[i, 0]) * margin), floor,
                         least[i] if least else 0))
        Y = Y0 - W * tau
        h2k = [h2 ** k for k in range(len(curve))]
        K = [abs(a) + abs(b) * h2 for a, b in zip(m_full, v_full)]        # >= |m + tau v|
        delta = _full([sum(abs(c[i]) * h2k[k] for k, c in enumerate(curve) if k > 1)
                       for i in range(n)], Fraction(0))                   # >= |c - m - tau v|
        K_c = [a + d for a, d in zip(K, delta)]                          # >= |c(tau)|
        for attempt in range(INFLATIONS):
            # the variation of the Jacobian from the line to c(tau) + U, times r, uniformly in
            # tau, row by row: sum_j r_j |dH_u,ij| <= Q_i(K + d) - Q_i(K), Q_i = sum_j r_j |P_ij|
            spread = _spread_box(K, [d + y for d, y in zip(delta, _full(r, Fraction(0)))])
            Rr = _row_spread(src.spreads, r, spread)
            U = flint.arb_mat([[ball(-x, x)] for x in r])
            image = -Yh_b + G * U + Y * Rr
            if all(_abs_upper(image[i, 0]) < _q(r[i]) for i in range(n)):
                break
            # a coordinate that barely moves (a multiplier ~0) takes the others' coupling
            # through I - Y H_u: widen every radius to MARGIN times its image, and retry
            r = [max(x, _to_fraction_up(_abs_upper(image[i, 0]) * margin))
                 for i, x in enumerate(r)]
        else:
            return None
        # u' = -Y q + (I - Y H_u) u', q = dH/dtau: |u'|_r <= |Y q|_r / (1 - |G|_r), with
        # |G| r <= |I - Y H_u(0; tau)| r + |Y| (Q(K + r) - Q(K)); q's variation over U around
        # c(tau), with |c'(tau)| as the weights
        spread_c = _spread_box(K_c, _full(r, Fraction(0)))
        rate = [sum(k * abs(c[i]) * h2k[k - 1] for k, c in enumerate(curve) if k)
                for i in range(n)]
        Rt = flint.arb_mat([[_spread(src.spreads, "dt", i, spread_c)] for i in range(n)])
        Yq_b = Yq_b + Y * (_row_spread(src.spreads, rate, spread_c) + Rt)
        Gr = _abs_matrix(G) * flint.arb_mat([[_q(x)] for x in r]) + \
            _abs_matrix(Y) * flint.arb_mat([[_abs_upper(Rr[i, 0])] for i in range(n)])
        g_r = max(_abs_upper(Gr[i, 0]) / _q(r[i]) for i in range(n))
        q_r = max(_abs_upper(Yq_b[i, 0]) / _q(r[i]) for i in range(n))
        if not g_r < 1:
            return None
        scale = q_r / (1 - g_r)
        # then componentwise, one step of |u'| <= |Y q| + |G| |u'| from |u'| <= scale r:
        # the coordinate whose |Y q| / r sets the scale does not widen the others
        dw = tuple(_to_fraction_up(min(scale * _q(x), _abs_upper(Yq_b[i, 0]) +
                                       scale * _abs_upper(Gr[i, 0])))
                   for i, x in enumerate(r))
        img = tuple(bounds(image[i, 0]) for i in range(n))
        coeffs = tuple(tuple(c[i] for c in curve) for i in range(n))
        # the side checks over every S(tau): sign(b) = sigma, rows {dE_i : i != k} independent
        b = _horner(coeffs[4], tau) + ball(-r[4], r[4])
        if not (b > 0 if ls.sigma > 0 else b < 0):
            return None
        value = _horner(_coefficients(minor, max(minor.total_degree(), 0) + 1), tau)
        value = value + _spread(src.spreads, "minors", j_minor, spread_c)
        if value.contains(0):
            return None
    return TubePiece(ls.k, t_lo, t_hi, coeffs, tuple(r), img, dw)


def _times_y(Y0, W, terms: list) -> list:
    """The coefficients of Y(tau) X(tau), Y = Y0 - tau W, X = sum_k terms[k] tau^k."""
    out = [Y0 * terms[0]]
    out += [Y0 * terms[k] - W * terms[k - 1] for k in range(1, len(terms))]
    out.append(-(W * terms[-1]))
    return out


def _mid(M: flint.arb_mat) -> flint.arb_mat:
    return flint.arb_mat(M.nrows(), M.ncols(), [x.mid() for x in M.entries()])


def _abs_upper(a: flint.arb) -> flint.arb:
    return abs(a.mid()) + a.rad()


def _to_fraction_up(a: flint.arb) -> Fraction:
    return bounds(flint.arb(a))[1]


def _abs_matrix(M: flint.arb_mat) -> flint.arb_mat:
    return flint.arb_mat(M.nrows(), M.ncols(), [_abs_upper(x) for x in M.entries()])


def _row_spread(spreads: _Spreads, weights, box: "_SpreadBox") -> flint.arb_mat:
    """The column of balls 0 +- (Q_i(Kr) - Q_i(K0)) or more, Q_i = sum_j weights_j |P_ij|
    (|P_ij| the absolute Jacobian of ``spreads``): for |z| <= K0, |u| <= Kr - K0, it holds
    sum_j weights_j (P_ij(z + u) - P_ij(z)) in absolute value.  In floats (``FloatTerms``:
    sum_ij w_j sum_l (d_l / Kr_l) d|P_ij|/dz_l (Kr) >= Q_i(Kr) - Q_i(K0), d = Kr - K0, one
    pass per row), else exactly, one evaluation per row."""
    if spreads.rows is not None and box.floats is not None:
        w = [float_up(Fraction(x)) for x in weights]
        out = [terms.variation(box.floats, w) for terms in spreads.rows]
        if all(v is not None for v in out):
            return flint.arb_mat([[flint.arb(0, v)] for v in out])
    out = []
    for row in spreads.exact[0]:
        q = sum((p * _q(w) for p, w in zip(row, weights) if w and not p.is_zero()),
                row[0] * 0)
        out.append([_exact_spread(q, box.K0, box.Kr)])
    return flint.arb_mat(out)


@dataclass(frozen=True)
class _SpreadBox:
    """K0 <= Kr (exact, componentwise) of ``_spread`` and ``_row_spread``, and the float box
    (centre K0, radii Kr - K0) their float bounds use (None out of the floats' range)."""
    K0: list
    Kr: list

    @cached_property
    def floats(self) -> FloatBox | None:
        lo = [Fraction(int(k.p), int(k.q)) for k in self.K0]
        hi = [Fraction(int(k.p), int(k.q)) for k in self.Kr]
        if max(hi) >= 2 ** 900:
            return None
        return FloatBox.around(lo, [b - a for a, b in zip(lo, hi)], SPREAD_DEGREE)


SPREAD_DEGREE = 32      # the powers a float box of a spread tabulates (more: the exact route)


def _spread_box(K, d, bits: int = 40) -> _SpreadBox:
    """K0 >= K and Kr - K0 >= d (exact, componentwise) for ``_spread``, short dyadics (the
    exact evaluations of the absolute polynomials cost with the length of their arguments).
    Sound: |P|(x + d) - |P|(x) is nondecreasing in x and in d."""
    K0 = [_round_up(Fraction(x), bits) for x in K]
    return _SpreadBox([_q(x) for x in K0],
                      [_q(x + _round_up(Fraction(y), 8)) for x, y in zip(K0, d)])


def _round_up(x: Fraction, bits: int) -> Fraction:
    """The least dyadic >= x >= 0 with ``bits`` significant bits."""
    if x <= 0:
        return Fraction(0)
    e = x.numerator.bit_length() - x.denominator.bit_length() - bits
    scaled = x / Fraction(2) ** e
    return -(-scaled.numerator // scaled.denominator) * Fraction(2) ** e


def _spread(spreads: _Spreads, kind: str, i: int, box: _SpreadBox) -> flint.arb:
    """A ball 0 +- (|P|(Kr) - |P|(K0)) or more, |P| the absolute polynomial ``i`` of ``kind``
    ("dt" or "minors") of ``spreads``: in floats (``FloatTerms.variation``), else exactly."""
    terms = getattr(spreads, kind)
    if terms is not None and box.floats is not None:
        v = terms[i].variation(box.floats)
        if v is not None:
            return flint.arb(0, v)
    exact = spreads.exact[1] if kind == "dt" else spreads.exact[2]
    return _exact_spread(exact[i], box.K0, box.Kr)


def _exact_spread(p, K0, Kr) -> flint.arb:
    """A ball 0 +- (|P|(Kr) - |P|(K0)) (exact rationals K0 <= Kr): for |z| <= K0 and
    |u| <= Kr - K0 componentwise, |P(z + u) - P(z)| <= |P|(|z| + |u|) - |P|(|z|) <=
    |P|(Kr) - |P|(K0), as x -> |P|(x + d) - |P|(x) is nondecreasing (``p`` is |P|)."""
    if p.is_zero():
        return flint.arb(0)
    return flint.arb(0, flint.arb(p(*Kr) - p(*K0)).upper())


def _room(a: TubePiece, b: TubePiece, t: Fraction) -> list:
    """Radii for b whose box at t holds a's image there, with a margin: the distance from b's
    centre to the far side of a's image, doubled."""
    with arb_precision(PRECISION):
        tau = b._tau(t, t)
        return [2 * _to_fraction_up(_abs_upper(x - _horner(c, tau)))
                for x, c in zip(a.state(t, t), b.centre)]


def _joined(a: TubePiece, b: TubePiece) -> bool:
    """Consecutive pieces hold one solution at their common t (``_meet``)."""
    return _meet(a, b, _common(a, b))


def _common(a: TubePiece, b: TubePiece) -> Fraction:
    return a.t_hi if a.t_hi == b.t_lo else a.t_lo


@dataclass
class Tube:
    """The certified pieces of one tracked DV point: ``pieces``, the chain (ordered in t);
    ``inner``, shorter pieces inside its range holding the same solution (``refine``), for
    tighter enclosures; the gaps of its range that no piece covers (``gaps``: (t_lo, t_hi)
    exact)."""
    label: int
    k: int
    pieces: list = field(default_factory=list)
    gaps: list = field(default_factory=list)
    inner: list = field(default_factory=list)
    shifts: dict = field(default_factory=dict, repr=False)     # the last ``refine``'s shift

    def covers(self, lo: Fraction, hi: Fraction) -> bool:
        """The chain spans [lo, hi] and no gap (an unjoined place) meets it."""
        return (bool(self.pieces) and self.pieces[0].t_lo <= lo and hi <= self.pieces[-1].t_hi
                and not any(a <= hi and lo <= b for a, b in self.gaps))

    def piece_at(self, lo: Fraction, hi: Fraction) -> TubePiece | None:
        """The shortest piece (of the chain or inner) covering [lo, hi], or None."""
        found = [p for p in (*self.inner, *self.pieces) if p.t_lo <= lo and hi <= p.t_hi]
        return min(found, key=lambda p: p.t_hi - p.t_lo) if found else None

    @cached_property
    def breaks(self) -> list:
        return [p.t_lo for p in self.pieces] + [self.pieces[-1].t_hi] if self.pieces else []


def tube(ls: LagrangeSystem, point, t_from: Fraction, t_to: Fraction, anchor: Fraction, *,
         deadline: float | None = None) -> Tube:
    """The tube of a tracked DV point (``TrackedPoint``: its float states steer) over
    [t_from, t_to], grown from ``anchor`` both ways: pieces of length H0, lengthened by 3/2
    after a success and halved after a failure (or a chain that does not join); below
    ``FLOOR`` the rest of that side is a gap.  ``TimeLimit`` once ``deadline`` (monotonic
    seconds) has passed."""
    out = Tube(point.label, ls.k)
    for direction in (1, -1):
        pieces, t, h, shifted = [], anchor, H0, None
        end = t_to if direction > 0 else t_from
        while (end - t) * direction > 0:
            time_left(deadline)          # TimeLimit once the family's deadline passes
            h = min(h, abs(end - t))
            lo, hi = sorted((t, t + direction * h))
            t_c = (lo + hi) / 2
            w0 = _start(ls, point, t_c)
            piece = None
            if w0 is not None:
                if shifted is None or abs(shifted.origin[6] - t_c) > SHIFT_REACH:
                    shifted = _shift(ls, w0, t_c)
                piece = certify_piece(ls, w0, lo, hi, shifted)
                if piece is None and abs(shifted.origin[6] - t_c) > h:
                    # far from its origin the shift bounds less tightly: one new shift here
                    shifted = _shift(ls, w0, t_c)
                    piece = certify_piece(ls, w0, lo, hi, shifted)
            if piece is not None and pieces and not _joined(pieces[-1], piece):
                # two boxes of different shapes (one tight where the other is wide) hold one
                # solution and neither holds the other's image: the new box made to hold it
                piece = certify_piece(ls, w0, lo, hi, shifted, degree=piece.degree,
                                      least=_room(pieces[-1], piece,
                                                  _common(pieces[-1], piece)))
                if piece is not None and not _joined(pieces[-1], piece):
                    piece = None
            if piece is None:
                h /= 2
                if h < FLOOR:
                    out.gaps.append(tuple(sorted((t, end))))
                    break
                continue
            pieces.append(piece)
            t = t + direction * h
            h = min(h * 3 / 2, 4 * H0)
        if direction < 0:
            pieces.reverse()
            if pieces and out.pieces and not _joined(out.pieces[0], pieces[-1]):
                out.gaps.append((pieces[-1].t_lo, pieces[-1].t_hi))
            out.pieces = pieces + out.pieces
        else:
            out.pieces = pieces
    return out


END = Fraction(1, 2 ** 14)       # the length of the short piece at an end of the segment


def refine_ends(ls: LagrangeSystem, point, out: Tube) -> None:
    """Shorter pieces (``END``) at t = 0 and t = 1 where ``out`` reaches them: tighter
    enclosures where the exact analyses are."""
    for t in (Fraction(0), Fraction(1)):
        if out.covers(t, t):
            refine(ls, point, out, *((t, t + END) if t == 0 else (t - END, t)))


def refine(ls: LagrangeSystem, point, out: Tube, lo: Fraction, hi: Fraction) -> bool:
    """Add to ``out.inner`` a piece over [lo, hi] (inside the tube's range) holding the tube's
    solution: its image at its centre lies in the set of the chain's piece there, where the
    solution is unique, so both solutions agree at that t, and (both regular solutions of L_k,
    continuous) on all of [lo, hi].  True when added."""
    if not out.covers(lo, hi):
        return False
    t_c = (lo + hi) / 2
    w0 = _start(ls, point, t_c)
    if w0 is None:
        return False
    if t_c not in out.shifts:
        # nested pieces around one t share their shift; one kept per tube (they are large)
        out.shifts = {t_c: _shift(ls, w0, t_c)}
    short = certify_piece(ls, w0, lo, hi, out.shifts[t_c])
    if short is None:
        return False
    chain = [p for p in out.pieces if p.t_lo <= t_c <= p.t_hi]
    if not any(_meet(p, short, t_c) for p in chain):
        # boxes of different shapes: the short one made to hold the chain's image (``_room``)
        short = certify_piece(ls, w0, lo, hi, out.shifts[t_c], degree=short.degree,
                              least=_room(chain[0], short, t_c))
        if short is None or not any(_meet(p, short, t_c) for p in chain):
            return False
    out.inner.append(short)
    return True


def _meet(a: TubePiece, b: TubePiece, t: Fraction) -> bool:
    """Two pieces hold one solution at t: the image of one there lies in the set of the other,
    where the solution is unique."""
    with arb_precision(PRECISION):
        return _in_set(a.state(t, t), b, t) or _in_set(b.state(t, t), a, t)


def _in_set(balls, piece: TubePiece, lo: Fraction, hi: Fraction | None = None,
            skip=()) -> bool:
    """Balls (a solution's enclosure at a t of [lo, hi]) inside the set of ``piece`` there
    (for every such t: the box c(tau) + U, tau = t - t_c), but for the coordinates ``skip``
    (known to agree otherwise)."""
    tau = piece._tau(lo, lo if hi is None else hi)
    return all(i in skip or ((d := x - _horner(c, tau)).lower() > -_q(r) and d.upper() < _q(r))
               for i, (x, c, r) in enumerate(zip(balls, piece.centre, piece.radii)))


def order_between(a: Tube, b: Tube, lo: Fraction, hi: Fraction, *,
                  zero_left: Fraction | None = None, zero_right: Fraction | None = None,
                  depth: int = 12, failed: list | None = None) -> int | None:
    """The proven order of rho1 of two tubes on ]lo, hi[ (both must cover it): +1 when a is
    above b at every t, -1 below, None when not proven (then the sub-intervals where it is
    not, the first of each piece of the two chains, are appended to ``failed``).  ``zero_left``
    (<= lo) / ``zero_right`` (>= hi): the two have equal rho1 at some t in [zero_left, lo] /
    [hi, zero_right] (an identified swap, ``holds_swap``, and its enclosure); next to that end
    the sign follows from d(rho_a^2 - rho_b^2)/dt excluding 0 from the swap's enclosure on."""
    # cut at the ends of the shorter pieces too, so that each holds a sub-interval whole
    ends = (x for tb in (a, b) for p in tb.inner for x in (p.t_lo, p.t_hi))
    cuts = sorted({lo, hi, *(x for x in (*a.breaks, *b.breaks, *ends) if lo < x < hi)})
    signs = set()
    with arb_precision(PRECISION):
        for n, (x, y) in enumerate(zip(cuts, cuts[1:])):
            side = (("left", zero_left) if zero_left is not None and n == 0 else
                    ("right", zero_right) if zero_right is not None and n == len(cuts) - 2
                    else None)
            found = _order_on(a, b, x, y, side, depth, failed)
            if found is None:
                if failed is None:
                    return None
                signs.add(None)
            else:
                signs |= found
    return signs.pop() if len(signs) == 1 else None


def _order_on(a: Tube, b: Tube, x: Fraction, y: Fraction, side, depth: int, failed=None):
    """The signs of rho_a^2 - rho_b^2 on ]x, y[ (a set), or None.  ``side``: ("left", z) when
    the difference vanishes somewhere in [z, x], ("right", z) somewhere in [y, z]."""
    pa, pb = a.piece_at(x, y), b.piece_at(x, y)
    if pa is None or pb is None:
        if failed is not None:
            failed.append((x, y))
        return None
    # the difference of the centres' rho1^2 is one exact polynomial in t: two DV points that
    # move together (close all along) are separated on a long ]x, y[
    (P, ea), (Q, eb) = pa.rho2_poly(x, y), pb.rho2_poly(x, y)
    d = _on(P - Q, x, y) + ea - eb
    if d > 0 or d < 0:
        return {1 if d > 0 else -1}
    if side is not None:
        # monotone from the zero on: the rate over the zero's enclosure and ]x, y[ together
        lo, hi = (side[1], y) if side[0] == "left" else (x, side[1])
        qa, qb = a.piece_at(lo, hi), b.piece_at(lo, hi)
        if qa is not None and qb is not None:
            rate = qa.rho2_rate(lo, hi) - qb.rho2_rate(lo, hi)
            if rate > 0 or rate < 0:
                up = 1 if rate > 0 else -1
                return {up if side[0] == "left" else -up}
    if depth == 0:
        if failed is not None:
            failed.append((x, y))
        return None
    mid = (x + y) / 2
    left = _order_on(a, b, x, mid, side if side and side[0] == "left" else None, depth - 1,
                     failed)
    if left is None:
        return None
    right = _order_on(a, b, mid, y, side if side and side[0] == "right" else None, depth - 1,
                      failed)
    return None if right is None else left | right


def holds_swap(tube: Tube, ls: LagrangeSystem, box, t_box) -> bool:
    """The DV point (x, y, c, s, b, b3x) of a certified swap (``box``: its exact bounds at the
    t of ``t_box``) is the solution of ``tube`` there: with its multipliers (an interval solve
    of dE1 = l1 dE4 + l2 dJ + l3 dM_k over the box) it lies in the set of the piece covering
    ``t_box``, where the solution of L_k is unique."""
    piece = tube.piece_at(*t_box)
    if piece is None or piece.k != ls.k:
        return False
    w = lift_box(ls, box, t_box)
    with arb_precision(PRECISION):
        return w is not None and _in_set(w, piece, *t_box)


def lift_box(ls: LagrangeSystem, box, t_box) -> list | None:
    """Balls of w = (x, y, c, s, b, b3x, l1, l2, l3) holding every solution of L_k whose
    (x, y, c, s, b, b3x) lies in ``box`` at a t of ``t_box`` (exact bounds), the multipliers
    from an interval solve of dE1 = l1 dE4 + l2 dJ + l3 dM_k over the box; None when no three
    of the four rows give one."""
    with arb_precision(PRECISION):
        centre = [(lo + hi) / 2 for lo, hi in box] + [(t_box[0] + t_box[1]) / 2]
        rad = [(hi - lo) / 2 for lo, hi in box] + [(t_box[1] - t_box[0]) / 2]
        point = [*centre[:6], centre[6], 0, 0, 0]
        K0 = [_q(abs(c)) for c in point]
        Kr = [_q(abs(c) + r) for c, r in zip(point, [*rad, 0, 0, 0])]
        qp = [_q(c) for c in point]
        # columns l1, l2, l3 of the Lagrange rows are -dE4, -dJ, -dM_k; at l = 0 they are dE1
        cols = [[-(flint.arb(ls.jac[3 + i][6 + j](*qp))
                   + _exact_spread(ls.abs_jac[3 + i][6 + j], K0, Kr)) for j in range(3)]
                for i in range(4)]
        rhs = [flint.arb(ls.polys[3 + i](*qp)) + _exact_spread(ls.abs_lagrange[i], K0, Kr)
               for i in range(4)]
        for drop in range(4):
            rows = [i for i in range(4) if i != drop]
            try:
                lam = flint.arb_mat([[cols[i][j] for j in range(3)] for i in rows]).solve(
                    flint.arb_mat([[rhs[i]] for i in rows]))
            except ZeroDivisionError:
                continue
            return [ball(lo, hi) for lo, hi in box[:6]] + [lam[j, 0] for j in range(3)]
    return None
