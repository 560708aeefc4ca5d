"""Certified arcs through folds: the tubes of the two DV points that meet at a fold, joined.

Near a fold the DV curve {L_k = 0} in (w, t) (``cuspcore.family.tubes``) turns back in t, so
no tube in t reaches it (L_k is singular in w there).  The curve is still smooth, and a graph
over a pose coordinate X_q along which its tangent at the fold has a component: with X_q as
the parameter and t among the unknowns (the same polynomials, X_q and t exchanged:
``TurnedSystem``), the pieces of ``certify_piece`` certify it as they certify a tube: for every
X_q of a piece, exactly one solution of L_k in its set, regular (so dE4, dJ, dM_k are
independent: the multipliers' columns), with the pieces' side checks: a DV point of p(t).

**An arc** is a chain of such pieces (consecutive pieces joined as in a tube): one continuous
piece of the DV curve.  ``fold_arc`` proves, besides:

* *It continues the two tubes* (``_join``): the arc's enclosure at the X_q of each tube's
  point at a t_cut, with its t-range T, lies for every t of T in the set of a piece of that
  tube (but for b and b3x, which are functions of t alone: BX = B = 0, sign(b) = sigma), so
  the arc's point there is the tube's solution.
* *t has exactly one critical point on it* (``_unimodal``): dt/dX_q (the t-part of the
  pieces' derivative enclosures) excludes 0 on every piece (or each half of a piece, halved
  up to ``BISECTIONS`` times) but a run of consecutive ones, with opposite signs before and
  after the run, and on the run d^2t/dX_q^2 excludes 0 (an
  interval solve of the twice differentiated system over the piece, H_u u'' = -sum_bc H_bc
  z'_b z'_c): t rises, is strictly concave, falls (or the reverse, for a birth).
* *That critical point is the certified fold*: the fold's certificate box, with the
  multipliers of an interval solve (``tubes.lift_box``), lies in the set of an arc piece, so
  the arc passes through it; there dt = 0 along the curve (the fold system's Jacobian is
  regular, so dG_k/dt is not in the range of the singular dG_k/dZ), hence it is the one.
* *The two branches keep their order in rho1* (``_branches_ordered``): by the envelope
  theorem (the DV points are critical points of rho1^2 = E1 on {E4 = J = M_k = 0}), along
  the curve d rho1^2 = g dt with g = P / D (``_envelope``), so the two points of one t, at
  X_q = q_1(t) < q_2(t) on either side of the fold, have d(rho_2^2 - rho_1^2)/dt = g(q_2) -
  g(q_1), of one sign where g' (the sign of P' D - P D') excludes 0 all along the arc
  (halved up to ``ENVELOPE_BISECTIONS`` times per piece); as rho_1 = rho_2 at the fold, they differ,
  in one order, at every other t.  (rho1 itself is not monotone along the arc: d rho1^2/dX_q
  = g dt/dX_q vanishes at the fold, and the two rho1 differ by ~(t* - t)^(3/2).)

**At a singular point of the cusp curve** (a fold certified ``singular``: dE4, dJ, dM_k may be
dependent there, and then L_k's multipliers run off to infinity as t -> t*) the arc is grown
in a chart of projective multipliers (``ChartSystem``: m0 dE1 = sum_c l_c dF_c with the largest
coefficient of the dependency set to 1), regular through the fold; its points at the joins
(m0 != 0) are taken back to L_k's coordinates.  Every point of the fold's box is a solution of
the chart (with m0 = 0 where dF is dependent), so the steps above hold as they are, but for
the order: g = P / (m0 D) has a pole at the fold, and instead rho1^2 is strictly monotone along
the whole arc (``_rho2_monotone``: d rho1^2 / dX_q = g dt/dX_q excludes 0, t' and m0 vanishing
together at the fold), so the two points of one t differ in rho1, in one order.

Then for every t between the arc's t_cut and the fold's t* the arc has exactly two points,
the continuations of the two tubes, with distinct rho1 in a fixed order, each in the
enclosure of an arc piece whose t-range holds t (``separated``: against a third DV point the
order is proven there, on halves of the pieces where whole ones do not separate).
"""
from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from functools import cached_property

import flint
import numpy as np

from ..arith.balls import arb_precision, ball, bounds, fmpq as _q
from ..arith.enclosure import Majorant, box_point
from ..arith.floats import newton
from ..arith.krawczyk import preconditioner
from .tracking import time_left
from .tubes import (PRECISION, TUBE_VARIABLES, UNKNOWNS, LagrangeSystem, Tube, TubePiece,
                    _full, _in_set, _joined, _shift, _tangent, certify_piece,
                    lift_box)

