"""Certified tracking of the pose along a closed path of leg lengths of one slice: the assembly
modes at the path's first vertex, and the pieces, each a Krawczyk box holding one pose for every
leg lengths of the piece (docs/design.md section 10)."""
from __future__ import annotations

import math
import time
from fractions import Fraction

import numpy as np

from .. import msolve
from ..analysis.cusp import own_boxes, parse_rho1
from ..arith.balls import fmpq
from ..arith.exact import Bounds, parse_rational, to_str
from ..errors import CertificationError, GeometryError
from ..model import VARIABLES, Geometry
from .pose import Chart, SliceModel
from .results import Box4, Mode, Motion, Piece, PoseBox, box_inside, boxes_disjoint, frame_holds

__all__ = ["assembly_modes", "follow_path", "parse_positive", "TIGHT", "MIN_PIECE",
           "MAX_PIECES", "JOINT"]

TIGHT = Fraction(1, 2 ** 100)      # radius of the start / end boxes
JOINT = Fraction(1, 2 ** 80)       # radius of the joint boxes at the pieces' ends (times 1 + |X|)
MIN_PIECE = 1e-9                   # pieces shorter than this fraction of the loop's radius fail
MAX_PIECES = 5000                  # per motion: beyond this, give up (CertificationError)
GROW, SHRINK = 1.25, 0.6           # step control of the pieces' lengths
INFLATE = 1.5                      # a box: this times the estimated spread of the pose
FRAMES = ("singular", "axes")      # the boxes' axes: the Jacobian's singular vectors, or x, y, c, s


def assembly_modes(g: Geometry, rho1, rho2, rho3, *, timeout: float | None = None,
                   _model: SliceModel | None = None) -> tuple[Mode, ...]:
    """All real assembly modes of ``g`` at the exact leg lengths (rho1, rho2, rho3): msolve's
    certified isolation of {E1 - R1, E2 - R2, E3 - R3, E4, b^2 - beta} (this robot's sign of
    b), each mode also in a Krawczyk box of radius 2^-100; sorted by the angle atan2(s, c)."""
    v = parse_rho1(rho1)
    rho2, rho3 = (parse_positive(r, n) for r, n in ((rho2, "rho2"), (rho3, "rho3")))
    model = _model or SliceModel(g, v)
    eq = g.equations
    q = fmpq
    system = [eq.E[0] - q(v * v), eq.E[1] - q(rho2 * rho2), eq.E[2] - q(rho3 * rho3), eq.E[3],
              eq.beta_eq]
    boxes = own_boxes(g, msolve.real_solutions(VARIABLES, system, timeout=timeout))
    found = []
    for box in boxes:
        mbox = tuple(box.interval(i) for i in range(4))
        centre = [(lo + hi) / 2 for lo, hi in mbox]       # msolve's boxes: ~1e-60 wide
        tight = model.tight_box(centre, (rho2, rho3), TIGHT)
        if tight is None or not box_inside(mbox, tight[0]):
            raise CertificationError(f"an assembly mode at rho=({to_str(v)}, {to_str(rho2)}, "
                                     f"{to_str(rho3)}) has no Krawczyk box around its msolve box")
        # the sign of det J at a point of the box's enclosure, where it cannot vanish
        found.append((mbox, PoseBox(tight[0]), 1 if tight[1] > 0 else -1))
    found.sort(key=lambda f: math.atan2(f[1].pose["s"], f[1].pose["c"]))
    return tuple(Mode(i + 1, mb, pb, sg) for i, (mb, pb, sg) in enumerate(found))


def parse_positive(value, name: str) -> Fraction:
    """``value`` as an exact rational > 0, else ``GeometryError`` naming ``name``."""
    v = parse_rational(value, name, GeometryError)
    if v <= 0:
        raise GeometryError(f"{name}: must be positive, got {to_str(v)}")
    return v


def _lerp(a, b, t: Fraction):
    return (a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]))


def _sq_interval(p, q) -> tuple[Bounds, Bounds]:
    """Boundss of rho2^2 and rho3^2 on the segment [p, q] (rho_i > 0, linear in t)."""
    out = []
    for i in range(2):
        lo, hi = sorted((p[i], q[i]))
        if lo <= 0:
            raise GeometryError("the path leaves rho2 > 0, rho3 > 0")
        out.append((lo * lo, hi * hi))
    return out[0], out[1]


def _widen(chart: Chart, K, factor: float = 0.25) -> Chart:
    """The chart's coordinate box grown, in the axes where K is not inside it, to hold K plus
    ``factor`` of K's extent (growing the other axes too would only feed the second-order
    terms of the test)."""
    lo, hi = list(chart.lo), list(chart.hi)
    for k, (ka, kb) in enumerate(K):
        if not lo[k] < ka <= kb < hi[k]:
            w = (max(hi[k], kb) - min(lo[k], ka)) * factor
            lo[k], hi[k] = min(lo[k], ka) - w, max(hi[k], kb) + w
    return Chart(chart.centre, chart.axes, tuple(lo), tuple(hi), chart.drift, chart.bend)


