"""Float pictures of the paper's curves, for display only: the singular curve of a slice and
the cusp curve in joint space.  Nothing here decides a count; every point drawn is checked
against, or seeded by, certified results of ``cusp`` and ``discriminant``.

* Singular curve of the slice rho1 = V: B1 = V (cos theta, sin theta) and the orientation alpha
  parametrize the torus of poses with E1 = V^2, E4 = 0; the slice's singular configurations are
  the zero set of J on that torus.  It is contoured on a grid, every vertex is projected onto
  J = 0 by Newton steps, the contour is refined near each certified cusp (there the image in the
  (rho2, rho3) plane has a cusp, which a coarse polyline would cut off), and each point is
  mapped through the inverse kinematics rho2 = sqrt(E2), rho3 = sqrt(E3).
* Cusp curve C = {E4, J, M_1..M_4} (a curve in pose space): traced by a predictor-corrector
  continuation seeded by the certified cusps of one slice per interval of the DV (every compact
  component of C spans at least one whole interval, so it meets one of these slices), then
  mapped to (rho1, rho2, rho3).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..arith.floats import FloatPolynomials
from ..model import Coefficients, Geometry, legs

__all__ = ["float_polynomials", "SliceCurve", "singular_curve", "CuspCurve", "trace_cusp_curve",
           "joint_coordinates"]


def float_polynomials(g: Geometry, polys) -> FloatPolynomials:
    """Polynomials of Q[x, y, c, s, b] with b = b3y substituted, evaluated in floats: display
    only (b3y is rounded to a double, which moves the curves by ~1e-15 relative)."""
    return FloatPolynomials(polys, fixed={"b": g.sigma * math.sqrt(float(g.beta))})


def joint_coordinates(g: Geometry, X) -> np.ndarray:
    """(rho1, rho2, rho3) of the poses X = (x, y, c, s) (shape (..., 4)), in floats."""
    X = np.asarray(X, dtype=float)
    E = legs(tuple(np.moveaxis(X, -1, 0)), Coefficients.of(g, float))
    return np.sqrt(np.stack(E[:3], axis=-1))


# -- the singular curve of one slice -----------------------------------------------------------

@dataclass(frozen=True)
class SliceCurve:
    """The singular curve of the slice rho1 = V as polylines: for each, the torus coordinates
    (theta, alpha) of its points (radians, not wrapped) and their images (rho2, rho3)."""
    rho1: float
    torus: tuple[np.ndarray, ...]     # each (n, 2): theta, alpha
    joint: tuple[np.ndarray, ...]     # each (n, 2): rho2, rho3


class _SliceJ:
    """J and its gradient on the torus of the slice rho1 = V, as functions of (theta, alpha)."""

    def __init__(self, g: Geometry, V: float):
        eq = g.equations
        self.V = V
        self.polys = float_polynomials(g, [eq.J, *(eq.J.derivative(v) for v in "xycs")]).evaluate

    def pose(self, theta, alpha):
        return np.stack([self.V * np.cos(theta), self.V * np.sin(theta),
                         np.cos(alpha), np.sin(alpha)], axis=-1)

    def value(self, theta, alpha):
        return self.polys(self.pose(theta, alpha))[..., 0]

    def newton(self, pts: np.ndarray, steps: int = 4) -> np.ndarray:
        """Points (theta, alpha) moved onto J = 0 along the gradient (J is a smooth function of
        the torus; near a contour the steps are small and quadratically convergent)."""
        pts = pts.copy()
        for _ in range(steps):
            X = self.pose(pts[:, 0], pts[:, 1])
            vals = self.polys(X)
            x, y, c, s = X.T
            gt = -y * vals[:, 1] + x * vals[:, 2]
            ga = -s * vals[:, 3] + c * vals[:, 4]
            n2 = gt * gt + ga * ga
            ok = n2 > 0
            step = np.where(ok, vals[:, 0] / np.where(ok, n2, 1.0), 0.0)
            pts[:, 0] -= step * gt
            pts[:, 1] -= step * ga
        return pts


def _torus_distance(a: np.ndarray, b) -> np.ndarray:
    d = np.abs(a - np.asarray(b))
    d = np.minimum(d % (2 * np.pi), (-d) % (2 * np.pi))
    return np.hypot(d[..., 0], d[..., 1])


def _refine_near(line: np.ndarray, centers: list, radius: float, factor: int) -> np.ndarray:
    """The polyline with every segment that comes within ``radius`` of a center subdivided
    into ``factor`` pieces."""
    if not centers or len(line) < 2:
        return line
    near = np.zeros(len(line), dtype=bool)
    for c in centers:
        near |= _torus_distance(line, c) < radius
    seg = near[:-1] | near[1:]
    if not seg.any():
        return line
    out = [line[:1]]
    t = np.linspace(0, 1, factor + 1)[1:, None]
    for i in range(len(line) - 1):
        if seg[i]:
            out.append(line[i] + t * (line[i + 1] - line[i]))
        else:
            out.append(line[i + 1:i + 2])
    return np.concatenate(out)


def singular_curve(g: Geometry, rho1, cusp_points=(), *, grid: int = 360,
                   refine: int = 64) -> SliceCurve:
    """The singular curve of the slice rho1 (display only).

    ``cusp_points`` (``CuspPoint`` objects of this slice, certified) say where to refine: the
    segments within 3 grid cells of a cusp's (theta, alpha) are subdivided ``refine`` times and
    projected onto J = 0, so that the drawn curve passes within ~(2 pi / grid / refine)^2 of
    each cusp, far below a marker's size.  Contouring uses contourpy (matplotlib's engine)."""
    import contourpy
    V = float(rho1)
    sj = _SliceJ(g, V)
    t = np.linspace(0.0, 2 * np.pi, grid + 1)         # periodic: the last row repeats the first
    T, A = np.meshgrid(t, t, indexing="xy")           # T varies along columns (theta = x axis)
    Z = sj.value(T, A)
    gen = contourpy.contour_generator(t, t, Z, line_type=contourpy.LineType.Separate)
    centers = [(math.atan2(p.B1y, p.B1x), math.atan2(p.alpha_y, p.alpha_x)) for p in cusp_points]
    torus, joint = [], []
    h = 2 * np.pi / grid
    for line in gen.lines(0.0):
        line = np.asarray(line, dtype=float)
        if len(line) < 2:
            continue
        line = sj.newton(_refine_near(line, centers, 3 * h, refine))
        torus.append(line)
        joint.append(joint_coordinates(g, sj.pose(line[:, 0], line[:, 1]))[:, 1:])
    return SliceCurve(V, tuple(torus), tuple(joint))


# -- the cusp curve in joint space ---------------------------------------------------------------

@dataclass(frozen=True)
class CuspCurve:
    """The traced cusp curve: polylines in pose space (x, y, c, s) and in joint space
    (rho1, rho2, rho3), cut at ``rho1_max``."""
    pose: tuple[np.ndarray, ...]
    joint: tuple[np.ndarray, ...]
    rho1_max: float

    def crossings(self, v: float) -> np.ndarray:
        """(rho2, rho3) where the traced curve crosses the slice rho1 = v (linear interpolation
        on each segment): the float picture of that slice's cusps."""
        out = []
        for line in self.joint:
            r = line[:, 0] - v
            idx = np.nonzero((r[:-1] < 0) != (r[1:] < 0))[0]
            for i in idx:
                w = r[i] / (r[i] - r[i + 1])
                out.append(line[i, 1:] + w * (line[i + 1, 1:] - line[i, 1:]))
        return np.array(out).reshape(-1, 2)


