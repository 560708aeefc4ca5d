"""The events of a plane of designs, as curves: where two DV points swap or fold while two design
parameters move.

A plane is p(t, u) = p0 + t dx + u dy, (t, u) in [0, 1]^2 (a map's frame: t along its x axis,
u along its y axis).  With both parameters free, the swap system of
``cuspcore.family.events`` (11 equations) has 12 unknowns (X_i, X_j, b, b3x, t, u) and the fold
system (7 equations) 8 (X, b, b3x, t, u): their solutions are curves of the plane, the
boundaries where a map's count can change.  ``trace_curve`` follows one of them from a point in
floats (pseudo-arclength predictor-corrector) and returns the points where it crosses the
lattice lines t = t_i and u = u_j it is given: each such point is an event of the family along
that line, which ``certify_crossing`` proves with the Krawczyk test of the line's own event
system (``certify_swap`` / ``certify_fold`` on ``PlaneSystem.line``), an exact enclosure of the
crossing on the line.  Along a swap curve it also returns the junctions where the curve touches
a fold curve (one of the two DV points at its fold: the pair that point belongs to is born or
dies there, and the swap's curve turns back, tangent to the fold's, instead of crossing it); a
map's polygons need both curves to pass through that point, or the faces on either side of the
apex join; ``certify_junction`` proves one (the swap system in the plane with that point's
det F_X: 12 x 12).  Floats only steer: between two certified crossings the curve is what the
tracking followed, not a proof; what ends a curve (the frame, a fold, a stall) is said.
"""
from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass
from fractions import Fraction
from functools import cached_property

import flint
import numpy as np

from ..arith.balls import fmpq as _q
from ..arith.floats import FloatPolynomials
from ..model import Coefficients, Geometry, cusp_determinants, dv_determinant, legs
from .events import (EventCertificate, SwapSystem, certify_fold, certify_swap, certify_system,
                     fold_det, fold_float_eval, fold_gradient)
from .system import PARAMS, ExactLocal, SegmentSystem, design_vector, gradient

__all__ = ["PLANE_VARIABLES", "PlaneSystem", "PlaneLine", "Crossing", "Junction", "Curve",
           "trace_curve", "certify_crossing", "certify_junction", "line_unknowns"]

PLANE_VARIABLES = ("x", "y", "c", "s", "b", "b3x", "t", "u")


