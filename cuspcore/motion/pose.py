"""The pose equations of one slice in floats and arb balls, and the Krawczyk test of a box of
poses for a segment of leg lengths (the pieces of a certified motion, docs/design.md section
10).  Floats steer (Newton, the boxes' centres); the balls prove."""
from __future__ import annotations

import math
from fractions import Fraction

import flint
import numpy as np

from ..arith.balls import PRECISION, arb_precision, ball, to_fraction
from ..arith.krawczyk import inside, krawczyk
from ..model import Coefficients, Geometry, leg_jacobian, legs

__all__ = ["SliceModel", "pose_det", "PREC"]

_EYE = flint.arb_mat([[1 if i == j else 0 for j in range(4)] for i in range(4)])
_TAU = flint.arb(0, 0.5)           # [-1/2, 1/2]
_TAU2 = flint.arb(0.125, 0.125)    # [0, 1/4]
PREC = PRECISION["motion"]         # arb bits of the Krawczyk tests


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


def pose_det(model, M) -> flint.arb:
    """det J at the point M (balls), with b in its interval."""
    return flint.arb_mat([[flint.arb(v) for v in row]
                          for row in leg_jacobian(M, model.ka)]).det()


class SliceModel:
    """Float and ball versions of the pose equations of one geometry at one rho1 (``legs`` and
    ``leg_jacobian`` of ``cuspcore.model`` with float and ball coefficients)."""

    def __init__(self, g: Geometry, rho1: Fraction):
        self.g, self.rho1 = g, rho1
        self.R1 = rho1 * rho1
        self.kf = Coefficients.of(g, float)
        self.b_iv = g.b3y_bounds()
        with arb_precision(PREC):
            self.ka = Coefficients.of(g, ball, ball(*self.b_iv))
            self.R1a = ball(self.R1)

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

    def detJ(self, X) -> float:
        return float(np.linalg.det(np.array(leg_jacobian(X, self.kf), dtype=float)))

    # -- balls (proof) ------------------------------------------------------------------------
    def krawczyk(self, box, m, rho_mid, d):
        """The Krawczyk test of ``box`` (4 exact intervals, float or Fraction bounds) around
        ``m`` (a point of the box) for the leg lengths (rho1, rho_mid + tau d), tau in
        [-1/2, 1/2] (a segment of the (rho2, rho3) plane; d = (0, 0): one point), and every b in
        ``b_iv``.  Returns (proven, K as a float hull (steering only), det J over the box).

        F(X) = E(X) - (R1, R2, R3, 0) is quadratic in X for each b, so F(X) - F(m) =
        F'((X + m) / 2) (X - m) exactly: the slope matrix S is F' over the half box (B + m) / 2,
        and K = m - Y F(m) + (I - Y S)(B - m) inside B proves a zero in B for every leg lengths
        of the segment (Brouwer's theorem applied to X - Y F(X), Y regular).  Every zero of B
        lies in K (X = X - Y F(X) is in K), and if F' is regular over the box hull of K (convex),
        two zeros X1, X2 would give F'((X1 + X2) / 2)(X1 - X2) = 0: the zero is unique.
        Regularity is shown by ||I - Y F'(K)||_inf < 1, else by det F'(K) excluding 0.  Then det J
        excludes 0 on K, which holds the solution for every leg lengths of the segment: no
        singularity.  ``proven`` requires K inside B, det Y != 0 and that regularity."""
        with arb_precision(PREC):
            X = [ball(lo, hi) for lo, hi in box]
            M = [ball(c) for c in m]
            dX = [X[i] - M[i] for i in range(4)]
            half = [M[i] + dX[i] / 2 for i in range(4)]
            Fm, SB = legs(M, self.ka), leg_jacobian(half, self.ka)
            S = flint.arb_mat([[flint.arb(v) for v in row] for row in SB])
            mid = np.array([[float(S[i, j].mid()) for j in range(4)] for i in range(4)])
            try:
                Yf = np.linalg.inv(mid)
            except np.linalg.LinAlgError:
                return False, None, None
            if not np.all(np.isfinite(Yf)):
                return False, None, None
            Y = flint.arb_mat([[float(v) for v in row] for row in Yf])
            r2, r3 = (ball(q) for q in rho_mid)
            F = [Fm[0] - self.R1a, Fm[1] - r2 * r2, Fm[2] - r3 * r3, Fm[3]]
            params = ()
            if d[0] or d[1]:
                # R_i(tau) = (r_i + tau d_i)^2: F(m; tau) = F - w tau - q tau^2
                d2, d3 = (ball(q) for q in d)
                zero = flint.arb(0)
                params = (((zero, -2 * d2 * r2, -2 * d3 * r3, zero), _TAU),
                          ((zero, -d2 * d2, -d3 * d3, zero), _TAU2))
            Ks, _ = krawczyk(M, F, S, dX, Y=Y, params=params)
            ok = inside(Ks, [lo for lo, _ in box], [hi for _, hi in box])
            hull = [(to_fraction(k.lower()), to_fraction(k.upper())) for k in Ks]
            if not ok or Y.det().contains(0):
                return False, hull, None
            # every zero of B lies in K: regularity of F' over K gives uniqueness
            JK = leg_jacobian(Ks, self.ka)
            JK = flint.arb_mat([[flint.arb(v) for v in row] for row in JK])
            G = _EYE - Y * JK
            if max(sum(abs(G[i, j]) for j in range(4)).upper() for i in range(4)) < 1:
                det = pose_det(self, [flint.arb(k.mid()) for k in Ks])    # a point of K
            else:
                det = JK.det()
                if det.contains(0):
                    return False, hull, None
            return True, hull, det

    def point_box(self, X, rho: tuple[Fraction, Fraction], radius: float):
        """A small box around the float pose X certified (Krawczyk, point parameter) to hold
        exactly one solution at the exact leg lengths (rho1, rho[0], rho[1]), or None."""
        h = [radius * (1 + abs(float(x))) for x in X]
        box = tuple((float(x) - r, float(x) + r) for x, r in zip(X, h))
        ok, _, det = self.krawczyk(box, [float(x) for x in X], rho, (0, 0))
        return box if ok else None