__all__ = ["ChartSystem", "TurnedSystem", "FoldArc", "fold_arc", "separated"]

ARC_PIECES = 64          # the first piece: the span to the farther tube over this
MAX_PIECES = 400         # the pieces an arc may take, at most
FLOOR_RATIO = 2 ** 24    # the shortest piece tried: the span over this


class ChartSystem(LagrangeSystem):
    """L_k of ``ls`` with projective multipliers (m0 : l1 : l2 : l3), in the chart l_c = 1
    (``c`` 0..2): the Lagrange rows m0 dE1 - sum_{j != c} l_j dF_j - dF_c, F = (E4, J, M_k),
    with m0 in the place of l_c.  Where m0 != 0 its solutions are those of L_k (l_j / m0,
    and 1 / m0 for l_c: ``lagrange``); it stays regular through a singular point of the cusp
    curve (dF dependent: m0 = 0 there), where L_k's multipliers run off to infinity."""

    def __init__(self, ls: LagrangeSystem, c: int):
        self.k, self.sigma, self.chart = ls.k, ls.sigma, c
        gens = ls.polys[0].context().gens()
        zero = 0 * gens[0]
        mults = gens[7:]
        polys = list(ls.polys)
        for i in range(3, 7):
            row = ls.polys[i]
            # the row is dE1 - sum_j l_j dF_j: dE1 at l = 0, dF_j its derivative in -l_j
            grad_e1 = row.compose(*gens[:7], zero, zero, zero)
            grad_f = [-row.derivative(TUBE_VARIABLES[7 + j]) for j in range(3)]
            polys[i] = mults[c] * grad_e1 - grad_f[c] - sum(
                (mults[j] * grad_f[j] for j in range(3) if j != c), zero)
        self._finish(polys, list(ls.minors), reused=())

    def lagrange(self, w: list) -> list | None:
        """Balls of w in L_k's coordinates from balls of w in this chart, or None when m0's
        ball holds 0."""
        m0 = w[6 + self.chart]
        if m0.contains(0):
            return None
        return [*w[:6], *(1 / m0 if j == self.chart else w[6 + j] / m0 for j in range(3))]