class PlaneSystem:
    """The exact polynomials of the designs p(t, u) = p0 + t dx + u dy in
    Q[x, y, c, s, b, b3x, t, u] (the local systems G_k of ``SegmentSystem``, with two
    parameters), their float evaluators, and the lattice lines as ``SegmentSystem``."""

    def __init__(self, p0, dx, dy, sigma: int):
        self.p0 = tuple(Fraction(v) for v in p0)
        self.dx = tuple(Fraction(v) for v in dx)
        self.dy = tuple(Fraction(v) for v in dy)
        self.sigma = sigma
        ctx = flint.fmpq_mpoly_ctx.get(PLANE_VARIABLES, "degrevlex")
        x, y, c, s, b, bx, t, u = ctx.gens()
        A2x, A3x, A3y, d1, d2, d3 = (_q(a) + _q(e) * t + _q(f) * u
                                     for a, e, f in zip(self.p0, self.dx, self.dy))
        E = legs((x, y, c, s), Coefficients(A2x, A3x, A3y, d1, bx, b))
        J, M, grads = cusp_determinants(E, gradient)
        self.E, self.J, self.M = E, J, M
        self.D = tuple(dv_determinant(grads, J, M[k], gradient) for k in range(4))
        self.BX = 2 * d1 * bx - (d1 ** 2 + d3 ** 2 - d2 ** 2)
        self.B = b ** 2 + bx ** 2 - d3 ** 2
        self._float: dict[int, FloatPolynomials] = {}
        self._exact: dict[int, ExactLocal] = {}
        self._in_pose: dict[str, bool] = {}

    @classmethod
    def frame(cls, base: Geometry, x: str, x_range, y: str, y_range) -> "PlaneSystem":
        """The plane of ``base`` where ``x`` runs over ``x_range`` (t = 0 .. 1) and ``y`` over
        ``y_range`` (u = 0 .. 1), the other parameters those of ``base``."""
        if x not in PARAMS or y not in PARAMS or x == y:
            raise ValueError(f"a plane needs two distinct design parameters, got {x!r}, {y!r}")
        p0 = list(design_vector(base))
        (xlo, xhi), (ylo, yhi) = (tuple(map(Fraction, r)) for r in (x_range, y_range))
        p0[PARAMS.index(x)], p0[PARAMS.index(y)] = xlo, ylo
        dx = [Fraction(0)] * 6
        dy = [Fraction(0)] * 6
        dx[PARAMS.index(x)], dy[PARAMS.index(y)] = xhi - xlo, yhi - ylo
        return cls(p0, dx, dy, base.sigma)

    def design(self, t, u) -> tuple[Fraction, ...]:
        t, u = Fraction(t), Fraction(u)
        return tuple(a + t * e + u * f for a, e, f in zip(self.p0, self.dx, self.dy))

    def geometry(self, t, u) -> Geometry:
        """The exact design p(t, u) (validated: ``GeometryError`` when it is not a robot)."""
        return Geometry(*self.design(t, u), self.sigma)

    def local(self, k: int) -> tuple:
        return (self.E[3], self.J, self.M[k], self.D[k], self.BX, self.B)

    def floats(self, k: int) -> FloatPolynomials:
        """G_k in floats (values and the 6 x 8 Jacobian)."""
        if k not in self._float:
            self._float[k] = FloatPolynomials(self.local(k))
        return self._float[k]

    def exact(self, k: int) -> ExactLocal:
        """G_k in the 8 variables, ready for exact values and enclosures (built once)."""
        if k not in self._exact:
            self._exact[k] = ExactLocal(self, k, PLANE_VARIABLES)
        return self._exact[k]

    def line(self, axis: str, value) -> "PlaneLine | SegmentSystem":
        """The lattice line u = value (``axis`` "u": a horizontal line, its own parameter is t)
        or t = value (``axis`` "t": a vertical line, its own parameter is u), as the segment
        system of the designs along it (parameter 0 .. 1 across the frame): sharing this
        plane's polynomials (``PlaneLine``) where the fixed parameter enters only the platform
        equations BX, B (the pose polynomials are then those of the line, as large), else its
        own (``segment``: with that parameter substituted the pose polynomials are smaller,
        up to 3x fewer terms on the plane (d1, d2), and cheaper to evaluate than to share)."""
        if axis not in ("t", "u"):
            raise ValueError(f"axis: 't' or 'u', got {axis!r}")
        if self.enters_pose(axis):
            return self.segment(axis, value)
        return PlaneLine(self, axis, Fraction(value))

    def enters_pose(self, axis: str) -> bool:
        """Whether the parameter fixed on the lines ``axis`` (t on the vertical lines "t", u
        on the horizontal ones) appears in the pose polynomials E, J, M_k, D_k."""
        if axis not in self._in_pose:
            at = PLANE_VARIABLES.index("t" if axis == "t" else "u")
            self._in_pose[axis] = any(p.degrees()[at] > 0
                                      for p in (*self.E, self.J, *self.M, *self.D))
        return self._in_pose[axis]

    def segment(self, axis: str, value) -> SegmentSystem:
        """The same line as ``line``, as a ``SegmentSystem`` of its own (its polynomials built
        from its designs)."""
        value = Fraction(value)
        if axis == "u":
            return SegmentSystem(self.design(0, value), self.dx, self.sigma)
        if axis == "t":
            return SegmentSystem(self.design(value, 0), self.dy, self.sigma)
        raise ValueError(f"axis: 't' or 'u', got {axis!r}")


