"""The local DV system of one DV point, in floats: which minor k describes the point, and its
polished position (steering only; what is certified is in ``cuspcore.family.events``).

At a DV point the critical set is, locally, the regular solution of G_k = (E4, J, M_k, D_k, BX,
B) in Z = (x, y, c, s, b, b3x) at fixed t (docs/design.md section 9), for a minor k whose rows
{dE_i : i != k} are independent there.
"""
from __future__ import annotations

import numpy as np

from ..analysis.discriminant import DVSolutions
from ..arith.floats import newton
from ..model import Geometry
from .system import SegmentSystem

__all__ = ["polish", "chord", "choose_minor", "box_points", "scaled_det_sign"]


def polish(fs, z, t, iters: int = 8, tol: float = 1e-9):
    """Newton on G_k(Z; t) = 0 in Z (6 floats) at fixed t: (Z, iterations, G_Z) or None."""
    out = newton(lambda u: _split(fs([*u, t])), z, iters=iters, tol=tol)
    if out is None:
        return None
    z, it = out
    return z, it, fs([*z, t])[1]


def chord(fs, A, z, t, iters: int = 8, tol: float = 1e-9):
    """Chord Newton (the fixed matrix A ~ G_Z) on G_k(Z; t) = 0: (Z, iterations) or None."""
    return newton(None, z, matrix=A, residual=lambda u: fs.values([*u, t]), iters=iters, tol=tol)


def _split(fJ):
    f, J = fJ
    return f, J[:, :6]


def scaled_det_sign(A) -> float:
    """det of A with its rows normalised (a sign and a size, for fold detection)."""
    n = np.linalg.norm(A, axis=1)
    return float(np.linalg.det(A / n[:, None]))


def _rows_independent(seg: SegmentSystem, z, t, k: int, tol: float = 1e-8) -> bool:
    vals, _ = seg.rows_float([*z, t])
    R = vals.reshape(4, 4)[[i for i in range(4) if i != k]]
    R = R / np.linalg.norm(R, axis=1)[:, None]
    best = max(abs(np.linalg.det(np.delete(R, j, axis=1))) for j in range(4))
    return best > tol


def choose_minor(seg: SegmentSystem, z0, t, order=(0, 1, 2, 3)):
    """(k, polished Z) for a DV point near z0: the first k (in ``order``: the DV system's
    vanishing minors first, as the crossings choose) whose rows {dE_i : i != k} are independent
    and whose G_k is regular (row-scaled condition number < 1e13) at a Newton limit within
    1e-6 of z0.  None when no k works."""
    z0 = np.asarray(z0, dtype=float)
    for k in dict.fromkeys((*order, 0, 1, 2, 3)):
        res = polish(seg.floats(k), z0, t)
        if res is None:
            continue
        z, _, J = res
        if np.max(np.abs(z - z0)) > 1e-6 * (1 + np.max(np.abs(z0))):
            continue
        A = J[:, :6]
        A = A / np.linalg.norm(A, axis=1)[:, None]
        if np.linalg.cond(A) > 1e13 or not _rows_independent(seg, z, t, k):
            continue
        return k, z
    return None


def box_points(g: Geometry, dv: DVSolutions):
    """(index of the DV point, float Z = (x, y, c, s, b, b3x)) of every DV solution box."""
    out = []
    for n, boxes in enumerate(dv.boxes):
        for box in boxes:
            mid = [float((lo + hi) / 2) for lo, hi in zip(box.lo, box.hi)]
            out.append((n, np.array(mid[:5] + [float(g.b3x)])))
    return out
