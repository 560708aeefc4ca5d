"""The Krawczyk operator: a box that provably holds exactly one solution of a square system.

For F: R^n -> R^n, a box X with a point m in it, a point matrix Y (a preconditioner, close to
F'(m)^-1) and an interval matrix A holding F'(X) (or the slope of F between m and X):

    K(X) = m - Y F(m) + (I - Y A) (X - m).

If K(X) lies in the interior of X, X holds exactly one zero of F and F' is regular on X
(Krawczyk 1969, Moore 1977; with a slope matrix, at least one zero, and every zero of X lies in
K(X)).  Boxes may be parallelepipeds: for X = m + V U (U a box of coordinates u), pass A V as
the matrix and U as ``offset``; K is then in the coordinates u.  A family of systems F(x; tau)
= F(x) + sum_k v_k tau_k with scalar balls tau_k (leg lengths along a path) is covered at once
with ``params``: the terms -(Y v_k) tau_k are added after the products, which keeps them tight.

Everything is arb ball arithmetic (``flint.arb_mat``); the callers build F(m) and A rigorously
(exact values and majorants, ``cuspcore.arith.enclosure``, or balls).
"""
from __future__ import annotations

import flint

from .balls import ball

__all__ = ["preconditioner", "krawczyk", "inside"]


def _arb(v) -> flint.arb:
    return v if isinstance(v, flint.arb) else ball(v)


def _mat(rows) -> flint.arb_mat:
    return rows if isinstance(rows, flint.arb_mat) else flint.arb_mat(
        [[_arb(v) for v in row] for row in rows])


def preconditioner(A) -> flint.arb_mat | None:
    """The exact point matrix of the midpoints of inverse(midpoint of A), or None when the
    midpoint matrix is singular."""
    A = _mat(A)
    n = A.nrows()
    mid = flint.arb_mat(n, n, [A[i, j].mid() for i in range(n) for j in range(n)])
    try:
        inv = mid.inv()
    except ZeroDivisionError:
        return None
    return flint.arb_mat(n, n, [inv[i, j].mid() for i in range(n) for j in range(n)])


def krawczyk(centre, f_centre, A, offset, *, Y=None, params=()):
    """The balls K_i of the Krawczyk image (module docstring), and Y: ``(K, Y)``, or None when
    no preconditioner exists.  ``centre``: m (exact rationals or balls; for a parallelepiped,
    its coordinates, usually zeros); ``f_centre``: balls holding F(m); ``A``: the n x n
    interval matrix; ``offset``: the balls X - m (or U); ``params``: pairs (v, tau)."""
    A = _mat(A)
    n = A.nrows()
    if Y is None:
        Y = preconditioner(A)
        if Y is None:
            return None
    Y = _mat(Y)
    eye = flint.arb_mat([[1 if i == j else 0 for j in range(n)] for i in range(n)])
    col = lambda v: flint.arb_mat([[_arb(x)] for x in v])  # noqa: E731
    K = col(centre) - Y * col(f_centre) + (eye - Y * A) * col(offset)
    for v, tau in params:
        K = K - (Y * col(v)) * _arb(tau)
    return [K[i, 0] for i in range(n)], Y


def inside(K, lo, hi) -> bool:
    """Every ball K_i strictly inside ]lo_i, hi_i[ (balls or exact bounds)."""
    return all(k.lower() > _arb(a) and k.upper() < _arb(b) for k, a, b in zip(K, lo, hi))
