"""The two branches of the singular curve at a cusp of a slice, traced in floats (steering
only): from the cusp's pose, the curve det J = 0 of the slice's torus is followed both ways
and mapped to the (rho2, rho3) plane, where it leaves the cusp along one tangent.  At a
distance r from the cusp the branches are at two angles; the cusp region (three local modes
instead of one) is the narrow sector between them, of angular width ~ sqrt(r) (the local model
u^3 + e u + f, docs/design.md section 10).  A loop around the cusp starts on that sector's
bisector (``CuspBranches.region``)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .torus import SliceTorus, torus_point

__all__ = ["CuspBranches", "trace_branches"]


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


@dataclass(frozen=True)
class CuspBranches:
    """The branches at the cusp ``centre`` (rho2, rho3): for each, the images of its traced
    points (rho2, rho3), from the cusp on, as far as its distance from the cusp grows
    (``reach``: the smallest of the two distances reached)."""
    centre: tuple[float, float]
    branches: tuple[np.ndarray, np.ndarray]
    reach: float

    def points(self, r: float) -> tuple[np.ndarray, np.ndarray] | None:
        """The points of the two branches at distance r from the cusp, or None beyond
        ``reach``."""
        if not 0 < r <= self.reach:
            return None
        out = []
        for pts in self.branches:
            dist = np.hypot(pts[:, 0] - self.centre[0], pts[:, 1] - self.centre[1])
            i = int(np.argmax(dist >= r))
            w = (r - dist[i - 1]) / (dist[i] - dist[i - 1]) if i > 0 else 1.0
            out.append(pts[i - 1] + w * (pts[i] - pts[i - 1]) if i > 0 else pts[i])
        return out[0], out[1]

    def angles(self, r: float) -> tuple[float, float] | None:
        """The directions from the cusp of the two branches at distance r, or None beyond
        ``reach``."""
        pts = self.points(r)
        if pts is None:
            return None
        return tuple(math.atan2(p[1] - self.centre[1], p[0] - self.centre[0]) for p in pts)

    def region(self, r: float) -> tuple[float, float] | None:
        """(bisector, width): the direction from the cusp into the cusp region at distance r
        and the region's angular width there, or None beyond ``reach``."""
        a = self.angles(r)
        if a is None:
            return None
        delta = _wrap(a[1] - a[0])
        return _wrap(a[0] + delta / 2), abs(delta)


def trace_branches(g, rho1, cusp, reach: float, *, max_steps: int = 3000,
                   _torus: SliceTorus | None = None) -> CuspBranches:
    """Trace both branches of det J = 0 from the pose of ``cusp`` (a ``CuspPoint``) until
    their image is ``reach`` away from the cusp in the (rho2, rho3) plane, or stops moving
    away from it.  Steps adapt so that each image step is at most a fifth of the distance
    from the cusp (the image moves ~ the square of the torus step there)."""
    torus = _torus or SliceTorus(g, rho1)
    c = np.array([cusp.rho2, cusp.rho3])
    p0 = torus.project(torus_point((cusp.B1x, cusp.B1y, cusp.alpha_x, cusp.alpha_y)))
    if p0 is None:
        return CuspBranches((float(c[0]), float(c[1])), (c[None], c[None]), 0.0)
    branches, reached = [], []
    for sign in (1.0, -1.0):
        gr = torus.gradient(p0)
        t = sign * np.array([-gr[1], gr[0]]) / np.linalg.norm(gr)
        p, h, best = p0, 1e-4, 0.0
        pts = [c]
        for _ in range(max_steps):
            q = torus.project(p + h * t)
            if q is None:
                h /= 2
                if h < 1e-10:
                    break
                continue
            img = torus.joint_at(*q)
            dist = float(np.hypot(*(img - c)))
            step = float(np.hypot(*(img - pts[-1])))
            if step > 0.2 * max(dist, 1e-12) and h > 1e-9 and len(pts) > 1:
                h /= 2
                continue
            if dist < best:
                break                   # the branch turns back: its reach ends here
            gr = torus.gradient(q)
            tn = np.array([-gr[1], gr[0]]) / np.linalg.norm(gr)
            t = tn if tn @ t > 0 else -tn
            p, best = q, dist
            pts.append(img)
            if dist >= reach:
                break
            if step < 0.05 * dist:
                h = min(2 * h, 0.05)
        branches.append(np.array(pts))
        reached.append(best)
    return CuspBranches((float(c[0]), float(c[1])), tuple(branches), float(min(reached)))
