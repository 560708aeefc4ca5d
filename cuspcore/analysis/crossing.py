"""How the cusp count changes across each DV point, decided locally and certified.

At a DV solution p* (isolating box B, sign(b) = sigma) take k with D_k(p*) = 0 exactly (k is
one of the minors of the DV system).  Interval enclosures over B then certify, when they
exclude 0:

1. the rows {dE_i : i != k} of the 4x4 Jacobian are independent near p*, so that near p* the
   cusp curve C is exactly Gamma_k = {E4 = 0, J = 0, M_k = 0} (with J = 0 the row dE_k is in
   their span, and M_k = 0 puts dJ in it too, which makes every minor M_j vanish);
2. Gamma_k is smooth at p*: its tangent T (the signed 3x3 minors of [dE4; dJ; dM_k]) is non-zero.
   Then D_k = (grad r) . T, so D_k(p*) = 0 says p* is a critical point of r = x^2 + y^2 on C;
3. the second derivative of r along C, T^t (H_r - sum_i lambda_i H_{g_i}) T with the Lagrange
   multipliers grad r = sum_i lambda_i grad g_i, has a certified sign: p* is a non-degenerate
   local minimum (two cusps are born: the count rises by 2 when rho1 crosses it) or maximum
   (it falls by 2).

Any other DV point (a singular point of C, a degenerate critical point, an enclosure that does
not exclude 0) is left undecided and the counting samples both of its sides instead.

Enclosures of the polynomials over the box come from module ``enclosure`` (exact value at the
centre plus a rigorous majorant); everything after that is arb interval arithmetic.
"""
from __future__ import annotations

from functools import cached_property

import flint

from ..arith.balls import PRECISION, arb_precision
from ..arith.enclosure import Majorant, box_point, det3, excludes_zero, minors
from ..model import POSE, Geometry

__all__ = ["CrossingAnalyzer"]

def _gradient(p) -> list:
    """The majorants of the derivatives of p in the pose (the first variables of its
    context, in the order of POSE)."""
    m = Majorant(p)
    return [m.derivative(i) for i in range(len(POSE))]


def _hessian(p) -> list:
    """The symmetric matrix of second derivatives (one object per unordered pair of variables,
    so that an enclosure computed for (a, b) serves (b, a))."""
    first = _gradient(p)
    H = [[None] * 4 for _ in range(4)]
    for i in range(4):
        for j in range(i, 4):
            H[i][j] = H[j][i] = first[i].derivative(j)
    return H


class CrossingAnalyzer:
    """Decides, per DV solution box, the change of the count across it (+2, -2, 0 or None).

    It reads only ``g.equations``, which do not depend on sigma when b3y is irrational: one
    analyzer (and its majorants) then serves the boxes of both platform orientations."""

    def __init__(self, g: Geometry, vanishing: tuple[int, ...]):
        self.g, self.vanishing = g, vanishing

    @cached_property
    def _polys(self):
        eq = self.g.equations
        out = {"E": [_gradient(e) for e in eq.E], "J": _gradient(eq.J), "HJ": _hessian(eq.J)}
        for k in self.vanishing:
            out[k] = (_gradient(eq.M[k]), _hessian(eq.M[k]))
        return out

    @cached_property
    def _top(self) -> int:
        """A power of K no majorant exceeds (derivatives have lower degree than J, M_k)."""
        eq = self.g.equations
        return max(p.total_degree() for p in (eq.J, *eq.M))

    def _point(self, box):
        centre = [(lo + hi) / 2 for lo, hi in zip(box.lo, box.hi)]
        return box_point(centre, max((hi - lo) / 2 for lo, hi in zip(box.lo, box.hi)), self._top)

    def change(self, box) -> int | None:
        """+2 / -2 when the count certainly rises / falls by 2 across this DV point, else None."""
        with arb_precision(PRECISION["crossing"]):
            pt = self._point(box)
            for k in self.vanishing:
                result = self._change_with(k, pt)
                if result is not None:
                    return result
            return None

    def _change_with(self, k: int, pt) -> int | None:
        P = self._polys
        enc = lambda m: m.enclose(pt)  # noqa: E731
        e_rows = [[enc(m) for m in P["E"][i]] for i in range(4) if i != k]
        if not any(excludes_zero(d) for d in minors(e_rows)):
            return None  # cannot show C = Gamma_k near p*
        grad_m, hess_m = P[k]
        rows = [[enc(m) for m in P["E"][3]], [enc(m) for m in P["J"]], [enc(m) for m in grad_m]]
        T = minors(rows)
        cols = next((j for j in range(4) if excludes_zero(T[j])), None)
        if cols is None:
            return None  # Gamma_k not certified smooth: possibly a singular point of C
        # Lagrange multipliers: grad r = sum_i lambda_i rows[i], solved on the 3 columns != cols
        keep = [i for i in range(4) if i != cols]
        x, y = (flint.arb(c) for c in pt.centre[:2])
        grad_r = [2 * x, 2 * y, flint.arb(0), flint.arb(0)]
        A = [[rows[i][j] for i in range(3)] for j in keep]  # A lambda = grad_r[keep]
        det = det3(A)
        lam = []
        for i in range(3):
            Ai = [[grad_r[j] if c == i else A[r][c] for c in range(3)] for r, j in enumerate(keep)]
            lam.append(det3(Ai) / det)
        H_e4 = [[flint.arb(2) if a == b and a >= 2 else flint.arb(0) for b in range(4)] for a in range(4)]
        H_r = [[flint.arb(2) if a == b and a < 2 else flint.arb(0) for b in range(4)] for a in range(4)]
        H_j = [[enc(m) for m in row] for row in P["HJ"]]
        H_m = [[enc(m) for m in row] for row in hess_m]
        H = [[H_r[a][b] - lam[0] * H_e4[a][b] - lam[1] * H_j[a][b] - lam[2] * H_m[a][b]
              for b in range(4)] for a in range(4)]
        q = sum((T[a] * H[a][b] * T[b] for a in range(4) for b in range(4)), flint.arb(0))
        if q > 0:
            return 2
        if q < 0:
            return -2
        return None