class PlaneLine:
    """A lattice line of a ``PlaneSystem`` as the event systems of ``cuspcore.family.events``
    see a ``SegmentSystem`` (``floats``, ``exact``, ``sigma``), made of the plane's own
    polynomials with the other parameter fixed to the line's exact value: at that value they
    are the line's polynomials (the same designs), so values are the same exactly, and the
    plane's majorants, over a box of radius 0 in that parameter, enclose the line's.  The
    lines of one plane then share one set of majorants (a line's own cost ~0.9 s)."""

    def __init__(self, plane: PlaneSystem, axis: str, value: Fraction):
        self.plane, self.axis, self.value, self.sigma = plane, axis, value, plane.sigma
        # the line's unknowns (x, y, c, s, b, b3x, own) among the plane's 8; ``fixed`` the other
        self.fixed = 7 if axis == "u" else 6
        self.columns = (0, 1, 2, 3, 4, 5, 6 if axis == "u" else 7)
        self._float: dict[int, _LineFloats] = {}
        self._exact: dict[int, _LineExact] = {}

    def floats(self, k: int) -> "_LineFloats":
        if k not in self._float:
            self._float[k] = _LineFloats(self, self.plane.floats(k))
        return self._float[k]

    def exact(self, k: int) -> "_LineExact":
        if k not in self._exact:
            self._exact[k] = _LineExact(self, self.plane.exact(k))
        return self._exact[k]

    def widen(self, z, fixed) -> list:
        """The plane's 8 coordinates of the line's 7 ``z``, ``fixed`` in the fixed one's
        place."""
        z = list(z)
        return z[:self.fixed] + [fixed] + z[self.fixed:]


class _LineFloats:
    """A plane's ``FloatPolynomials`` seen on one of its lines (values and the 6 x 7
    Jacobian)."""

    def __init__(self, line: PlaneLine, fl: FloatPolynomials):
        self.fl, self.fixed, self.value = fl, line.fixed, float(line.value)
        self.columns = list(line.columns)

    def _z(self, z):
        return np.insert(np.asarray(z, dtype=float), self.fixed, self.value)

    def __call__(self, z):
        v, J = self.fl(self._z(z))
        return v, J[:, self.columns]

    def values(self, z):
        return self.fl.values(self._z(z))


class _LineExact:
    """A plane's ``ExactLocal`` seen on one of its lines: the same majorants, derivatives in
    the line's 7 unknowns, boxes with radius 0 in the fixed parameter."""

    def __init__(self, line: PlaneLine, E: ExactLocal):
        self.line, self._E = line, E
        self.k, self.degree, self.G, self.rows = E.k, E.degree, E.G, E.rows
        self.dG = [[row[c] for c in line.columns] for row in E.dG]

    @cached_property
    def d2F(self):
        return [[[d[c] for c in self.line.columns] for d in row] for row in self._E.d2F]

    def point(self, z, rho, floats: bool = False):
        centre = self.line.widen(z, self.line.value)
        if isinstance(rho, (list, tuple)):
            return self._E.point(centre, self.line.widen(rho, 0), floats=floats)
        return self._E.point(centre, rho, fixed=self.line.fixed, floats=floats)


# -- the curve systems, in floats -----------------------------------------------------------

class _Swap(SwapSystem):
    """w = (X_i, X_j, b, b3x, t, u): the 11 equations of ``events.SwapSystem`` in the plane."""

    def __init__(self, plane: PlaneSystem, ki: int, kj: int):
        super().__init__(plane, ki, kj, params=("t", "u"))

    def __call__(self, w):
        return self.float_eval(w)

    @staticmethod
    def points(w):
        return [w[0:2], w[4:6]]

    def folds(self, w):
        """det F_X of each of the two DV points (zero where that point is at its fold)."""
        return tuple(float(np.linalg.det(f([*w[a:a + 4], *w[8:12]])[1][:4, :4]))
                     for f, a in ((self.fi, 0), (self.fj, 4)))


