"""Assembly-mode changing motions around a cusp, certified (docs/design.md section 10, issue 16).

In the slice rho1 = V of joint space, a small closed polygon around a certified cusp (rational
vertices in the (rho2, rho3) plane) starts inside the cusp region (three local assembly modes)
and crosses each of the two branches of the singular curve once.  Started on the right *outer*
local mode, the pose followed along the loop never meets a singularity and ends on the other
outer mode: the robot changed its assembly mode without crossing J = 0.

**What is certified.**  The path is cut into pieces (sub-segments [a, b] of its edges, rational
ends).  For each piece, a box B in pose space (x, y, c, s) and a point m of B, with
F(X) = (E1..E4)(X) - (R1, R2, R3, 0), R1 = rho1^2, (rho2, rho3) = (a + b)/2 + tau (b - a),
tau in [-1/2, 1/2], and b3y enclosed in a rational interval 2^-320 wide (as in
``cuspcore.proof``), the Krawczyk operator with the slope of F (exact for a quadratic map)

    K(B) = m - Y F(m) + (I - Y F'((B + m)/2)) (B - m)           (arb ball arithmetic)

lies in the interior of B for every tau (Y regular): a pose in B for every leg lengths of the
piece (Brouwer), every pose of B in K; F' is regular on the box hull of K (||I - Y F'(K)|| < 1,
or det F'(K) excluding 0), so that pose is unique and det J != 0 on K: no singularity.  The
pose therefore depends continuously on the leg lengths along the piece.  Moreover:

* at each point shared by two pieces, a joint box (Krawczyk at that point, radius ~1e-10
  relative: one pose) lies in both pieces' boxes: both hold the same pose there, and the pieces
  join into one continuous motion; det J has the same sign on every piece;
* the assembly modes at the first vertex (the same leg lengths at both ends of the closed path)
  are all the real solutions of the direct kinematics there, isolated by msolve; each has a
  tight Krawczyk box (radius 2^-100) holding its msolve box.  The start mode's tight box lies
  in the first piece's box, the end mode's in the last one's: they are the motion's start and
  end poses.  Different modes are different solutions, and their boxes (``Motion.start.box``,
  ``Motion.end.box``) are disjoint: the assembly mode changed.

A piece that fails is split; a piece shorter than ``min_piece`` (relative to the loop's size)
that still fails raises ``CertificationError`` naming it.  Floats only steer: the loop's radius
and vertices, the choice of the mode to follow, the boxes' centres and radii.  That the loop
crosses each branch of the singular curve once is a float observation (real-root counts of the
direct kinematics sampled along the loop), recorded in ``Motion.crossings``; it is not part of
the claim, which is the certified motion itself.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from decimal import Decimal
from fractions import Fraction

import flint
import numpy as np

from . import msolve
from .cusp import CuspPoint, own_boxes, parse_rho1
from .cusp import cusps as slice_cusps
from .errors import CertificationError, GeometryError
from .exact import Interval, arb_precision, sqrt_interval, to_str
from .model import POSE, VARIABLES, Geometry

__all__ = ["Motion", "Piece", "Mode", "PoseBox", "ModeGraph", "ModeEdge", "motion", "track",
           "loop_around", "assembly_modes", "mode_graph", "base_point", "pose_system",
           "real_mode_count"]

_EYE = flint.arb_mat([[1 if i == j else 0 for j in range(4)] for i in range(4)])
_TAU = flint.arb(0, 0.5)           # [-1/2, 1/2]
_TAU2 = flint.arb(0.125, 0.125)    # [0, 1/4]
PREC = 128                         # arb bits of the Krawczyk tests
TIGHT = Fraction(1, 2 ** 100)      # radius of the start / end boxes
MIN_PIECE = 1e-9                   # pieces shorter than this fraction of the loop's radius fail
MAX_PIECES = 5000                  # per motion: beyond this, give up (CertificationError)
GROW, SHRINK = 1.25, 0.6           # step control of the pieces' lengths
INFLATE = 1.5                      # a box: this times the estimated spread of the pose
RADIUS = 0.03                      # largest loop radius, relative to rho1


# --------------------------------------------------------------------------------------------
# the pose equations, written out (generic over the number type: floats, Fractions, arb balls)

@dataclass(frozen=True)
class _Consts:
    d1: object
    b3x: object
    A2x: object
    A3x: object
    A3y: object


def _consts(g: Geometry, kind) -> _Consts:
    return _Consts(*(kind(v) for v in (g.d1, g.b3x, g.A2x, g.A3x, g.A3y)))


def pose_system(X, b, k: _Consts):
    """(E1, E2, E3, E4) and their Jacobian in (x, y, c, s) at the pose X, platform coordinate b
    (the squared leg lengths |B_i - A_i|^2 and c^2 + s^2 - 1, as ``PoseEquations.E``; the tests
    compare the two exactly).  Works on floats, Fractions and arb balls."""
    x, y, c, s = X
    u2, v2 = x + k.d1 * c - k.A2x, y + k.d1 * s
    u3, v3 = x + k.b3x * c - b * s - k.A3x, y + k.b3x * s + b * c - k.A3y
    F = (x * x + y * y, u2 * u2 + v2 * v2, u3 * u3 + v3 * v3, c * c + s * s - 1)
    J = ((2 * x, 2 * y, 0 * x, 0 * x),
         (2 * u2, 2 * v2, 2 * k.d1 * u2, 2 * k.d1 * v2),
         (2 * u3, 2 * v3, 2 * (k.b3x * u3 + b * v3), 2 * (k.b3x * v3 - b * u3)),
         (0 * x, 0 * x, 2 * c, 2 * s))
    return F, J


def _arb(q) -> flint.arb:
    if isinstance(q, float):
        return flint.arb(q)
    q = Fraction(q)
    return flint.arb(flint.fmpq(q.numerator, q.denominator))


def _ball(lo: Fraction, hi: Fraction) -> flint.arb:
    """An arb ball containing the closed rational interval [lo, hi]."""
    return _arb(lo).union(_arb(hi))


def _frac(a: flint.arb) -> Fraction:
    """The exact value of an arb of radius 0 (as ``lower()`` / ``upper()`` return)."""
    man, exp = a.mid().man_exp()
    man, exp = int(man), int(exp)
    return Fraction(man * 2 ** exp) if exp >= 0 else Fraction(man, 2 ** -exp)


def _b_interval(g: Geometry) -> Interval:
    b3y = g.b3y_rational
    if b3y is not None:
        return b3y, b3y
    lo, hi = sqrt_interval((g.beta, g.beta), 320)
    return (lo, hi) if g.sigma > 0 else (-hi, -lo)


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
    _, J = pose_system(M, model.ba, model.ka)
    return flint.arb_mat([[flint.arb(v) for v in row] for row in J]).det()


class _Model:
    """Float and ball versions of the pose equations of one geometry at one rho1."""

    def __init__(self, g: Geometry, rho1: Fraction):
        self.g, self.rho1 = g, rho1
        self.R1 = rho1 * rho1
        self.kf = _consts(g, float)
        self.bf = g.sigma * math.sqrt(float(g.beta))
        self.b_iv = _b_interval(g)
        with arb_precision(PREC):
            self.ka = _consts(g, _arb)
            self.ba = _ball(*self.b_iv)
            self.R1a = _arb(self.R1)

    # -- floats (steering) --------------------------------------------------------------------
    def residual(self, X, R2, R3):
        F, J = pose_system(X, self.bf, self.kf)
        return (np.array([F[0] - float(self.R1), F[1] - R2, F[2] - R3, F[3]]),
                np.array(J, dtype=float))

    def newton(self, X, R2, R3, *, maxit: int = 8, tol: float = 1e-13):
        """Newton's method from X on E = (R1, R2, R3, 0) (plain floats: 4x4 systems are faster
        without numpy); None if it does not converge."""
        X = [float(v) for v in X]
        R = (float(self.R1), R2, R3, 0.0)
        scale = 1.0 + max(abs(v) for v in X)
        for it in range(maxit + 1):
            F, J = pose_system(X, self.bf, self.kf)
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
        return float(np.linalg.det(np.array(pose_system(X, self.bf, self.kf)[1], dtype=float)))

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
            X = [_ball(lo, hi) for lo, hi in box]
            M = [_arb(c) for c in m]
            dX = [X[i] - M[i] for i in range(4)]
            half = [M[i] + dX[i] / 2 for i in range(4)]
            Fm, _ = pose_system(M, self.ba, self.ka)
            _, SB = pose_system(half, self.ba, self.ka)
            S = flint.arb_mat([[flint.arb(v) for v in row] for row in SB])
            mid = np.array([[float(S[i, j].mid()) for j in range(4)] for i in range(4)])
            try:
                Yf = np.linalg.inv(mid)
            except np.linalg.LinAlgError:
                return False, None, None
            if not np.all(np.isfinite(Yf)):
                return False, None, None
            Y = flint.arb_mat([[float(v) for v in row] for row in Yf])
            r2, r3 = (_arb(q) for q in rho_mid)
            F = flint.arb_mat([[Fm[0] - self.R1a], [Fm[1] - r2 * r2], [Fm[2] - r3 * r3], [Fm[3]]])
            K = flint.arb_mat([[c] for c in M]) - Y * F + (_EYE - Y * S) * flint.arb_mat(
                [[v] for v in dX])
            if d[0] or d[1]:
                d2, d3 = (_arb(q) for q in d)
                w = flint.arb_mat([[0], [2 * d2 * r2], [2 * d3 * r3], [0]])
                q = flint.arb_mat([[0], [d2 * d2], [d3 * d3], [0]])
                tau, tau2 = _TAU, _TAU2
                K = K + (Y * w) * tau + (Y * q) * tau2
            Ks = [K[i, 0] for i in range(4)]
            inside = all(k.lower() > _arb(lo) and k.upper() < _arb(hi)
                         for k, (lo, hi) in zip(Ks, box))
            hull = [(_frac(k.lower()), _frac(k.upper())) for k in Ks]
            if not inside or Y.det().contains(0):
                return False, hull, None
            # every zero of B lies in K: regularity of F' over K gives uniqueness
            _, JK = pose_system(Ks, self.ba, self.ka)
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


# --------------------------------------------------------------------------------------------
# results

Box4 = tuple[Interval, Interval, Interval, Interval]


def _box_str(box) -> dict:
    return {v: [to_str(lo), to_str(hi)] for v, (lo, hi) in zip(POSE, box)}


def _inside(a, b) -> bool:
    """Box a contained in box b (closed)."""
    return all(b[0] <= a[0] and a[1] <= b[1] for a, b in zip(a, b))


def _disjoint(a, b) -> bool:
    return any(x[1] < y[0] or y[1] < x[0] for x, y in zip(a, b))


@dataclass(frozen=True)
class PoseBox:
    """A certified pose: exactly one solution of the direct kinematics in ``box`` (x, y, c, s)."""
    box: Box4

    @property
    def pose(self) -> dict:
        return {v: float((lo + hi) / 2) for v, (lo, hi) in zip(POSE, self.box)}

    def to_dict(self) -> dict:
        return {**self.pose, "box": _box_str(self.box)}


@dataclass(frozen=True)
class Mode:
    """One assembly mode at fixed leg lengths: msolve's isolating box (exact) and a Krawczyk box
    of radius 2^-100 that contains it (so it holds the same, unique, solution)."""
    index: int                     # 1-based, modes sorted by orientation angle atan2(s, c)
    msolve_box: Box4
    tight: PoseBox
    detJ_sign: int

    @property
    def angle(self) -> float:
        p = self.tight.pose
        return math.atan2(p["s"], p["c"])

    def to_dict(self) -> dict:
        return {"index": self.index, **self.tight.pose, "angle": self.angle,
                "detJ_sign": self.detJ_sign, "box": _box_str(self.tight.box)}


@dataclass(frozen=True)
class Piece:
    """One certified piece: the path from ``a`` to ``b`` (points (rho2, rho3), exact) and the
    box holding exactly one solution for every leg lengths of the piece."""
    edge: int
    a: tuple[Fraction, Fraction]
    b: tuple[Fraction, Fraction]
    box: Box4                      # the Krawczyk box B (K(B) inside its interior)
    enclosure: Box4                # the hull of K(B): holds the pose; det J != 0 on it
    detJ: tuple[float, float]      # det J at the box's centre (its sign holds on the enclosure)

    def to_dict(self) -> dict:
        return {"edge": self.edge, "from": [to_str(v) for v in self.a],
                "to": [to_str(v) for v in self.b], "box": _box_str(self.box),
                "enclosure": _box_str(self.enclosure), "detJ": list(self.detJ)}


@dataclass(frozen=True)
class Motion:
    """A certified motion along the closed path ``path`` of the slice rho1 (docs/design.md
    section 10): ``start`` and ``end`` are the tracked pose at the first vertex at the start and
    at the end of the loop (the same leg lengths), ``modes`` all the assembly modes there, and
    ``start_mode``/``end_mode`` their indices.  ``certified`` is True: a motion is only returned
    when every piece is proven (otherwise ``CertificationError``).  ``mode_changed``: the end
    mode differs from the start mode (certified; their boxes are disjoint); False only for a
    loop (``track``) that returns to its starting mode."""
    geometry: Geometry
    rho1: Fraction
    path: tuple[tuple[Fraction, Fraction], ...]
    start: PoseBox
    end: PoseBox
    modes: tuple[Mode, ...]
    start_mode: int
    end_mode: int
    pieces: tuple[Piece, ...]
    detJ_sign: int
    mode_changed: bool
    cusp_index: int | None = None
    cusp: CuspPoint | None = None
    radius: float | None = None
    crossings: int | None = None     # float observation: real-mode count changes along the loop
    elapsed_s: float = 0.0
    certified: bool = True

    def to_dict(self, boxes: bool = False) -> dict:
        """The JSON contract of issue 16 (``boxes``: also every piece's box)."""
        out = {"geometry": self.geometry.as_strings(), "rho1": to_str(self.rho1)}
        if self.cusp is not None:
            out["cusp"] = {"index": self.cusp_index, "rho2": self.cusp.rho2, "rho3": self.cusp.rho3,
                           "box": {"rho2": [to_str(v) for v in self.cusp.rho2_box],
                                   "rho3": [to_str(v) for v in self.cusp.rho3_box]}}
        out.update({
            "path": [[to_str(a), to_str(b)] for a, b in self.path],
            "radius": self.radius,
            "start": self.start.to_dict(), "end": self.end.to_dict(),
            "pieces": len(self.pieces), "certified": self.certified,
            "mode_changed": self.mode_changed, "detJ_sign": self.detJ_sign,
            "modes": {"leg_lengths": [to_str(self.rho1), to_str(self.path[0][0]),
                                      to_str(self.path[0][1])],
                      "count": len(self.modes), "start": self.start_mode, "end": self.end_mode,
                      "list": [m.to_dict() for m in self.modes]},
            "crossings": self.crossings,
            "proven": self.claim(),
            "elapsed_s": self.elapsed_s})
        if boxes:
            out["piece_boxes"] = [p.to_dict() for p in self.pieces]
        return out

    def claim(self) -> str:
        what = (f"for every leg lengths along the closed path ({len(self.path) - 1} edges, "
                f"{len(self.pieces)} pieces) exactly one pose in each piece's box (Krawczyk, "
                f"arb), consecutive boxes holding the same pose at their common point, det J "
                f"{'> 0' if self.detJ_sign > 0 else '< 0'} on the enclosure of that pose "
                "(no singularity)")
        if self.mode_changed:
            return what + (f"; the end pose (mode {self.end_mode}) differs from the start pose "
                           f"(mode {self.start_mode}): disjoint boxes at the same leg lengths")
        return what + f"; the loop returns to its starting mode {self.start_mode}"

    def table(self) -> str:
        g = self.geometry
        lines = [f"Robot {g}", f"slice rho1 = {to_str(self.rho1)}"]
        if self.cusp is not None:
            lines.append(f"cusp #{self.cusp_index} at (rho2, rho3) = ({self.cusp.rho2:.6f}, "
                         f"{self.cusp.rho3:.6f}); loop radius {self.radius:.3g}")
        lines.append(f"closed path ({len(self.path) - 1} vertices, (rho2, rho3) exact):")
        lines += [f"  {to_str(a):>22}  {to_str(b):>22}" for a, b in self.path[:-1]]
        lines.append(f"assembly modes at the start leg lengths: {len(self.modes)}")
        lines.append(f"  {'mode':>4}  {'x':>12}  {'y':>12}  {'angle':>10}  sign det J")
        for m in self.modes:
            p = m.tight.pose
            tag = ("  <- start" if m.index == self.start_mode else "") + \
                  ("  <- end" if m.index == self.end_mode else "")
            lines.append(f"  {m.index:4d}  {p['x']:12.6f}  {p['y']:12.6f}  {m.angle:10.6f}  "
                         f"{m.detJ_sign:+d}{tag}")
        lines.append(f"certified: {'yes' if self.certified else 'NO'} ({len(self.pieces)} pieces, "
                     f"{self.elapsed_s:.2f} s)")
        lines.append("proven: " + self.claim())
        return "\n".join(lines)

    # -- for the figures ----------------------------------------------------------------------
    def poses(self, n: int | None = None) -> np.ndarray:
        """Float poses along the motion (centres of the piece boxes, start and end included),
        ``n`` of them evenly spread over the pieces if given."""
        X = [list(self.start.pose.values())]
        X += [[float((lo + hi) / 2) for lo, hi in p.box] for p in self.pieces]
        X.append(list(self.end.pose.values()))
        X = np.array(X)
        if n is not None and n < len(X):
            X = X[np.unique(np.linspace(0, len(X) - 1, n).round().astype(int))]
        return X

    def joints(self) -> np.ndarray:
        """(rho2, rho3) at the pieces' starting points, then the last vertex (floats)."""
        pts = [[float(p.a[0]), float(p.a[1])] for p in self.pieces]
        pts.append([float(self.path[-1][0]), float(self.path[-1][1])])
        return np.array(pts)


# --------------------------------------------------------------------------------------------
# assembly modes at fixed leg lengths (msolve: all of them, certified)

def _tight_box(model: _Model, centre, rho2: Fraction, rho3: Fraction) -> Box4 | None:
    box = tuple((c - TIGHT, c + TIGHT) for c in centre)
    ok, _, _ = model.krawczyk(box, centre, (rho2, rho3), (0, 0))
    return box if ok else None


def assembly_modes(g: Geometry, rho1, rho2, rho3, *, timeout: float | None = None,
                   _model: _Model | None = None) -> tuple[Mode, ...]:
    """All real assembly modes of ``g`` at the exact leg lengths (rho1, rho2, rho3): msolve's
    certified isolation of {E1 - R1, E2 - R2, E3 - R3, E4, b^2 - beta} (this robot's sign of
    b), each mode also in a Krawczyk box of radius 2^-100; sorted by the angle atan2(s, c)."""
    v = parse_rho1(rho1)
    rho2, rho3 = (parse_rational_positive(r, n) for r, n in ((rho2, "rho2"), (rho3, "rho3")))
    model = _model or _Model(g, v)
    eq = g.equations
    q = lambda r: flint.fmpq(r.numerator, r.denominator)  # noqa: E731
    system = [eq.E[0] - q(v * v), eq.E[1] - q(rho2 * rho2), eq.E[2] - q(rho3 * rho3), eq.E[3],
              eq.beta_eq]
    boxes = own_boxes(g, msolve.real_solutions(VARIABLES, system, timeout=timeout))
    found = []
    for box in boxes:
        mbox = tuple(box.interval(i) for i in range(4))
        centre = [(lo + hi) / 2 for lo, hi in mbox]       # msolve's boxes: ~1e-60 wide
        tight = _tight_box(model, centre, rho2, rho3)
        if tight is None or not _inside(mbox, tight):
            raise CertificationError(f"an assembly mode at rho=({to_str(v)}, {to_str(rho2)}, "
                                     f"{to_str(rho3)}) has no Krawczyk box around its msolve box")
        sign = 1 if model.detJ([float(c) for c in centre]) > 0 else -1
        found.append((mbox, PoseBox(tight), sign))
    found.sort(key=lambda f: math.atan2(f[1].pose["s"], f[1].pose["c"]))
    return tuple(Mode(i + 1, mb, pb, sg) for i, (mb, pb, sg) in enumerate(found))


def parse_rational_positive(value, name: str) -> Fraction:
    from .exact import parse_rational
    v = parse_rational(value, name, GeometryError)
    if v <= 0:
        raise GeometryError(f"{name}: must be positive, got {to_str(v)}")
    return v


# --------------------------------------------------------------------------------------------
# the certified tracking along a closed path

def _lerp(a, b, t: Fraction):
    return (a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]))


