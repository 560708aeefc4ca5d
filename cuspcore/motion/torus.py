"""The torus of poses of a slice, in floats (steering only): B1 = rho1 (cos theta, sin theta)
and the orientation alpha parametrize the poses with E1 = rho1^2 and E4 = 0; on it, det J (the
slice's singular configurations are its zero set, docs/design.md section 2) and the leg lengths
rho2 = sqrt(E2), rho3 = sqrt(E3).  The equations are ``cuspcore.model``'s, in numpy arrays."""
from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

from ..model import Coefficients, Geometry, determinant, leg_jacobian, legs

__all__ = ["SliceTorus", "torus_point", "aspects"]


def torus_point(X) -> np.ndarray:
    """(theta, alpha) of the pose X = (x, y, c, s)."""
    x, y, c, s = (float(v) for v in X)
    return np.array([math.atan2(y, x), math.atan2(s, c)])


class SliceTorus:
    """det J and the leg lengths as functions of (theta, alpha) on the slice rho1 (floats)."""

    def __init__(self, g: Geometry, rho1: Fraction):
        self.g, self.V = g, float(rho1)
        self.k = Coefficients.of(g, float)

    def pose(self, theta, alpha) -> np.ndarray:
        theta, alpha = np.asarray(theta, dtype=float), np.asarray(alpha, dtype=float)
        return np.stack([self.V * np.cos(theta), self.V * np.sin(theta), np.cos(alpha),
                         np.sin(alpha)], axis=-1)

    def det(self, theta, alpha) -> np.ndarray:
        """det J at the poses (theta, alpha) (arrays of any one shape)."""
        X = np.moveaxis(self.pose(theta, alpha), -1, 0)
        rows = leg_jacobian(tuple(X), self.k)
        M = np.stack([np.stack([np.broadcast_to(v, X[0].shape) for v in row], axis=-1)
                      for row in rows], axis=-2)
        return np.linalg.det(M)

    def det_at(self, t: float, a: float) -> float:
        """det J at the one point (t, a) (plain floats: faster than numpy for one 4x4)."""
        X = (self.V * math.cos(t), self.V * math.sin(t), math.cos(a), math.sin(a))
        return determinant([list(row) for row in leg_jacobian(X, self.k)])

    def gradient(self, p, h: float = 1e-7) -> np.ndarray:
        """d det J / d(theta, alpha) at the point p (central differences)."""
        t, a = float(p[0]), float(p[1])
        f = self.det_at
        return np.array([(f(t + h, a) - f(t - h, a)) / (2 * h),
                         (f(t, a + h) - f(t, a - h)) / (2 * h)])

    def project(self, p, steps: int = 8) -> np.ndarray | None:
        """The point p moved onto det J = 0 along the gradient (Newton), or None."""
        p = np.array(p, dtype=float)
        for _ in range(steps):
            gr = self.gradient(p)
            n2 = float(gr @ gr)
            if not n2 > 0:
                return None
            step = self.det_at(*p) / n2 * gr
            p = p - step
            if float(np.abs(step).max()) < 1e-14:
                return p
        return None

    def joint_at(self, t: float, a: float) -> np.ndarray:
        """(rho2, rho3) at the one point (t, a)."""
        X = (self.V * math.cos(t), self.V * math.sin(t), math.cos(a), math.sin(a))
        E = legs(X, self.k)
        return np.array([math.sqrt(E[1]), math.sqrt(E[2])])

    def joints(self, theta, alpha) -> np.ndarray:
        """(rho2, rho3) of the poses (theta, alpha): shape (..., 2)."""
        X = np.moveaxis(self.pose(theta, alpha), -1, 0)
        E = legs(tuple(X), self.k)
        return np.sqrt(np.stack(E[1:3], axis=-1))


def aspects(torus: SliceTorus, poses, *, n: int = 256) -> list[int | None]:
    """The float aspect of each pose (x, y, c, s): the label of its connected component of
    det J != 0 on an n x n grid of the torus (4-connected, wrapping around), or None when the
    pose's cell has not the sign of det J at the pose (the curve passes closer than a cell).
    Steering and explanations only: thin features of the curve can be missed."""
    from scipy import ndimage
    t = np.linspace(0, 2 * math.pi, n, endpoint=False)
    T, A = np.meshgrid(t, t, indexing="ij")          # [i, j]: theta_i, alpha_j
    positive = torus.det(T, A) > 0
    labels = np.zeros((n, n), dtype=int)
    count = 0
    for mask in (positive, ~positive):
        lab, k = ndimage.label(mask)
        labels[mask] = lab[mask] + count
        count += k
    parent = list(range(count + 1))

    def find(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a
    # the torus wraps: the first and last rows (columns) are neighbours
    for first, last, sf, sl in ((labels[0], labels[-1], positive[0], positive[-1]),
                                (labels[:, 0], labels[:, -1], positive[:, 0], positive[:, -1])):
        for u, v, a, b in zip(first, last, sf, sl):
            if a == b:
                parent[find(int(u))] = find(int(v))
    out = []
    for X in poses:
        th, al = torus_point(X)
        i = int(round(th % (2 * math.pi) / (2 * math.pi) * n)) % n
        j = int(round(al % (2 * math.pi) / (2 * math.pi) * n)) % n
        sign = torus.det_at(th, al) > 0
        out.append(find(int(labels[i, j])) if bool(positive[i, j]) == sign else None)
    return out