class TurnedSystem(LagrangeSystem):
    """L_k of ``ls`` (or a ``ChartSystem`` of it) with the pose coordinate ``q`` (0..3) and t
    exchanged (the same polynomials, two variables swapped): its pieces (``certify_piece``)
    have X_q as their parameter and t among their unknowns, at unknown index q."""

    def __init__(self, ls: LagrangeSystem, q: int):
        self.k, self.sigma, self.q, self.base = ls.k, ls.sigma, q, ls
        gens = list(ls.polys[0].context().gens())
        gens[q], gens[6] = gens[6], gens[q]
        self._gens = gens
        # the Lagrange row of X_q now has the derivatives in t where the others have those of
        # dE4, dJ, dM_k in their own X_i
        self._finish([p.compose(*gens) for p in ls.polys],
                     [m.compose(*gens) for m in ls.minors],
                     reused=tuple(i for i in ls.reused if i != q))

    @cached_property
    def envelope(self) -> list:
        """(P, D) of ``_envelope`` in the turned variables (L_k's multipliers only)."""
        return [p.compose(*self._gens) for p in _envelope(self.base)]

    @cached_property
    def _second(self) -> tuple:
        """Majorants of the Jacobian in the unknowns and of the second derivatives of the
        polynomials in all ten variables (b <= c), and the largest total degree."""
        names = TUBE_VARIABLES
        jac = [[Majorant(d) for d in row] for row in self.jac]
        second = [{(b, c): Majorant(p.derivative(names[b]).derivative(names[c]))
                   for b in range(10) for c in range(b, 10)} for p in self.polys]
        return jac, second, max(p.total_degree() for p in self.polys)

    def _box(self, piece: TubePiece, degree: int, lo: Fraction | None = None,
             hi: Fraction | None = None):
        """The box of the piece's image over [lo, hi] (default: its whole range; all ten
        variables), its derivative z' = (u', 1) as balls, for enclosures of polynomials of
        ``degree``."""
        lo = piece.t_lo if lo is None else lo
        hi = piece.t_hi if hi is None else hi
        u, du = piece.state(lo, hi), piece.rate(lo, hi)
        ends = [bounds(x) for x in _full(u, ball(lo, hi))]
        pt = box_point([(a + b) / 2 for a, b in ends], [(b - a) / 2 for a, b in ends], degree,
                       floats=True)
        return pt, _full(du, flint.arb(1))

    def envelope_rate(self, piece: TubePiece, lo: Fraction, hi: Fraction) -> flint.arb:
        """A ball holding (P' D - P D') over [lo, hi] of the piece (' = d/dX_q along the arc):
        the sign of g' for g = P / D = d rho1^2 / dt along the branch (``_envelope``)."""
        P, D = self._envelope_majorants
        with arb_precision(PRECISION):
            pt, dz = self._box(piece, max(m.deg for m in (*P, *D)), lo, hi)
            (p, *dp), (d, *dd) = ([m.enclose(pt) for m in ms] for ms in (P, D))
            rate_p = sum((a * b for a, b in zip(dp, dz)), flint.arb(0))
            rate_d = sum((a * b for a, b in zip(dd, dz)), flint.arb(0))
            return rate_p * d - p * rate_d

    @cached_property
    def _envelope_majorants(self) -> tuple:
        names = TUBE_VARIABLES
        return tuple([Majorant(p)] + [Majorant(p.derivative(v)) for v in names]
                     for p in self.envelope)

    def t_curvature(self, piece: TubePiece, lo: Fraction | None = None,
                    hi: Fraction | None = None) -> flint.arb:
        """A ball holding d^2 t / dX_q^2 along the arc over [lo, hi] of the ``piece`` (default:
        all of it): the unknowns' second derivative u'' solves H_u u'' = -sum_bc H_bc z'_b z'_c
        (z = (u, X_q), z' = (u', 1)), enclosed over the piece's image and derivative
        enclosures there."""
        jac, second, degree = self._second
        with arb_precision(PRECISION):
            pt, dz = self._box(piece, degree, lo, hi)
            n = len(UNKNOWNS)
            Hu = flint.arb_mat([[jac[i][j].enclose(pt) for j in range(n)] for i in range(n)])
            S = []
            for i in range(n):
                acc = flint.arb(0)
                for (b, c), m in second[i].items():
                    if m.zero:
                        continue
                    term = m.enclose(pt) * dz[b] * dz[c]
                    acc += term if b == c else 2 * term
                S.append([-acc])
            Y = preconditioner(Hu)
            try:
                # the rows of L_k differ by ~1e8 in scale: solved after preconditioning
                ddu = (Y * Hu).solve(Y * flint.arb_mat(S)) if Y is not None else None
            except ZeroDivisionError:
                ddu = None
            return flint.arb(0, 1e300) if ddu is None else ddu[self.q, 0]


def _xy(piece: TubePiece, q: int, lo: Fraction, hi: Fraction) -> list:
    """Balls of (x, y) over [lo, hi] of a turned piece (x or y may be its parameter)."""
    state = piece.state(lo, hi)
    return [ball(lo, hi) if a == q else state[a] for a in (0, 1)]


@dataclass(frozen=True)
class FoldArc:
    """A certified arc (module docstring) joining the tubes ``labels`` at ``t_cut`` through the
    fold at t*: ``pieces`` of the system turned at X_``q``, in order of X_q; ``before`` is
    True when the two DV points exist for t < t* (a death at the fold), False when for
    t > t* (a birth)."""
    labels: tuple
    q: int
    t_cut: Fraction
    before: bool
    pieces: tuple

    def rho2_over(self, piece: TubePiece, lo: Fraction, hi: Fraction) -> tuple:
        """(t_lo, t_hi, ball of rho1^2): bounds of t and rho1^2 at the arc's points with X_q
        in [lo, hi] of ``piece``."""
        with arb_precision(PRECISION):
            x, y = _xy(piece, self.q, lo, hi)
            return (*bounds(piece.state(lo, hi)[self.q]), x * x + y * y)


def _tube_end(tb: Tube, t: Fraction) -> list:
    with arb_precision(PRECISION):
        return tb.piece_at(t, t).state(t, t)