def _sq_interval(p, q) -> tuple[Interval, Interval]:
    """Intervals of rho2^2 and rho3^2 on the segment [p, q] (rho_i > 0, linear in t)."""
    out = []
    for i in range(2):
        lo, hi = sorted((p[i], q[i]))
        if lo <= 0:
            raise GeometryError("the path leaves rho2 > 0, rho3 > 0")
        out.append((lo * lo, hi * hi))
    return out[0], out[1]


def _widen(box, hull, factor: float = 0.25) -> tuple:
    out = []
    for (lo, hi), (klo, khi) in zip(box, hull):
        klo, khi = float(klo), float(khi)
        lo, hi = min(lo, klo), max(hi, khi)
        w = (hi - lo) * factor
        out.append((lo - w, hi + w))
    return tuple(out)


def _exact(box) -> Box4:
    return tuple((Fraction(lo), Fraction(hi)) for lo, hi in box)


JOINT = 1e-10      # relative radius of the joint boxes at the pieces' common points


def _certify(model: _Model, path, X0: np.ndarray, start_box: Box4, scale: float, *,
             min_piece: float = MIN_PIECE, max_pieces: int = MAX_PIECES):
    """Certified pieces along the closed ``path`` from the float pose X0 at path[0] (in the
    tight box ``start_box``).  Each common point u of two pieces gets a joint box T_u (Krawczyk
    at the point parameter: one solution) inside both pieces' boxes, so both hold the same pose
    there.  Returns (pieces, float pose at the end, sign of det J)."""
    pieces = []
    X = np.array(X0, dtype=float)
    joint = start_box
    sign = 1 if model.detJ(X) > 0 else -1
    nedges = len(path) - 1
    h = 0.25
    with arb_precision(PREC):
        for e in range(nedges):
            P, Q = path[e], path[e + 1]
            length = math.hypot(float(Q[0] - P[0]), float(Q[1] - P[1]))
            t = 0.0
            while t < 1:
                h = min(h, 1 - t)
                t1 = 1.0 if t + h >= 1 else t + h
                a, b = _lerp(P, Q, Fraction(t)), _lerp(P, Q, Fraction(t1))
                fail = None
                fa = (float(a[0]), float(a[1]))
                fb = (float(b[0]), float(b[1]))
                fm = ((fa[0] + fb[0]) / 2, (fa[1] + fb[1]) / 2)
                Xm = model.newton(X, fm[0] ** 2, fm[1] ** 2)
                Xb = None if Xm is None else model.newton(2 * Xm - X, fb[0] ** 2, fb[1] ** 2)
                if Xb is None:
                    fail = "Newton's method lost the pose"
                else:
                    S = np.array([X, Xm, Xb])
                    _sq_interval(a, b)          # rho2, rho3 > 0 on the piece
                    _, Jf = model.residual(Xm, 0.0, 0.0)
                    try:
                        Yf = np.abs(np.linalg.inv(Jf))
                    except np.linalg.LinAlgError:
                        Yf = None
                    if Yf is None:
                        fail = "singular Jacobian"
                if fail is None:
                    mid = ((a[0] + b[0]) / 2, (a[1] + b[1]) / 2)
                    d = (b[0] - a[0], b[1] - a[1])
                    # linear estimate of the spread of the solutions: Y (R(t) - R(mid))
                    dR = np.array([0.0, float(d[0] * mid[0]), float(d[1] * mid[1]), 0.0])
                    half = np.maximum(np.abs(S - Xm).max(axis=0), Yf @ np.abs(dR))
                    half = INFLATE * half + 0.05 * float(half.max()) + 1e-12 * (1 + abs(Xm))
                    box = tuple((float(c - w), float(c + w)) for c, w in zip(Xm, half))
                    ok = False
                    for _ in range(2):
                        ok, hull, det = model.krawczyk(box, Xm, mid, d)
                        if ok or hull is None:
                            break
                        box = _widen(box, hull)
                    end_joint = None
                    if not ok:
                        fail = "Krawczyk test failed"
                    elif (det > 0) != (sign > 0):
                        fail = "det J changed sign"
                    elif not _inside(joint, box):
                        fail = "the box does not hold the joint box of the previous piece"
                    elif not (e == nedges - 1 and t1 == 1.0):
                        end_joint = model.point_box(Xb, b, JOINT)
                        if end_joint is None or not _inside(end_joint, box):
                            fail = "no joint box at the piece's end"
                if fail is None:
                    pieces.append(Piece(e + 1, a, b, _exact(box), tuple(hull),
                                        (float(det.lower()), float(det.upper()))))
                    if len(pieces) > max_pieces:
                        raise CertificationError(f"more than {max_pieces} pieces: giving up")
                    joint = end_joint
                    X = Xb
                    t = t1
                    h = min(0.5, h * GROW)
                    continue
                h *= SHRINK
                if h * length < min_piece * scale:
                    raise CertificationError(
                        f"piece {len(pieces) + 1} (edge {e + 1}, from (rho2, rho3) = "
                        f"({float(a[0]):.9g}, {float(a[1]):.9g})) cannot be certified: {fail}, "
                        f"still at length {h * length:.1e}")
    return pieces, X, sign


