"""The pose equations of one slice in floats and arb balls, and the Krawczyk test of a box of
poses for a segment of leg lengths (the pieces of a certified motion, docs/design.md section
10).  Floats steer (Newton, the boxes' centres and axes); the balls prove.

A box of poses is a parallelepiped m + V U (``Chart``): an axis box is V = I; a piece of a
motion uses the right singular vectors of the Jacobian at m, so that a pose moving fast along
the Jacobian's weak direction (a flat cusp) is held by a long thin box instead of a cube."""
from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import flint
import numpy as np

from ..arith.balls import PRECISION, arb_precision, ball, bounds, to_fraction
from ..arith.krawczyk import inside, krawczyk_affine
from ..model import Coefficients, Geometry, leg_jacobian, legs
from .results import Frame

__all__ = ["SliceModel", "Chart", "Test", "PREC"]

_EYE = flint.arb_mat([[1 if i == j else 0 for j in range(4)] for i in range(4)])
_TAU = flint.arb(0, 0.5)           # [-1/2, 1/2]
_TAU2 = flint.arb(0.125, 0.125)    # [0, 1/4]: tau^2
_TAU3 = flint.arb(0, 0.125)        # tau^3
_TAU4 = flint.arb(1 / 32, 1 / 32)  # [0, 1/16]: tau^4
PREC = PRECISION["motion"]         # arb bits of the Krawczyk tests of the pieces
TIGHT_PREC = 2 * PREC              # and of the tight boxes (radius ~2^-100 at condition ~1e15)


def _solve4(A, b):
    """Gaussian elimination with partial pivoting (floats); None if singular."""
    n = 4
    for k in range(n):
        p = max(range(k, n), key=lambda i: abs(A[i][k]))
        if A[p][k] == 0:
            return None
        if p != k:
            A[k], A[p] = A[p], A[k]
            b[k], b[p] = b[p], b[k]
        for i in range(k + 1, n):
            f = A[i][k] / A[k][k]
            if f:
                for j in range(k, n):
                    A[i][j] -= f * A[k][j]
                b[i] -= f * b[k]
    x = [0.0] * n
    for i in range(n - 1, -1, -1):
        x[i] = (b[i] - sum(A[i][j] * x[j] for j in range(i + 1, n))) / A[i][i]
    return x


def _a(v) -> flint.arb:
    """An exact arb of a float, an int, a rational or an arb point."""
    if isinstance(v, flint.arb):
        return v
    return flint.arb(v) if isinstance(v, (float, int)) else ball(v)


def _arb_mat(rows) -> flint.arb_mat:
    return flint.arb_mat([[_a(v) for v in row] for row in rows])


@dataclass(frozen=True)
class Chart:
    """A box of poses for a segment of leg lengths tau in [-1/2, 1/2]: at tau, the
    parallelepiped {c(tau) + V u : lo <= u <= hi} (lo <= 0 <= hi) about the moving centre
    c(tau) = m + tau P + tau^2 C (the predicted pose: m the ``centre``, P the ``drift``, C the
    ``bend``; zero for a point or an axis box), V the ``axes``.  Numbers are floats (taken as
    the exact binary values they hold), rationals or exact arb points."""
    centre: tuple        # m = (x, y, c, s)
    axes: tuple          # V, its columns the axes: axes[i][k] = component i of axis k
    lo: tuple
    hi: tuple
    drift: tuple = (0, 0, 0, 0)
    bend: tuple = (0, 0, 0, 0)

    @staticmethod
    def axis_box(box) -> "Chart":
        """The axis box ``box`` (4 exact bounds) about its centre."""
        m = tuple((Fraction(a) + Fraction(b)) / 2 for a, b in box)
        return Chart(m, _IDENTITY, tuple(Fraction(a) - c for (a, _), c in zip(box, m)),
                     tuple(Fraction(b) - c for (_, b), c in zip(box, m)))

    def frame(self) -> Frame:
        """The exact ``Frame`` of this chart."""
        def q(v):
            if isinstance(v, flint.arb):
                return to_fraction(v)
            return v if isinstance(v, Fraction) else Fraction(v)
        return Frame(tuple(map(q, self.centre)), tuple(tuple(map(q, row)) for row in self.axes),
                     tuple(map(q, self.lo)), tuple(map(q, self.hi)), tuple(map(q, self.drift)),
                     tuple(map(q, self.bend)))


_IDENTITY = tuple(tuple(int(i == j) for j in range(4)) for i in range(4))


@dataclass(frozen=True)
class Test:
    """The result of a Krawczyk test: ``proven``; ``K`` the image in the chart's coordinates
    (float bounds, steering only); ``det`` a ball of det J at a point of the enclosure of the
    pose (its sign holds on all of it) or None; ``hull`` the exact axis hull of that
    enclosure, {c(tau) + V K}."""
    proven: bool
    K: tuple | None = None
    det: flint.arb | None = None
    hull: tuple | None = None