def _join(pieces: list, tb: Tube, q_star: Fraction, q: int, ls: LagrangeSystem) -> tuple | None:
    """The arc's point at X_q = q_star is the tube's solution: its enclosure there (with its
    t-range T; in L_k's coordinates when ``ls`` is a chart) lies, for every t of T, in the set
    of a piece of the tube covering T, where the solution is unique.  Returns T (exact
    bounds), or None."""
    with arb_precision(PRECISION):
        for p in pieces:
            if not p.t_lo <= q_star <= p.t_hi:
                continue
            u = p.state(q_star, q_star)
            t_lo, t_hi = bounds(u[q])
            w = list(u)
            w[q] = flint.arb(_q(q_star))
            w = ls.lagrange(w)
            if w is None:
                return None
            # any piece of the tube serves (each holds its solution uniquely in its set): the
            # shorter ones are tight, the chain's wide
            # b and b3x are functions of t alone (BX = B = 0, sign(b) = sigma, which both
            # solutions satisfy): the solution has the piece's own at its t, a correlation
            # that the balls over a range of t do not see
            if any(_in_set(w, piece, t_lo, t_hi, skip=(4, 5))
                   for piece in (*tb.pieces, *tb.inner)
                   if piece.t_lo <= t_lo and t_hi <= piece.t_hi):
                return t_lo, t_hi
    return None


def _solve(T: TurnedSystem, u0, q: float):
    out = newton(lambda u: T.float_eval(u, q), u0, iters=8, tol=1e-14)
    return None if out is None else out[0]


def _grow(T: TurnedSystem, u_f, q_f: Fraction, targets: list, shifted,
          deadline: float | None = None) -> list | None:
    """The chain of turned pieces from a piece centred at q_f out past both ``targets`` (one
    below q_f, one above), or None (``TimeLimit`` once ``deadline`` has passed)."""
    span = max(abs(x - q_f) for x in targets)
    h0 = span / ARC_PIECES
    first = certify_piece(T, u_f, q_f - h0 / 2, q_f + h0 / 2, shifted)
    if first is None:
        return None
    chain = [first]
    for direction, target in ((1, max(targets)), (-1, min(targets))):
        side, h = [], h0
        t, prev_q, prev_u = (first.t_hi if direction > 0 else first.t_lo), float(q_f), u_f
        # past the target by a piece: its ball is inside a piece, not at the chain's end
        while (target - t) * direction > -h0 / 4:
            time_left(deadline)
            if len(chain) + len(side) > MAX_PIECES or h < span / FLOOR_RATIO:
                return None
            lo, hi = sorted((t, t + direction * h))
            q_c = float((lo + hi) / 2)
            vel = _tangent(T, prev_u, prev_q)
            u0 = None if vel is None else _solve(T, prev_u + (q_c - prev_q) * vel, q_c)
            piece = None if u0 is None else certify_piece(T, u0, lo, hi, shifted)
            last = side[-1] if side else first
            if piece is None or not _joined(last, piece):
                h /= 2
                continue
            side.append(piece)
            t, prev_q, prev_u = t + direction * h, q_c, u0
            h = min(h * 3 / 2, span / 4)
        chain = side[::-1] + chain if direction < 0 else chain + side
    return chain


def _unimodal(T: TurnedSystem, pieces: list, before: bool) -> bool:
    """t has exactly one critical point on the chain, a maximum when ``before`` (the points
    exist for t below it), else a minimum (module docstring).  The X_q-ranges of the pieces
    are taken in order, a piece's halved up to ``BISECTIONS`` times where its dt/dX_q holds
    0 (a piece of the chain is long where it certifies easily, longer than the run)."""
    leaves = []                              # (piece, lo, hi, sign of dt/dX_q or 0), in order
    with arb_precision(PRECISION):
        for p in pieces:
            leaves += [(p, *leaf) for leaf in _leaves(lambda lo, hi: p.rate(lo, hi)[T.q],
                                                      p.t_lo, p.t_hi, BISECTIONS,
                                                      undecided=True)]
    signs = [leaf[3] for leaf in leaves]
    zeros = [n for n, s in enumerate(signs) if s == 0]
    if not zeros or zeros != list(range(zeros[0], zeros[-1] + 1)):
        return False
    rising = 1 if before else -1             # t rises to a maximum, or falls to a minimum
    if any(s != rising for s in signs[:zeros[0]]) or \
            any(s != -rising for s in signs[zeros[-1] + 1:]):
        return False
    for n in zeros:
        curvature = T.t_curvature(*leaves[n][:3])
        if not (curvature < 0 if before else curvature > 0):
            return False
    return True