class _Fold:
    """w = (X, b, b3x, t, u): G_k and det F_X (its gradient by central differences of the
    float Jacobian: steering only)."""
    n = 8

    def __init__(self, plane: PlaneSystem, k: int):
        self.fl = plane.floats(k)

    def __call__(self, w):
        return fold_float_eval(self.fl, w)

    @staticmethod
    def points(w):
        return [w[0:2]]

    @staticmethod
    def folds(w):
        return ()


def _system(plane: PlaneSystem, kind: str, minors):
    if kind == "swap":
        return _Swap(plane, *minors)
    if kind == "fold":
        return _Fold(plane, *minors)
    raise ValueError(f"kind: 'swap' or 'fold', got {kind!r}")


# -- tracing --------------------------------------------------------------------------------

@dataclass(frozen=True)
class Crossing:
    """A point where a traced curve crosses the lattice line ``axis`` = ``index`` (its value
    ``value`` in [0, 1]: ``axis`` "u" a horizontal line, "t" a vertical one), with the floats
    ``w`` of the curve's unknowns there (``line_unknowns`` gives the line system's)."""
    axis: str
    index: int
    value: float
    w: tuple
    minors: tuple | None = None     # the system's there, when the curve changed (else its own)

    @property
    def tu(self) -> tuple[float, float]:
        return self.w[-2], self.w[-1]


@dataclass(frozen=True)
class Junction:
    """A point where a traced swap curve touches a fold curve: one of the swap's two DV points
    (``point`` 0: X_i, 1: X_j) is at its fold there (its det F_X changes sign along the curve),
    so the swap's curve turns back along the fold's (the pair that point belongs to is born
    or dies there) instead of crossing it.  ``after``: the number of the curve's crossings
    before it; ``w``: the floats of the curve's unknowns (located to ~1e-12 in the step)."""
    after: int
    point: int
    w: tuple
    minors: tuple | None = None     # as for a Crossing

    @property
    def tu(self) -> tuple[float, float]:
        return self.w[-2], self.w[-1]


@dataclass(frozen=True)
class Curve:
    """A curve traced in floats: its ``kind`` and ``minors`` (at its start; a crossing or
    junction met after a change of minors names its own), its ``crossings`` of the lattice
    lines in order along it, its ``junctions`` with fold curves (a swap's), the ``path``
    followed (the (t, u) of every accepted step, for display), whether it ``closed`` on itself,
    and why each end stopped (``ends``: "frame", "stalled", "points meet", "steps", "time")."""
    kind: str
    minors: tuple
    crossings: tuple
    path: tuple
    closed: bool
    ends: tuple
    junctions: tuple = ()


def _tangent(A, previous=None):
    """The unit null vector of the n-1 x n Jacobian A (oriented like ``previous``)."""
    # rows scaled to unit length first: the null vector does not change, but a fold's det row
    # is ~1e29 against ~1 for the others, and the SVD of the raw matrix returns noise there
    A = np.asarray(A, float)
    A = A / np.maximum(np.linalg.norm(A, axis=1), 1e-300)[:, None]
    _, _, vt = np.linalg.svd(A)
    v = vt[-1]
    if previous is not None and v @ previous < 0:
        v = -v
    return v / np.linalg.norm(v)


def _correct(system, w, normal, target, scale, iters=8, tol=1e-12):
    """Newton on {system(w) = 0, normal . (w - target) = 0} from w: w or None."""
    w = np.array(w, float)
    for it in range(iters):
        f, A = system(w)
        F = np.append(f, normal @ (w - target))
        M = np.vstack([A, normal])
        try:
            dw = np.linalg.solve(M, F)
        except np.linalg.LinAlgError:
            return None
        w = w - dw
        if not np.all(np.isfinite(w)):
            return None
        if np.max(np.abs(dw) / scale) < tol:
            return w
    return w if np.max(np.abs(dw) / scale) < 1e-8 else None