def _chart(model: SliceModel, X, rho_mid, d, frame: str) -> Chart | None:
    """A box of poses (floats) expected to hold the pose over the piece, from the poses X
    (4 floats each) at tau = -1/2, 0, 1/2 and 1/4.  ``frame`` = "singular": the centre moves
    along the parabola through the first three (drift and bend), the axes are the right
    singular vectors of the Jacobian at the middle pose, and in each axis the box is INFLATE
    times the fourth pose's distance from the parabola (the cubic term, largest near tau =
    +-1/4); "axes": the axis box about the middle pose holding the predicted spread of the pose
    (the parabola, and the linearisation there), plus a twentieth of the largest spread in
    every axis.  None when the Jacobian is singular in floats."""
    Xa, Xm, Xb, Xq = X
    J = model.jacobian(Xm)
    V = np.eye(4)
    if frame == "singular":
        try:
            V = np.linalg.svd(J)[2].T
        except np.linalg.LinAlgError:
            return None
    try:
        W, Y = np.linalg.inv(V), np.linalg.inv(J @ V)
    except np.linalg.LinAlgError:
        return None
    size = 1.0 + float(np.abs(Xm).max())
    # the float error of the poses (polished: their resolution), in each axis
    noise = 1e-15 * size * np.abs(W).sum(axis=1)
    drift, bend = (0.0,) * 4, (0.0,) * 4
    if frame == "singular":
        P, C = Xb - Xa, 2 * (Xa + Xb - 2 * Xm)
        dev = np.abs(W @ (Xq - (Xm + P / 4 + C / 16)))
        hi = INFLATE * dev + 8 * noise
        drift, bend = tuple(P), tuple(C)
    else:
        ua, ub = W @ (Xa - Xm), W @ (Xb - Xm)
        dR = np.array([0.0, 2 * float(d[0] * rho_mid[0]), 2 * float(d[1] * rho_mid[1]), 0.0])
        spread = np.maximum.reduce([np.abs(ua), np.abs(ub),
                                    np.abs(ub - ua) / 2 + np.abs(ua + ub) / 2,
                                    np.abs(Y @ dR) / 2])
        hi = INFLATE * spread + 4 * noise
        hi = hi + 0.05 * float(hi.max())     # the cube the axis boxes need
    if not np.all(np.isfinite(hi)):
        return None
    return Chart(tuple(Xm), tuple(map(tuple, V)), tuple(-hi), tuple(hi), drift, bend)


def _certify(model: SliceModel, path, X0: np.ndarray, start_box: Box4, scale: float, *,
             frame: str = "singular", min_piece: float = MIN_PIECE,
             max_pieces: int = MAX_PIECES):
    """Certified pieces along the polyline ``path`` from the float pose X0 at path[0] (in the
    tight box ``start_box``).  Each common point u of two pieces gets a joint box T_u (Krawczyk
    at the point parameter: one solution) inside both pieces' parallelepipeds, so both hold the
    same pose there.  Returns (pieces, float pose at the end, sign of det J)."""
    pieces = []
    X = np.array(X0, dtype=float)
    joint = start_box
    sign = None
    nedges = len(path) - 1
    h = 0.25
    for e in range(nedges):
        P, Q = path[e], path[e + 1]
        length = math.hypot(float(Q[0] - P[0]), float(Q[1] - P[1]))
        t = 0.0
        while t < 1:
            h = min(h, 1 - t)
            t1 = 1.0 if t + h >= 1 else t + h
            a, b = _lerp(P, Q, Fraction(t)), _lerp(P, Q, Fraction(t1))
            _sq_interval(a, b)          # rho2, rho3 > 0 on the piece
            mid = ((a[0] + b[0]) / 2, (a[1] + b[1]) / 2)
            d = (b[0] - a[0], b[1] - a[1])
            fail, test, chart, end_joint = None, None, None, None
            Xm = model.newton(X, float(mid[0]) ** 2, float(mid[1]) ** 2)
            Xb = None if Xm is None else model.newton(2 * Xm - X, float(b[0]) ** 2,
                                                      float(b[1]) ** 2)
            q = (mid[0] + d[0] / 4, mid[1] + d[1] / 4)
            Xq = None if Xb is None else model.newton((Xm + Xb) / 2, float(q[0]) ** 2,
                                                      float(q[1]) ** 2)
            if Xq is None:
                fail = "Newton's method lost the pose"
            else:
                Xm, Xb, Xq = (model.polish(Z, rho) for Z, rho in ((Xm, mid), (Xb, b), (Xq, q)))
                chart = _chart(model, (X, Xm, Xb, Xq), mid, d, frame)
                if chart is None:
                    fail = "singular Jacobian"
            if fail is None:
                for _ in range(3):
                    test = model.krawczyk(chart, mid, d)
                    if test.proven or test.K is None:
                        break
                    chart = _widen(chart, test.K)
                if not test.proven:
                    fail = "Krawczyk test failed"
                elif sign is not None and (test.det > 0) != (sign > 0):
                    fail = "det J changed sign"
                elif not frame_holds(chart, joint, Fraction(-1, 2)):
                    fail = "the box does not hold the joint box of the previous piece"
                elif not (e == nedges - 1 and t1 == 1.0):
                    tight = model.tight_box(model.refine(Xb, b), b,
                                            JOINT * math.ceil(1 + np.abs(Xb).max()))
                    end_joint = None if tight is None else tight[0]
                    if end_joint is None or not frame_holds(chart, end_joint, Fraction(1, 2)):
                        fail = "no joint box at the piece's end"
            if fail is None:
                if sign is None:
                    sign = 1 if test.det > 0 else -1
                pieces.append(Piece(e + 1, a, b, chart.frame(), test.hull,
                                    (float(test.det.lower()), float(test.det.upper()))))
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