def _envelope(ls: LagrangeSystem) -> tuple:
    """(P, D), polynomials of L_k's variables with P / D = g = d rho1^2 / dt along the branch
    of DV points (the envelope theorem: rho1^2 = E1 is critical on the curve, dE1 = sum_c l_c
    dF_c, F = (E4, J, M_k), so along the curve d rho1^2 = g dt with g = -sum_c l_c (dF_c/dt +
    b3x' dF_c/db3x + b' dF_c/db), b3x' and b' the derivatives in t of the platform's b3x and
    b from BX = B = 0), D = (dBX/db3x) (dB/db) = 2 d1 * 2 b, non-zero."""
    F, BX, B = ls.polys[:3], ls.polys[7], ls.polys[8]
    l = ls.polys[0].context().gens()[7:]
    d_bx, d_b = BX.derivative("b3x"), B.derivative("b")
    D = d_bx * d_b
    beta1 = -BX.derivative("t") * d_b                                     # D * b3x'
    beta2 = B.derivative("b3x") * BX.derivative("t") - B.derivative("t") * d_bx    # D * b'
    P = -sum((lc * (D * f.derivative("t") + beta1 * f.derivative("b3x") +
                    beta2 * f.derivative("b")) for lc, f in zip(l, F)), 0 * D)
    return P, D


def _branches_ordered(T: TurnedSystem, pieces: list) -> bool:
    """g = d rho1^2 / dt along the branch is strictly monotone along the chain: then the two
    points of one t (on either side of the fold, where they have one rho1) have rho1 in a
    fixed order, as d(rho_2^2 - rho_1^2)/dt = g(q_2) - g(q_1) keeps its sign."""
    return _one_sign(pieces, T.envelope_rate)


def _one_sign(pieces: list, rate) -> bool:
    """The ball ``rate(piece, lo, hi)`` excludes 0 with one sign all along the chain, on every
    piece or its halves (halved up to ``ENVELOPE_BISECTIONS`` times)."""
    signs = set()
    with arb_precision(PRECISION):
        for p in pieces:
            found = _leaves(lambda lo, hi: rate(p, lo, hi), p.t_lo, p.t_hi,
                            ENVELOPE_BISECTIONS, undecided=False)
            if found is None:
                return False
            signs |= {sign for _, _, sign in found}
    return len(signs) == 1


def _rho2_monotone(T: TurnedSystem, pieces: list) -> bool:
    """rho1^2 is strictly monotone along the chain (d rho1^2 / dX_q, from the pieces' state
    and derivative enclosures, excludes 0 on every piece or its halves, one sign): then the
    two points of one t, on either side of the fold, have distinct rho1 in a fixed order.  At
    a singular point of the cusp curve this holds through the fold (d rho1^2 = g dt with
    g = P / (m0 D): t' and m0 both vanish there), at a regular fold it cannot (g is finite
    there: ``_branches_ordered``)."""
    def rate(p: TubePiece, lo: Fraction, hi: Fraction) -> flint.arb:
        du = p.rate(lo, hi)
        xy = _xy(p, T.q, lo, hi)
        dxy = [flint.arb(1) if a == T.q else du[a] for a in (0, 1)]
        return 2 * (xy[0] * dxy[0] + xy[1] * dxy[1])
    return _one_sign(pieces, rate)


BISECTIONS = 4           # halvings of a piece where an enclosure does not exclude 0
# and for g' (its enclosure over a piece overestimates most: on an arc 2^-11 from a fold of the
# 14-cusp plane, 4 halvings left g' undecided on the outer pieces, 7 decided it on all)
ENVELOPE_BISECTIONS = 7


def _leaves(f, lo: Fraction, hi: Fraction, depth: int, *, undecided: bool) -> list | None:
    """[(lo, hi, sign)] covering [lo, hi] in order: the sign (1 or -1) of the ball f(lo, hi),
    halved up to ``depth`` times where it holds 0; where it still does, a leaf of sign 0 when
    ``undecided``, else None at once."""
    value = f(lo, hi)
    if value > 0 or value < 0:
        return [(lo, hi, 1 if value > 0 else -1)]
    if depth == 0:
        return [(lo, hi, 0)] if undecided else None
    mid = (lo + hi) / 2
    left = _leaves(f, lo, mid, depth - 1, undecided=undecided)
    right = None if left is None else _leaves(f, mid, hi, depth - 1, undecided=undecided)
    return None if right is None else left + right