def _match(modes: tuple[Mode, ...], box: Box4) -> Mode | None:
    """The mode whose tight box lies in ``box`` when exactly one does."""
    inside = [m for m in modes if _inside(m.tight.box, box)]
    return inside[0] if len(inside) == 1 else None


def track(g: Geometry, rho1, path, start, *, modes: tuple[Mode, ...] | None = None,
          timeout: float | None = None, min_piece: float = MIN_PIECE,
          max_pieces: int = MAX_PIECES, _model: _Model | None = None) -> Motion:
    """Certify the motion of the pose along the closed path ``path`` (vertices (rho2, rho3),
    exact rationals or their text, the last equal to the first) of the slice rho1, from the
    assembly mode ``start`` at path[0] (a 1-based mode index of ``assembly_modes``, or a float
    pose (x, y, c, s) near it).  Raises ``CertificationError`` naming the piece that cannot be
    certified (e.g. a path through the singular curve, or a mode that meets a fold)."""
    t0 = time.perf_counter()
    v = parse_rho1(rho1)
    path = tuple((parse_rational_positive(a, "rho2"), parse_rational_positive(b, "rho3"))
                 for a, b in path)
    if len(path) < 3 or path[0] != path[-1]:
        raise GeometryError("path: give at least 2 distinct vertices and end at the first")
    model = _model or _Model(g, v)
    if modes is None:
        modes = assembly_modes(g, v, *path[0], timeout=timeout, _model=model)
    if isinstance(start, int):
        if not 1 <= start <= len(modes):
            raise GeometryError(f"start: no assembly mode {start} (there are {len(modes)})")
        mode0 = modes[start - 1]
    else:
        X = np.array(start, dtype=float)
        mode0 = min(modes, key=lambda m: float(
            np.abs(np.array(list(m.tight.pose.values())) - X).max()))
    X0 = np.array(list(mode0.tight.pose.values()))
    scale = max(math.hypot(float(q[0] - path[0][0]), float(q[1] - path[0][1])) for q in path)
    pieces, Xend, sign = _certify(model, path, X0, mode0.tight.box, scale,
                                  min_piece=min_piece, max_pieces=max_pieces)
    last = pieces[-1].box
    # the end pose is the unique solution of the last box at path[-1] = path[0]: the mode whose
    # tight box (a unique solution) lies in it; at most one can, the last box holding one pose
    end_mode = _match(modes, last)
    if end_mode is None:
        raise CertificationError("the end pose cannot be matched to one assembly mode")
    # distinct modes are distinct solutions (msolve's isolating boxes), and their tight boxes,
    # the start and end boxes, are disjoint
    changed = end_mode.index != mode0.index
    if changed and not _disjoint(mode0.tight.box, end_mode.tight.box):
        raise CertificationError("the start and end boxes of two different modes overlap")
    return Motion(g, v, path, mode0.tight, end_mode.tight, modes, mode0.index, end_mode.index,
                  tuple(pieces), sign, changed, elapsed_s=time.perf_counter() - t0)