class SliceModel:
    """Float and ball versions of the pose equations of one geometry at one rho1 (``legs`` and
    ``leg_jacobian`` of ``cuspcore.model`` with float and ball coefficients)."""

    def __init__(self, g: Geometry, rho1: Fraction):
        self.g, self.rho1 = g, rho1
        self.R1 = rho1 * rho1
        self.kf = Coefficients.of(g, float)
        self.b_iv = g.b3y_bounds()
        with arb_precision(TIGHT_PREC):      # b and R1 as tight as the tightest test
            self.ka = Coefficients.of(g, ball, ball(*self.b_iv))
            self.R1a = ball(self.R1)
            zero = flint.arb(0)
            self.J00 = _arb_mat(leg_jacobian((zero,) * 4, self.ka))

    # -- floats (steering) --------------------------------------------------------------------
    def residual(self, X, R2, R3):
        F = legs(X, self.kf)
        return (np.array([F[0] - float(self.R1), F[1] - R2, F[2] - R3, F[3]]),
                np.array(leg_jacobian(X, self.kf), dtype=float))

    def newton(self, X, R2, R3, *, maxit: int = 8, tol: float = 1e-13):
        """Newton's method from X on E = (R1, R2, R3, 0) (plain floats: 4x4 systems are faster
        without numpy); None if it does not converge."""
        X = [float(v) for v in X]
        R = (float(self.R1), R2, R3, 0.0)
        scale = 1.0 + max(abs(v) for v in X)
        for it in range(maxit + 1):
            F, J = legs(X, self.kf), leg_jacobian(X, self.kf)
            rhs = [F[i] - R[i] for i in range(4)]
            if it == maxit:
                break
            dx = _solve4([list(row) for row in J], rhs)
            if dx is None:
                return None
            X = [X[i] - dx[i] for i in range(4)]
            step = max(abs(v) for v in dx)
            if not math.isfinite(step):
                return None
            if step <= tol * scale:
                return np.array(X)
        return np.array(X) if max(abs(v) for v in rhs) <= 1e-9 * scale * scale else None

    def jacobian(self, X) -> np.ndarray:
        return np.array(leg_jacobian([float(v) for v in X], self.kf), dtype=float)

    def detJ(self, X) -> float:
        return float(np.linalg.det(self.jacobian(X)))

    # -- balls (proof) ------------------------------------------------------------------------
    def _targets(self, rho):
        r2, r3 = (ball(q) for q in rho)
        return (self.R1a, r2 * r2, r3 * r3, flint.arb(0))

    def _linear(self, w) -> flint.arb_mat:
        """L(w) = F'(w) - F'(0): F' is affine in the pose, so F'(m + w) = F'(m) + L(w)."""
        return _arb_mat(leg_jacobian(w, self.ka)) - self.J00

    def krawczyk(self, chart: Chart, rho_mid, d, prec: int = PREC) -> Test:
        """The Krawczyk test of ``chart`` for the leg lengths (rho1, rho_mid + tau d), tau in
        [-1/2, 1/2] (a segment of the (rho2, rho3) plane; d = (0, 0): one point), and every b
        in ``b_iv``.

        F(X) = E(X) - (R1, R2, R3, 0) is quadratic in X for each b: E(m + w) = E(m) + E'(m) w
        + Q(w), Q quadratic, and F' is affine.  With the moving centre c(tau) = m + tau P +
        tau^2 C and G(u; tau) = F(c(tau) + V u; tau), G'(u) = F'(c(tau) + V u) V = F'(m) V +
        tau L(P) V + tau^2 L(C) V + sum_k u_k L(V e_k) V (L the linear part of F'), affine in
        (tau, tau^2, u), and G(0; tau) = F(m) - R(rho_mid) + tau (F'(m) P - 2 rho_mid d) +
        tau^2 (F'(m) C + Q(P) - d^2) + 2 tau^3 B(P, C) + tau^4 Q(C) (B the bilinear form of
        Q), small when c follows the pose.  K = -Y G(0) + (I - Y A) U (``krawczyk_affine``, A
        enclosing G' over U, every tau at once) inside the interior of U proves, for each tau,
        exactly one zero in the chart at tau and F' regular on it (Krawczyk 1969, Moore 1977;
        regularity: the width of K is at least |I - Y A| times the width of U, so K inside U
        gives a spectral radius of |I - Y A| below 1, and every Y G'(u) is regular).  So det J
        is not 0 on the charts of every tau, a connected set that holds the solution for every
        leg lengths of the segment: no singularity, and one sign, read at one point.  The zero
        lies in c(tau) + V K (``Test.hull``)."""
        with arb_precision(prec):
            M = [_a(c) for c in chart.centre]
            V = _arb_mat(chart.axes)
            P = [_a(v) for v in chart.drift]
            C = [_a(v) for v in chart.bend]
            axes = [[V[i, k] for i in range(4)] for k in range(4)]
            LV = [self._linear(axes[k]) * V for k in range(4)]
            J0 = _arb_mat(leg_jacobian(M, self.ka))
            A0 = J0 * V
            mid = np.array([[float(A0[i, j].mid()) for j in range(4)] for i in range(4)])
            try:
                Yf = np.linalg.inv(mid)
            except np.linalg.LinAlgError:
                return Test(False)
            if not np.all(np.isfinite(Yf)):
                return Test(False)
            Y = _arb_mat(Yf)
            F = [f - t for f, t in zip(legs(M, self.ka), self._targets(rho_mid))]
            r2, r3 = (ball(q) for q in rho_mid)
            d2, d3 = (ball(q) for q in d)
            zero = flint.arb(0)
            # R_i(tau) = (r_i + tau d_i)^2
            dR = (zero, 2 * d2 * r2, 2 * d3 * r3, zero)
            dd = (zero, d2 * d2, d3 * d3, zero)
            moving = []
            if any(chart.drift) or any(chart.bend):
                JP = J0 * flint.arb_mat([[p] for p in P])
                JC = J0 * flint.arb_mat([[c] for c in C])
                QP, QC = self._quadratic(P), self._quadratic(C)
                QPC = self._quadratic([p + c for p, c in zip(P, C)])
                params = (([JP[i, 0] - dR[i] for i in range(4)], _TAU),
                          ([JC[i, 0] + QP[i] - dd[i] for i in range(4)], _TAU2),
                          ([QPC[i] - QP[i] - QC[i] for i in range(4)], _TAU3),
                          (QC, _TAU4))
                moving = [(self._linear(P) * V, _TAU), (self._linear(C) * V, _TAU2)]
            else:
                params = (([-v for v in dR], _TAU), ([-v for v in dd], _TAU2))
            U = [_a(a).union(_a(b)) for a, b in zip(chart.lo, chart.hi)]
            Ks, _ = krawczyk_affine(F, A0, LV, U, Y=Y, params=params, moving=moving)
            Kf = tuple((float(k.lower()), float(k.upper())) for k in Ks)
            if not inside(Ks, [_a(a) for a in chart.lo], [_a(b) for b in chart.hi]) \
                    or Y.det().contains(0):
                return Test(False, Kf)
            col = V * flint.arb_mat([[k] for k in Ks])
            enclosure = [M[i] + P[i] * _TAU + C[i] * _TAU2 + col[i, 0] for i in range(4)]
            # det J has one sign on the charts: its value at one point of them
            centre = V * flint.arb_mat([[flint.arb(k.mid())] for k in Ks])
            det = _arb_mat(leg_jacobian([M[i] + centre[i, 0] for i in range(4)], self.ka)).det()
            if det.contains(0):
                return Test(False, Kf)
            return Test(True, Kf, det, tuple(bounds(e) for e in enclosure))

    def _quadratic(self, P) -> list[flint.arb]:
        """Q(P): the quadratic part of E at P, (E(P) + E(-P)) / 2 - E(0)."""
        plus, minus = legs(P, self.ka), legs([-p for p in P], self.ka)
        zero = legs([flint.arb(0)] * 4, self.ka)
        return [(a + b) / 2 - c for a, b, c in zip(plus, minus, zero)]

    def polish(self, X, rho) -> np.ndarray:
        """The float pose X after one Newton step whose residual at the exact leg lengths
        (rho1, rho) is computed in balls: near a weak direction of the Jacobian the float
        residual is noise that Newton's step amplifies by 1 / sigma_min; this step leaves the
        pose about as accurate as floats can hold it (steering: the boxes' centres)."""
        with arb_precision(PREC):
            P = [flint.arb(float(v)) for v in X]
            F = [float((f - t).mid()) for f, t in zip(legs(P, self.ka), self._targets(rho))]
        try:
            return X - np.linalg.solve(self.jacobian(X), F)
        except np.linalg.LinAlgError:
            return X

    def refine(self, X, rho, steps: int = 3) -> list[flint.arb]:
        """The float pose X refined by Newton steps in balls at the exact leg lengths (rho1,
        rho) (midpoints: ~2^-110 relative), for tight joint boxes."""
        Yf = np.linalg.inv(self.jacobian(X))
        with arb_precision(TIGHT_PREC):
            Y = _arb_mat(Yf)
            P = [flint.arb(float(v)) for v in X]
            targets = self._targets(rho)
            for _ in range(steps):
                F = [f - t for f, t in zip(legs(P, self.ka), targets)]
                step = Y * flint.arb_mat([[f] for f in F])
                P = [(P[i] - step[i, 0]).mid() for i in range(4)]
        return P

    def tight_box(self, centre, rho, radius) -> tuple[tuple, flint.arb] | None:
        """The axis box of radius ``radius`` around the exact point ``centre`` (rationals or
        exact balls), certified by Krawczyk at the point parameter (rho1, rho) to hold exactly
        one solution: (exact bounds, the ball of det J of ``Test``), or None."""
        r = Fraction(radius)
        box = []
        for c in centre:
            c = c if isinstance(c, Fraction) else to_fraction(c)     # exact: the midpoint
            box.append((c - r, c + r))
        test = self.krawczyk(Chart.axis_box(box), rho, (0, 0), TIGHT_PREC)
        return (tuple(box), test.det) if test.proven else None