def _on_line(system, w, axis: str, value: float, scale, iters=8):
    """Newton with the coordinate ``axis`` fixed at ``value``: the crossing's w, or None."""
    col = system.n - 2 if axis == "t" else system.n - 1
    normal = np.zeros(system.n)
    normal[col] = 1.0
    target = np.array(w, float)
    target[col] = value
    w = np.array(w, float)
    w[col] = value
    return _correct(system, w, normal, target, scale, iters=iters)


def _crossed(lines, a: float, b: float):
    """The (index, value) of the lines met going from a to b (a excluded, b included), in the
    order met."""
    out = [(i, v) for i, v in lines if a < v <= b or b <= v < a]
    return sorted(out, key=lambda iv: abs(iv[1] - a))


def _fold_on_step(system, w, new, tau, p: int, scale, tol: float = 1e-12):
    """The point of the curve between w and ``new`` (one step) where det F_X of its DV point
    ``p`` vanishes: bisection on the chord's parameter, each trial point corrected onto the
    curve across ``tau``; (fraction of the step, w) or None when a correction fails."""
    lo, hi = 0.0, 1.0
    s_lo = math.copysign(1, system.folds(w)[p])
    width = max(float(np.linalg.norm((new - w)[-2:])), 1e-300)
    found = None
    while (hi - lo) * width > tol:
        f = (lo + hi) / 2
        target = w + f * (new - w)
        c = _correct(system, target, tau, target, scale)
        if c is None:
            return None
        if math.copysign(1, system.folds(c)[p]) == s_lo:
            lo = f
        else:
            hi, found = f, c
    return None if found is None else ((lo + hi) / 2, found)


# a stalled half tries other minors at most this often (each switch is where the system in
# use nearly degenerates: the curve itself goes on, as next to a vertex design)
SWITCHES = 4


def _switched(plane: PlaneSystem, kind: str, minors, w, tau, scale):
    """(system, minors, w, tangent) of the best-conditioned other minors in which w is (after
    Newton) a regular point of the same curve, or None."""
    choices = [m for m in itertools.product(range(4), repeat=len(minors)) if m != tuple(minors)]
    best = None
    for m in choices:
        system = _system(plane, kind, m)
        new = _correct(system, w, tau, w, scale)
        if new is None or np.max(np.abs(new - w) / scale) > 1e-6:
            continue
        _, A = system(new)
        A = np.asarray(A, float)
        if not np.all(np.isfinite(A)):
            continue
        A = A / np.maximum(np.linalg.norm(A, axis=1), 1e-300)[:, None]
        sv = np.linalg.svd(A, compute_uv=False)
        cond = sv[0] / max(sv[-1], 1e-300)
        if best is None or cond < best[0]:
            best = (cond, system, m, new)
    if best is None or best[0] > 1e12:
        return None
    _, system, m, new = best
    return system, m, new, _tangent(system(new)[1], tau)