def fold_arc(ls: LagrangeSystem, fold, tube_i: Tube, tube_j: Tube, t_cut: Fraction,
             before: bool, *, deadline: float | None = None) -> FoldArc | None:
    """The certified arc joining two tubes of ``ls`` at ``t_cut`` through the certified
    ``fold`` (an ``EventCertificate`` of minor ls.k, box in (x, y, c, s, b, b3x, t)), or None
    when a step of the proof (module docstring) does not pass; ``TimeLimit`` once
    ``deadline`` (monotonic seconds) has passed."""
    box = list(fold.box)
    t_box = box[6]
    z_f = [float((a + b) / 2) for a, b in box[:6]]
    t_f = float((t_box[0] + t_box[1]) / 2)
    if fold.singular:
        # at a singular point of the cusp curve dE4, dJ, dM_k are dependent: the chart of
        # the projective multipliers where the largest coefficient of their dependency is 1
        # (steering, floats: the multiplier columns of L_k at l = 0 are -dF)
        columns = ls.float_eval([*z_f, 0.0, 0.0, 0.0], t_f)[1][3:7, 6:9]
        ls = ChartSystem(ls, int(np.argmax(np.abs(np.linalg.svd(columns)[2][-1]))))
    # steering: the multipliers by least squares, the tangent's largest pose component
    w_f = ls.multipliers(z_f, t_f)
    kernel = np.linalg.svd(ls.float_eval(w_f, t_f)[1])[2][-1]
    q = int(np.argmax(np.abs(kernel[:4])))
    T = TurnedSystem(ls, q)
    u_f = w_f.copy()
    u_f[q] = t_f
    u_f = _solve(T, u_f, float(w_f[q]))
    if u_f is None:
        return None
    q_f = Fraction(float(w_f[q]))
    ends = [_tube_end(tb, t_cut) for tb in (tube_i, tube_j)]
    targets = [Fraction(float(e[q].mid())) for e in ends]
    if not (min(targets) < q_f < max(targets)):
        return None
    shifted = _shift(T, u_f, q_f)
    pieces = _grow(T, u_f, q_f, targets, shifted, deadline)
    if pieces is None:
        return None
    joins = [_join(pieces, tb, x, q, ls) for tb, x in zip((tube_i, tube_j), targets)]
    if any(j is None for j in joins):
        return None
    # the tubes' part ends, and the arc's begins, past both joins
    t_cut = max(j[1] for j in joins) if before else min(j[0] for j in joins)
    lifted = lift_box(ls, box[:6], t_box)
    if lifted is None:
        return None
    with arb_precision(PRECISION):
        q_lo, q_hi = box[q]
        u = list(lifted)
        u[q] = ball(*t_box)
        holds = any(p.t_lo <= q_lo and q_hi <= p.t_hi and _in_set(u, p, q_lo, q_hi)
                    for p in pieces)
    ordered = _rho2_monotone if fold.singular else _branches_ordered
    if not holds or not _unimodal(T, pieces, before) or not ordered(T, pieces):
        return None
    return FoldArc((tube_i.label, tube_j.label), q, t_cut, before, tuple(pieces))


def separated(arc: FoldArc, tb: Tube, lo: Fraction, hi: Fraction) -> bool:
    """rho1 of the arc's points at every t of [lo, hi] (``tb`` covers it) differs from the
    tube's there: each piece's rho1^2 against the tube's over the piece's t-range (cut at
    the tube's breaks), the piece halved up to ``APART_BISECTIONS`` times where they overlap
    (far from the fold t moves fast along the arc: a piece's t-range is wide there)."""
    with arb_precision(PRECISION):
        return all(_apart(arc, p, p.t_lo, p.t_hi, tb, lo, hi, APART_BISECTIONS)
                   for p in arc.pieces)


APART_BISECTIONS = 8


def _apart(arc: FoldArc, piece: TubePiece, a: Fraction, b: Fraction, tb: Tube, lo: Fraction,
           hi: Fraction, depth: int) -> bool:
    t_lo, t_hi, r2 = arc.rho2_over(piece, a, b)
    t_lo, t_hi = max(t_lo, lo), min(t_hi, hi)
    if t_lo > t_hi:
        return True
    cuts = sorted({t_lo, t_hi, *(x for x in tb.breaks if t_lo < x < t_hi)})
    for x, y in zip(cuts, cuts[1:] or cuts):
        other = tb.piece_at(x, y)
        if other is None:
            return False
        d = r2 - other.rho2(x, y)
        if not (d > 0 or d < 0):
            if depth == 0:
                return False
            mid = (a + b) / 2
            return all(_apart(arc, piece, u, v, tb, lo, hi, depth - 1)
                       for u, v in ((a, mid), (mid, b)))
    return True