# --------------------------------------------------------------------------------------------
# the loop around a cusp (floats steer)

class _FloatDK:
    """Real roots of the direct kinematics sextic (``cuspcore.verify.dk_polynomial``) in
    floats, to count the real assembly modes along a candidate loop (steering only)."""

    def __init__(self, g: Geometry, rho1: Fraction):
        from .verify import dk_polynomial
        dk = dk_polynomial(g, False)
        b = g.sigma * math.sqrt(float(g.beta))
        R1 = float(rho1) ** 2
        self.terms = []           # (degree in t, coefficient with b and R1 substituted, e2, e3)
        acc = {}
        for (et, eb, e1, e2, e3), cf in dk.P.to_dict().items():
            key = (int(et), int(e2), int(e3))
            acc[key] = acc.get(key, 0.0) + float(cf) * b ** int(eb) * R1 ** int(e1)
        self.keys = np.array(list(acc), dtype=int).reshape(-1, 3)
        self.vals = np.array(list(acc.values()))
        self.degree = int(dk.degree)

    def count(self, rho2: np.ndarray, rho3: np.ndarray) -> np.ndarray:
        R2, R3 = np.asarray(rho2) ** 2, np.asarray(rho3) ** 2
        mono = self.vals * R2[:, None] ** self.keys[:, 1] * R3[:, None] ** self.keys[:, 2]
        co = np.zeros((len(R2), self.degree + 1))
        for j in range(self.degree + 1):
            co[:, j] = mono[:, self.keys[:, 0] == j].sum(axis=1)
        # the roots of every sextic at once: eigenvalues of the stacked companion matrices
        lead = co[:, -1:]
        n = self.degree
        C = np.zeros((len(R2), n, n))
        C[:, 0, :] = -co[:, -2::-1] / lead
        C[:, np.arange(1, n), np.arange(n - 1)] = 1.0
        r = np.linalg.eigvals(C)
        return np.sum(np.abs(r.imag) <= 1e-7 * np.maximum(1.0, np.abs(r)), axis=1).astype(int)