class _CuspSystem:
    """E4, J, M_1..M_4 and their gradients in scaled coordinates u = (x/L, y/L, c, s)."""

    def __init__(self, g: Geometry):
        eq = g.equations
        polys = [eq.E[3], eq.J, *eq.M]
        self.L = float(max(g.A2x, abs(g.A3x), abs(g.A3y), g.d1, g.d2, g.d3))
        self.f = float_polynomials(g, polys + [p.derivative(v) for p in polys for v in "xycs"]).evaluate
        self.n = len(polys)
        # row scales: every equation is divided by its typical size in scaled coordinates
        probe = np.random.default_rng(0).normal(size=(64, 4))
        probe[:, :2] *= self.L
        self.scale = 1.0 / np.maximum(np.abs(self.f(probe)[:, :self.n]).mean(axis=0), 1e-300)

    def pose(self, u):
        return np.array([u[0] * self.L, u[1] * self.L, u[2], u[3]])

    def __call__(self, u):
        vals = self.f(self.pose(u))
        F = vals[:self.n] * self.scale
        D = vals[self.n:].reshape(self.n, 4) * self.scale[:, None]
        D[:, :2] *= self.L
        return F, D


def _tangent(D, previous=None):
    t = np.linalg.svd(D)[2][-1]
    if previous is not None and t @ previous < 0:
        t = -t
    return t