def _half(plane, kind, minors, w0, tau0, lines_t, lines_u, h0, h_min, max_steps, deadline):
    """One direction of ``trace_curve`` (the initial tangent ``tau0``): (crossings, junctions,
    path, closed, end)."""
    system = _system(plane, kind, minors)
    own = tuple(minors)
    scale = 1 + np.abs(np.asarray(w0, float))
    scale[-2:] = 1.0
    tau0 = np.asarray(tau0, float)
    w, tau = np.array(w0, float), tau0
    start = w[-2:].copy()
    h, out, path, travelled = h0, [], [tuple(float(v) for v in w[-2:])], 0.0
    joins: list[Junction] = []
    folds = system.folds(w)
    switches = 0

    def ended(why, closed=False):
        return out, joins, path, closed, why

    for _ in range(max_steps):
        if deadline is not None and time.monotonic() > deadline:
            return ended("time")
        step = h / max(np.linalg.norm(tau[-2:]), 1e-12)
        target = w + step * tau
        new = _correct(system, target, tau, target, scale)
        new_tau = None
        if new is not None and np.linalg.norm((new - target) / scale) < 0.5 * np.linalg.norm(
                step * tau / scale):
            _, A = system(new)
            new_tau = _tangent(A, tau)
            if new_tau @ tau < 0.9:                     # a sharp turn: a jump to a branch
                new_tau = None
        if new_tau is None:
            h /= 2
            if h < h_min:
                found = _switched(plane, kind, minors, w, tau, scale) \
                    if switches < SWITCHES else None
                if found is None:
                    return ended("stalled")
                system, minors, w, tau = found
                switches += 1
                folds, h = system.folds(w), h0
            continue
        pts = system.points(new)
        if len(pts) == 2 and np.linalg.norm(np.subtract(*pts)) < 1e-6:
            return ended("points meet")
        mark = None if tuple(minors) == own else tuple(minors)
        (t0, u0), (t1, u1) = w[-2:], new[-2:]
        met = []
        for axis, lines, a, b in (("t", lines_t, t0, t1), ("u", lines_u, u0, u1)):
            for i, v in _crossed(lines, a, b):
                f = (v - a) / (b - a)
                c = _on_line(system, w + f * (new - w), axis, v, scale)
                other = None if c is None else c[-1] if axis == "t" else c[-2]
                if c is not None and 0 <= other <= 1:          # on the frame's part of it
                    met.append((f, Crossing(axis, i, v, tuple(float(x) for x in c), mark)))
        met.sort(key=lambda fc: fc[0])
        new_folds = system.folds(new)
        for p, (a, b) in enumerate(zip(folds, new_folds)):
            located = _fold_on_step(system, w, new, tau, p, scale) if a * b < 0 else None
            if located is not None:
                f, c = located
                joins.append(Junction(len(out) + sum(1 for g, _ in met if g < f), p,
                                      tuple(float(x) for x in c), mark))
        folds = new_folds
        out += [c for _, c in met]
        travelled += math.hypot(t1 - t0, u1 - u0)
        w, tau = new, new_tau
        path.append((float(t1), float(u1)))
        if not (0 <= t1 <= 1 and 0 <= u1 <= 1):
            return ended("frame")
        # back near the start heading the way it left: closed (a hairpin passing the start on
        # a parallel arm, heading the other way, is not)
        if travelled > 4 * h0 and math.hypot(t1 - start[0], u1 - start[1]) < 1.5 * h0 \
                and float(np.dot(tau[-2:], tau0[-2:])) > 0:
            return ended("closed", closed=True)
        h = min(2 * h, h0)
    return ended("steps")


def trace_curve(plane: PlaneSystem, kind: str, minors, w0, start: Crossing | None,
                lines_t, lines_u, *, h: float, h_min: float | None = None,
                max_steps: int = 20000, timeout: float | None = None) -> Curve:
    """The swap (``minors`` = (k_i, k_j)) or fold (``minors`` = (k,)) curve of ``plane``
    through w0 (floats: (X_i, X_j, b, b3x, t, u) or (X, b, b3x, t, u)), followed both ways with
    steps of at most ``h`` in (t, u) until the frame, a stall (steps below ``h_min``; at one
    the curve goes on in the best-conditioned other minors, at most ``SWITCHES`` times each
    way), the two DV points of a swap meeting, or its return to w0.  ``lines_t``, ``lines_u``: the
    (index, value) of the lattice lines whose crossings are returned (``start``: the crossing
    of w0 itself, if it lies on one), with a swap's junctions with fold curves in the same
    order.  Floats: a tracking, not a proof."""
    system = _system(plane, kind, minors)
    deadline = None if timeout is None else time.monotonic() + timeout
    h_min = h / 2 ** 12 if h_min is None else h_min
    _, A = system(np.asarray(w0, float))
    tau = _tangent(A)
    fwd, joins_f, path_f, closed, end_f = _half(plane, kind, minors, w0, tau, lines_t, lines_u,
                                                h, h_min, max_steps, deadline)
    first = [start] if start is not None else []
    if closed:
        return Curve(kind, tuple(minors), tuple(first + fwd), tuple(path_f), True,
                     ("closed", "closed"),
                     tuple(Junction(j.after + len(first), j.point, j.w, j.minors)
                           for j in joins_f))
    back, joins_b, path_b, _, end_b = _half(plane, kind, minors, w0, -tau, lines_t, lines_u,
                                            h, h_min, max_steps, deadline)
    # positions along the whole curve: the backward half reversed, then the start, then forward
    joins = [Junction(len(back) - j.after, j.point, j.w, j.minors) for j in joins_b[::-1]]
    joins += [Junction(j.after + len(back) + len(first), j.point, j.w, j.minors)
              for j in joins_f]
    return Curve(kind, tuple(minors), tuple(back[::-1] + first + fwd),
                 tuple(path_b[::-1] + path_f[1:]), False, (end_b, end_f), tuple(joins))