def real_mode_count(g: Geometry, rho1, points) -> np.ndarray:
    """Float count of the real assembly modes at the (rho2, rho3) ``points`` (steering and
    display only)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    return _FloatDK(g, parse_rho1(rho1)).count(pts[:, 0], pts[:, 1])


def _transitions(counts: np.ndarray) -> list[int]:
    """Where the (cyclic) sequence of counts changes."""
    return [i for i in range(len(counts)) if counts[i] != counts[i - 1]]


def _decimal(x: float, places: int) -> Fraction:
    return Fraction(Decimal(repr(round(x, places))))


def _polygon(c, r: float, theta0: float, n: int, places: int):
    pts = [(_decimal(c[0] + r * math.cos(theta0 + 2 * math.pi * k / n), places),
            _decimal(c[1] + r * math.sin(theta0 + 2 * math.pi * k / n), places)) for k in range(n)]
    return tuple(pts) + (pts[0],)


def _sample_path(path, per_edge: int) -> np.ndarray:
    out = []
    for p, q in zip(path, path[1:]):
        for t in np.linspace(0, 1, per_edge, endpoint=False):
            out.append((float(p[0]) + t * float(q[0] - p[0]), float(p[1]) + t * float(q[1] - p[1])))
    return np.array(out)


def loop_around(g: Geometry, rho1, points, k: int, *, vertices: int = 8, samples: int = 2880,
                radius: float | None = None, _dk: _FloatDK | None = None):
    """A closed polygon (rational vertices) around cusp ``k`` (1-based) of ``points`` (the
    slice's cusps, as ``cusps()`` gives them): its radius is below a quarter of the distance
    to the other cusps, of rho2, rho3 and of RADIUS * rho1, and is halved (at most 12 times)
    until the real-mode count along the polygon (floats, the DK sextic) changes exactly twice,
    by 2, with the first vertex inside the cusp region (the larger count).  If no radius gives
    that, the first one where the first vertex lies in the only arc of the largest count, with
    at most 6 changes, is taken: another branch of the singular curve passes close to the cusp
    and the loop crosses it twice (``crossings`` > 2).  Returns (path, radius, count changes
    observed).  Floats only: what is certified is the motion along the path."""
    v = parse_rho1(rho1)
    dk = _dk or _FloatDK(g, v)
    p = points[k - 1]
    c = (p.rho2, p.rho3)
    others = [math.hypot(q.rho2 - c[0], q.rho3 - c[1]) for i, q in enumerate(points) if i != k - 1]
    r = min([0.25 * d for d in others] + [0.25 * c[0], 0.25 * c[1], RADIUS * float(v)])
    if radius is not None:
        r = min(r, radius)
    base = samples
    fallback = None
    for _ in range(12):
        theta = np.linspace(0, 2 * math.pi, samples, endpoint=False)
        counts = dk.count(c[0] + r * np.cos(theta), c[1] + r * np.sin(theta))
        tr = _transitions(counts)
        arc = _top_arc(counts)
        if (not tr or (arc is not None and len(arc) < 3)) and samples < 4 * base:
            samples *= 2            # a thin cusp region (its angle ~ sqrt(r)): look closer
            continue
        if arc is not None and len(arc) >= 3 and len(tr) <= 6:
            hi = int(counts[arc[0]])
            mid = arc[len(arc) // 2]
            width = len(arc) * 2 * math.pi / samples
            places = max(6, int(math.ceil(-math.log10(r))) + 6)
            for n in sorted({vertices, 12, 16}):
                if 2 * math.pi / n < 0.6 * width:
                    continue
                path = _polygon(c, r, float(theta[mid]), n, places)
                pc = dk.count(*_sample_path(path, max(16, samples // n)).T)
                ptr = _transitions(pc)
                parc = _top_arc(pc)
                if pc[0] != hi or parc is None or 0 not in parc or int(pc.min()) < 2:
                    continue
                if len(tr) == len(ptr) == 2:
                    return path, r, 2
                if fallback is None:
                    fallback = (path, r, len(ptr))
                break
        samples = base
        r /= 2
    if fallback is not None:
        return fallback
    raise CertificationError(f"cusp #{k}: no loop found around it with its first vertex in the "
                             "cusp region (floats)")


def _top_arc(counts: np.ndarray):
    """The indices (cyclic) of the one run of the largest count, if it is the only one and the
    count around it is 2 less on both sides; else None."""
    hi = int(counts.max())
    n = len(counts)
    top = counts == hi
    if top.all():
        return None
    start = next(i for i in range(n) if top[i] and not top[i - 1])
    run = []
    i = start
    while top[i % n]:
        run.append(i % n)
        i += 1
    if len(run) != int(top.sum()):
        return None                    # two runs of the largest count
    if counts[(start - 1) % n] != hi - 2 or counts[i % n] != hi - 2:
        return None
    return run


def motion(g: Geometry, rho1, cusp_index: int, *, points=None, timeout: float | None = None,
           vertices: int = 8, radius: float | None = None,
           min_piece: float = MIN_PIECE, max_pieces: int = MAX_PIECES) -> Motion:
    """The certified assembly-mode changing motion around cusp ``cusp_index`` (1-based, in the
    order of ``cusps(g, rho1)``) of the slice rho1: a small polygon around it (``loop_around``),
    the modes at its first vertex (``assembly_modes``), and ``track`` from the one of the three
    local modes (nearest the cusp pose) that reaches the other outer local mode.  ``points``:
    the slice's cusps, if already computed.  Raises ``CertificationError`` when no motion can
    be certified (exit status 3 of the CLI), ``GeometryError`` for a bad index."""
    t0 = time.perf_counter()
    v = parse_rho1(rho1)
    if points is None:
        points = slice_cusps(g, v, timeout=timeout)
    if not points:
        raise GeometryError(f"rho1: the slice rho1={to_str(v)} has no cusps (a motion goes "
                            "around one of the slice's cusps)")
    if isinstance(cusp_index, bool) or not isinstance(cusp_index, int) \
            or not 1 <= cusp_index <= len(points):
        raise GeometryError(f"cusp: expected 1 to {len(points)} (the cusps of the slice "
                            f"rho1={to_str(v)}), got {cusp_index!r}")
    p = points[cusp_index - 1]
    model = _Model(g, v)
    path, r, crossings = loop_around(g, v, points, cusp_index, vertices=vertices,
                                     radius=radius)
    modes = assembly_modes(g, v, *path[0], timeout=timeout, _model=model)
    cusp_pose = np.array([p.B1x, p.B1y, p.alpha_x, p.alpha_y])
    weight = np.array([1 / float(v), 1 / float(v), 1.0, 1.0])

    def dist(m):
        return float(np.linalg.norm((np.array(list(m.tight.pose.values())) - cusp_pose) * weight))
    local = sorted(modes, key=dist)[:3]
    if len(local) < 3:
        raise CertificationError(f"cusp #{cusp_index}: fewer than 3 assembly modes at the "
                                 "loop's start")
    # the two outer local modes share the sign of det J; the middle one has the other sign.
    # They are tried first; then the other modes, nearest the cusp pose first (the three
    # nearest modes may not be the local ones when the loop is not small at the cusp's scale)
    signs = [m.detJ_sign for m in local]
    outer = [m for m in local if signs.count(m.detJ_sign) == 2] or local
    rest = [m for m in sorted(modes, key=dist) if m not in outer]
    errors = []
    for m in outer + rest:
        try:
            mo = track(g, v, path, m.index, modes=modes, min_piece=min_piece,
                       max_pieces=max_pieces, _model=model)
        except CertificationError as exc:
            errors.append(f"from mode {m.index}: {exc}")
            continue
        if mo.mode_changed:
            return Motion(**{**mo.__dict__, "cusp_index": cusp_index, "cusp": p, "radius": r,
                             "crossings": crossings, "elapsed_s": time.perf_counter() - t0})
        errors.append(f"from mode {m.index}: the loop returns to the same mode")
    raise CertificationError(f"cusp #{cusp_index} at rho1={to_str(v)}: no certified assembly-mode "
                             f"changing motion around it ({'; '.join(errors)})")


# --------------------------------------------------------------------------------------------
# per slice: which assembly modes at one leg-length point the loops around its cusps connect

@dataclass(frozen=True)
class ModeEdge:
    """The certified motion ``motion`` from mode ``start`` of the graph's point, along the
    segment to the start of the loop around cusp ``cusp``, around the loop and back, ending on
    mode ``end`` (the same mode if the loop does not change it)."""
    cusp: int
    start: int
    end: int
    motion: Motion

    def to_dict(self) -> dict:
        return {"cusp": self.cusp, "from": self.start, "to": self.end,
                "mode_changed": self.start != self.end, "pieces": len(self.motion.pieces),
                "certified": self.motion.certified,
                "path": [[to_str(a), to_str(b)] for a, b in self.motion.path]}


@dataclass(frozen=True)
class ModeGraph:
    """The assembly modes at the leg lengths (rho1, ``at``) and, for each cusp of the slice and
    each of those modes, the certified motion along the closed path ``at`` -> loop start ->
    loop around the cusp -> ``at`` (``edges``), or why it could not be certified
    (``failures``: (cusp, mode or None when no loop was found, reason); typically the mode meets
    the singular curve on the segment to the loop, where it ceases to exist).

    An edge from mode i to mode j != i proves that i and j are joined by a non-singular motion
    of the slice (``components``: the classes of that relation).  Modes in different
    components are *not* proven disconnected: other paths may join them."""
    geometry: Geometry
    rho1: Fraction
    at: tuple[Fraction, Fraction]
    modes: tuple[Mode, ...]
    edges: tuple[ModeEdge, ...]
    failures: tuple[tuple[int, int | None, str], ...] = field(default=())
    elapsed_s: float = 0.0

    def components(self) -> list[list[int]]:
        """The modes joined by certified mode-changing edges (union-find), each sorted."""
        parent = {m.index: m.index for m in self.modes}

        def find(i):
            while parent[i] != i:
                parent[i] = parent[parent[i]]
                i = parent[i]
            return i
        for e in self.edges:
            parent[find(e.start)] = find(e.end)
        groups: dict[int, list[int]] = {}
        for i in parent:
            groups.setdefault(find(i), []).append(i)
        return sorted(sorted(g) for g in groups.values())

    def to_dict(self) -> dict:
        return {"geometry": self.geometry.as_strings(), "rho1": to_str(self.rho1),
                "at": [to_str(self.at[0]), to_str(self.at[1])],
                "modes": [m.to_dict() for m in self.modes],
                "edges": [e.to_dict() for e in self.edges],
                "components": self.components(),
                "failures": [{"cusp": k, "mode": i, "error": e} for k, i, e in self.failures],
                "certified": True,
                "proven": "each edge: a certified non-singular motion (Krawczyk boxes, as for "
                          "one motion) from its mode to its end mode at the same leg lengths; "
                          "components: modes joined by such motions (not proven disconnected "
                          "otherwise)",
                "elapsed_s": self.elapsed_s}

    def table(self) -> str:
        lines = [f"Robot {self.geometry}", f"slice rho1 = {to_str(self.rho1)}",
                 f"assembly modes at (rho2, rho3) = ({to_str(self.at[0])}, {to_str(self.at[1])})"
                 f": {len(self.modes)}",
                 f"  {'mode':>4}  {'x':>12}  {'y':>12}  {'angle':>10}  sign det J"]
        for m in self.modes:
            p = m.tight.pose
            lines.append(f"  {m.index:4d}  {p['x']:12.6f}  {p['y']:12.6f}  {m.angle:10.6f}  "
                         f"{m.detJ_sign:+d}")
        lines.append("certified motions (mode -> mode, around cusp #):")
        for e in self.edges:
            lines.append(f"  {e.start} -> {e.end}  cusp #{e.cusp}  ({len(e.motion.pieces)} "
                         f"pieces){'' if e.start != e.end else '  (same mode)'}")
        for k, i, err in self.failures:
            who = f"mode {i}" if i is not None else "no loop"
            lines.append(f"  not certified: cusp #{k}, {who}: {err[:160]}")
        comps = " ".join("{" + ", ".join(map(str, c)) + "}" for c in self.components())
        lines.append(f"joined by certified motions: {comps}  ({self.elapsed_s:.1f} s)")
        return "\n".join(lines)


def base_point(g: Geometry, rho1, points, *, grid: int = 41, _dk: _FloatDK | None = None):
    """A rational leg-length point (rho2, rho3) for ``mode_graph``: on a ``grid`` x ``grid``
    lattice over the cusps' bounding box (enlarged by half), the point with the most real
    assembly modes whose neighbours at a fifth of the step have as many (away from the singular
    curve), nearest the cusps' centre; 4 decimals.  Floats: a choice, not a claim."""
    v = parse_rho1(rho1)
    dk = _dk or _FloatDK(g, v)
    r2 = np.array([p.rho2 for p in points])
    r3 = np.array([p.rho3 for p in points])
    cx, cy = float(r2.mean()), float(r3.mean())
    wx = max(float(r2.max() - r2.min()), 0.05 * float(v))
    wy = max(float(r3.max() - r3.min()), 0.05 * float(v))
    xs = np.linspace(cx - wx, cx + wx, grid)
    ys = np.linspace(cy - wy, cy + wy, grid)
    X, Y = (a.ravel() for a in np.meshgrid(xs, ys))
    keep = (X > 0) & (Y > 0)
    X, Y = X[keep], Y[keep]
    counts = dk.count(X, Y)
    h = 0.2 * min(xs[1] - xs[0], ys[1] - ys[0])
    stable = np.ones_like(counts, dtype=bool)
    for dx, dy in ((h, 0), (-h, 0), (0, h), (0, -h)):
        stable &= dk.count(X + dx, Y + dy) == counts
    if not stable.any():
        raise CertificationError("no leg-length point away from the singular curve found")
    best = counts[stable].max()
    pick = np.flatnonzero(stable & (counts == best))
    i = pick[np.argmin(np.hypot(X[pick] - cx, Y[pick] - cy))]
    return _decimal(float(X[i]), 4), _decimal(float(Y[i]), 4)


def mode_graph(g: Geometry, rho1, *, at=None, points=None, cusps=None,
               timeout: float | None = None, max_pieces: int = MAX_PIECES) -> ModeGraph:
    """The ``ModeGraph`` of the slice rho1 at the leg lengths ``at`` = (rho2, rho3) (exact, or
    ``base_point``'s choice): every mode there is tracked (``track``, certified) along
    ``at`` -> the start of the loop around each cusp (``loop_around``) -> the loop -> ``at``.
    ``cusps``: the 1-based indices of the cusps to use (default all); ``points``: the slice's
    cusps, if already computed.  A motion that cannot be certified is a failure, not an edge."""
    t0 = time.perf_counter()
    v = parse_rho1(rho1)
    if points is None:
        points = slice_cusps(g, v, timeout=timeout)
    if not points:
        raise GeometryError(f"rho1: the slice rho1={to_str(v)} has no cusps")
    which = list(range(1, len(points) + 1)) if cusps is None else list(cusps)
    for k in which:
        if isinstance(k, bool) or not isinstance(k, int) or not 1 <= k <= len(points):
            raise GeometryError(f"cusps: expected indices 1 to {len(points)}, got {k!r}")
    dk = _FloatDK(g, v)
    if at is None:
        at = base_point(g, v, points, _dk=dk)
    at = (parse_rational_positive(at[0], "rho2"), parse_rational_positive(at[1], "rho3"))
    model = _Model(g, v)
    modes = assembly_modes(g, v, *at, timeout=timeout, _model=model)
    edges, failures = [], []
    for k in which:
        try:
            loop, _, _ = loop_around(g, v, points, k, _dk=dk)
        except CertificationError as exc:
            failures.append((k, None, str(exc)))
            continue
        path = (at,) + loop + (at,)
        for m in modes:
            try:
                mo = track(g, v, path, m.index, modes=modes, max_pieces=max_pieces,
                           _model=model)
            except CertificationError as exc:
                failures.append((k, m.index, str(exc)))
                continue
            edges.append(ModeEdge(k, mo.start_mode, mo.end_mode, mo))
    return ModeGraph(g, v, at, modes, tuple(edges), tuple(failures),
                     time.perf_counter() - t0)