def _match(modes: tuple[Mode, ...], frame, tau) -> Mode | None:
    """The mode whose tight box lies in ``frame`` at ``tau`` when exactly one does."""
    inside = [m for m in modes if frame_holds(frame, m.tight.box, tau)]
    return inside[0] if len(inside) == 1 else None


def follow_path(g: Geometry, rho1, path, start, *, modes: tuple[Mode, ...] | None = None,
                end_modes: tuple[Mode, ...] | None = None, timeout: float | None = None,
                frame: str = "singular", min_piece: float = MIN_PIECE,
                max_pieces: int = MAX_PIECES, _model: SliceModel | None = None) -> Motion:
    """Certify the motion of the pose along the polyline ``path`` (vertices (rho2, rho3), exact
    rationals or their text) of the slice rho1, from the assembly mode ``start`` at path[0] (a
    1-based index into ``modes``, by default ``assembly_modes`` there, or a float pose (x, y,
    c, s) near one).  A closed path (last vertex = first) ends among the same modes; an open
    one among ``end_modes`` (default: ``assembly_modes`` at path[-1]).  ``frame``: the axes of
    the pieces' boxes (``FRAMES``).  Raises ``CertificationError`` naming the piece that cannot
    be certified (e.g. a path through the singular curve, or a mode that meets a fold)."""
    t0 = time.perf_counter()
    v = parse_rho1(rho1)
    path = tuple((parse_positive(a, "rho2"), parse_positive(b, "rho3"))
                 for a, b in path)
    if len(path) < 2 or len(set(path)) < 2:
        raise GeometryError("path: give at least 2 distinct vertices")
    if frame not in FRAMES:
        raise GeometryError(f"frame: expected one of {', '.join(FRAMES)}, got {frame!r}")
    model = _model or SliceModel(g, v)
    if modes is None:
        modes = assembly_modes(g, v, *path[0], timeout=timeout, _model=model)
    closed = path[0] == path[-1]
    if closed:
        end_modes = modes
    elif end_modes is None:
        end_modes = assembly_modes(g, v, *path[-1], timeout=timeout, _model=model)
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
    pieces, Xend, sign = _certify(model, path, X0, mode0.tight.box, scale, frame=frame,
                                  min_piece=min_piece, max_pieces=max_pieces)
    if sign != mode0.detJ_sign:
        raise CertificationError("det J along the path has not the sign of the start mode")
    # the end pose is the unique solution of the last box at path[-1]: the mode whose tight box
    # (a unique solution) lies in it; at most one can, the last box holding one pose
    end_mode = _match(end_modes, pieces[-1].frame, Fraction(1, 2))
    if end_mode is None:
        raise CertificationError("the end pose cannot be matched to one assembly mode")
    # distinct modes are distinct solutions (msolve's isolating boxes), and their tight boxes,
    # the start and end boxes, are disjoint
    changed = closed and end_mode.index != mode0.index
    if changed and not boxes_disjoint(mode0.tight.box, end_mode.tight.box):
        raise CertificationError("the start and end boxes of two different modes overlap")
    return Motion(g, v, path, mode0.tight, end_mode.tight, modes, mode0.index, end_mode.index,
                  tuple(pieces), sign, changed, end_modes=None if closed else end_modes,
                  elapsed_s=time.perf_counter() - t0)