def line_unknowns(c: Crossing) -> tuple:
    """The unknowns of the event system of the crossing's line (``events``: (X..., b, b3x,
    s), s the line's own parameter) from the curve's w."""
    own = c.w[-2] if c.axis == "u" else c.w[-1]
    return (*c.w[:-2], own)


def certify_crossing(line: SegmentSystem, kind: str, minors, c: Crossing
                     ) -> EventCertificate | None:
    """The Krawczyk certificate of the crossing ``c`` as an event of its lattice line
    (``PlaneSystem.line``), or None.  Proven when returned: as ``certify_swap`` /
    ``certify_fold``, on that line; its last interval encloses the line's parameter there."""
    u0 = line_unknowns(c)
    if kind == "swap":
        return certify_swap(line, *minors, u0)
    return certify_fold(line, *minors, u0)


class _JunctionSystem(SwapSystem):
    """w = (X_i, X_j, b, b3x, t, u): the swap system in the plane (11 equations) and det F_X
    of its DV point ``point`` (0: X_i, 1: X_j): 12 x 12."""
    kind = "junction"

    def __init__(self, plane: PlaneSystem, ki: int, kj: int, point: int):
        super().__init__(plane, ki, kj, params=("t", "u"))
        self.point = point

    def _fold_part(self, u):
        return self.blocks(u)[self.point], (self.ci, self.cj)[self.point], self.minors[self.point]

    def float_eval(self, u):
        f, A = super().float_eval(u)
        z, cols, k = self._fold_part(u)
        v, J = fold_float_eval(self.seg.floats(k), z)
        row = np.zeros(self.n)
        row[cols] = J[-1]
        return np.append(f, v[-1]), np.vstack([A, row])

    def exact_f(self, centre):
        z, _, k = self._fold_part(centre)
        E = self.seg.exact(k)
        return super().exact_f(centre) + [fold_det(E, E.point(z, Fraction(0)))]

    def jac_enclosure(self, centre, rho, floats: bool = False):
        z, cols, k = self._fold_part(centre)
        E = self.seg.exact(k)
        row = [flint.arb(0)] * self.n
        for col, g in zip(cols, fold_gradient(E, E.point(z, rho, floats=floats))):
            row[col] = g
        return super().jac_enclosure(centre, rho, floats) + [row]


def certify_junction(plane: PlaneSystem, minors, point: int, w) -> EventCertificate | None:
    """The Krawczyk certificate of a junction (``Junction``: ``w`` its floats, ``minors`` the
    swap's, ``point`` the DV point at its fold), or None.

    Proven when returned: the box (X_i, X_j, b, b3x, t, u) holds exactly one solution of the
    12 equations: a design p(t, u) of the plane, in the box's (t, u), at which two distinct
    real points of its cusp curve (sign(b) = sigma, disjoint pose boxes), each a critical point
    of rho1 on C (a DV point; tangents proven non-zero), have the same rho1, and at which the
    DV point ``point`` has F_X singular (its fold): a point of both the swap curve and the
    fold curve, isolated (the system's Jacobian is invertible on the box).  Not proven: that
    the curves the tracer drew on either side are these (floats, as for every vertex)."""
    return certify_system(_JunctionSystem(plane, *minors, point), w)
