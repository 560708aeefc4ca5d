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

__all__ = ["preconditioner", "krawczyk", "inside", "affine_matrix", "preconditioned",
           "krawczyk_affine"]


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


def affine_matrix(A0, dA, U) -> flint.arb_mat:
    """The interval matrix A0 + sum_k U_k dA_k: an enclosure of {A0 + sum_k u_k dA_k : u in U}
    (``dA``: n point or ball matrices, ``U``: n balls)."""
    A = _mat(A0)
    for Uk, D in zip(U, dA):
        A = A + _mat(D) * _arb(Uk)
    return A


def preconditioned(Y, A0, dA, U) -> flint.arb_mat:
    """I - Y (A0 + sum_k U_k dA_k), with the point products Y dA_k formed before the balls
    U_k multiply them: the rows of Y that are large (a weak direction of A0) then meet the
    cancellations inside Y dA_k, which an interval matrix A0 + sum_k U_k dA_k has lost."""
    Y = _mat(Y)
    n = Y.nrows()
    G = flint.arb_mat([[1 if i == j else 0 for j in range(n)] for i in range(n)]) - Y * _mat(A0)
    for Uk, D in zip(U, dA):
        G = G - (Y * _mat(D)) * _arb(Uk)
    return G


def krawczyk_affine(f_centre, A0, dA, U, *, Y=None, params=(), moving=()):
    """The Krawczyk image of a parallelepiped, in its coordinates: ``(K, Y)``, or None when no
    preconditioner exists.

    For the box X = m + V U (V the matrix of the box axes, U a box of coordinates u around 0)
    and a system whose matrix over X, in the frame, is affine in u: A(u) = A0 + sum_k u_k dA_k
    (for a quadratic F, the slope F'(m + V u / 2) V: A0 = F'(m) V and dA_k = L(V e_k) V / 2,
    L the linear part of F').  ``moving``: pairs (D, t) of parameter balls t entering the
    matrix as t D (a centre that moves with the parameters).  The operator is

        K = -Y F(m) - sum (Y v) tau + (I - Y A0 - sum_k U_k (Y dA_k) - sum t (Y D)) U,

    the preconditioner applied to each point matrix before any ball multiplies it
    (``preconditioned``), never through the axis hull of X: a thin parallelepiped stays thin
    and an ill-conditioned A0 does not blow the image up.  It holds the Krawczyk operator of
    ``krawczyk`` for G(u) = F(m + V u) on U, for every value of the parameters, so its
    conclusions (module docstring) hold.  ``Y`` defaults to the preconditioner of A0 (the
    inverse Jacobian at the centre, in the frame); ``f_centre`` holds F(m) and ``params`` are
    as in ``krawczyk``."""
    if Y is None:
        Y = preconditioner(A0)
        if Y is None:
            return None
    Y = _mat(Y)
    G = preconditioned(Y, A0, [D for D, _ in moving] + list(dA), [t for _, t in moving] + list(U))
    col = lambda v: flint.arb_mat([[_arb(x)] for x in v])  # noqa: E731
    K = G * col(U) - Y * col(f_centre)
    for v, tau in params:
        K = K - (Y * col(v)) * _arb(tau)
    return [K[i, 0] for i in range(len(U))], Y