def _correct(system, u, t, iterations: int = 6):
    """Newton (least squares) onto C within the hyperplane through u orthogonal to t."""
    u0 = u.copy()
    for _ in range(iterations):
        F, D = system(u)
        A = np.vstack([D, t])
        rhs = -np.concatenate([F, [t @ (u - u0)]])
        du = np.linalg.lstsq(A, rhs, rcond=None)[0]
        u = u + du
        if np.linalg.norm(du) < 1e-12:
            F, D = system(u)
            return u, D, np.linalg.norm(F) < 1e-8
    F, D = system(u)
    return u, D, np.linalg.norm(F) < 1e-8


def _trace(system, u, t, rho1_max: float, dv=None, *, h_max=0.02, h_min=1e-9,
           max_steps=50000):
    """Points along C from u in the direction t until the loop closes, rho1 exceeds rho1_max,
    or the step collapses.  Returns (points, closed).  Steps shrink geometrically towards the
    poses ``dv`` (the DV points), so that folds of rho1 only 1e-8 apart are resolved."""
    pts, start, t_start, h = [u], u.copy(), t.copy(), h_max / 4
    dv = np.empty((0, 4)) if dv is None else dv
    for step in range(max_steps):
        if len(dv):
            h = min(h, max(1e-8, 0.2 * float(np.min(np.linalg.norm(dv - u, axis=1)))))
        cand, D, ok = _correct(system, u + h * t, t)
        t_new = _tangent(D, t) if ok else None
        if not ok or np.linalg.norm(cand - u) > 2 * h or t_new @ t < 0.98:
            h /= 2
            if h < h_min:
                return np.array(pts), False
            continue
        if (len(pts) > 10 and np.linalg.norm(u - start) < 2 * h and t_new @ t_start > 0
                and _polyline_distance(start, np.array([u, cand])) < 0.05 * h):
            pts.append(start)
            return np.array(pts), True
        u, t = cand, t_new
        pts.append(u)
        if math.hypot(u[0], u[1]) * system.L > rho1_max:
            return np.array(pts), False
        h = min(h * 1.5, h_max)
    return np.array(pts), False


def _polyline_distance(p: np.ndarray, line: np.ndarray) -> float:
    """Distance from the point p to the polyline (its segments), in any dimension."""
    if len(line) == 1:
        return float(np.linalg.norm(line[0] - p))
    a, ab = line[:-1], np.diff(line, axis=0)
    t = np.clip(((p - a) * ab).sum(axis=1) / np.maximum((ab * ab).sum(axis=1), 1e-300), 0, 1)
    return float(np.min(np.linalg.norm(a + t[:, None] * ab - p, axis=1)))


def trace_cusp_curve(g: Geometry, seeds, rho1_max: float, dv_poses=(), *,
                     h_max: float = 0.02) -> CuspCurve:
    """The cusp curve traced numerically from ``seeds`` (certified ``CuspPoint`` objects), up
    to rho1 = rho1_max (display only).  A seed already on a traced branch starts nothing.
    ``dv_poses``: poses (x, y, c, s) of the DV points, where the steps are refined."""
    system = _CuspSystem(g)
    dv = np.array([[x / system.L, y / system.L, c, s] for x, y, c, s in dv_poses]).reshape(-1, 4)
    lines: list[np.ndarray] = []
    for p in seeds:
        u = np.array([p.B1x / system.L, p.B1y / system.L, p.alpha_x, p.alpha_y])
        if lines and min(_polyline_distance(u, line) for line in lines) < 0.1 * h_max:
            continue
        F, D = system(u)
        t = _tangent(D)
        u, D, ok = _correct(system, u, t)
        if not ok:
            continue
        t = _tangent(D)
        forward, closed = _trace(system, u, t, rho1_max, dv, h_max=h_max)
        if closed:
            line = forward
        else:
            backward, _ = _trace(system, u, -t, rho1_max, dv, h_max=h_max)
            line = np.concatenate([backward[::-1], forward[1:]])
        lines.append(line)
    poses = tuple(np.column_stack([line[:, 0] * system.L, line[:, 1] * system.L, line[:, 2:]])
                  for line in lines)
    return CuspCurve(poses, tuple(joint_coordinates(g, X) for X in poses), float(rho1_max))
