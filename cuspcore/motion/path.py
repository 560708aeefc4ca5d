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
from ..arith.balls import arb_precision, fmpq
from ..arith.exact import Bounds, parse_rational, to_str
from ..errors import CertificationError, GeometryError
from ..model import VARIABLES, Geometry
from .pose import PREC, SliceModel
from .results import Box4, Mode, Motion, Piece, PoseBox, box_inside, boxes_disjoint

__all__ = ["assembly_modes", "follow_path", "parse_positive", "TIGHT", "MIN_PIECE",
           "MAX_PIECES", "JOINT"]

TIGHT = Fraction(1, 2 ** 100)      # radius of the start / end boxes
MIN_PIECE = 1e-9                   # pieces shorter than this fraction of the loop's radius fail
MAX_PIECES = 5000                  # per motion: beyond this, give up (CertificationError)
GROW, SHRINK = 1.25, 0.6           # step control of the pieces' lengths
INFLATE = 1.5                      # a box: this times the estimated spread of the pose


def _tight_box(model: SliceModel, centre, rho2: Fraction, rho3: Fraction) -> Box4 | None:
    box = tuple((c - TIGHT, c + TIGHT) for c in centre)
    ok, _, _ = model.krawczyk(box, centre, (rho2, rho3), (0, 0))
    return box if ok else None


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
        tight = _tight_box(model, centre, rho2, rho3)
        if tight is None or not box_inside(mbox, tight):
            raise CertificationError(f"an assembly mode at rho=({to_str(v)}, {to_str(rho2)}, "
                                     f"{to_str(rho3)}) has no Krawczyk box around its msolve box")
        sign = 1 if model.detJ([float(c) for c in centre]) > 0 else -1
        found.append((mbox, PoseBox(tight), sign))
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


def _certify(model: SliceModel, path, X0: np.ndarray, start_box: Box4, scale: float, *,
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
                    elif not box_inside(joint, box):
                        fail = "the box does not hold the joint box of the previous piece"
                    elif not (e == nedges - 1 and t1 == 1.0):
                        end_joint = model.point_box(Xb, b, JOINT)
                        if end_joint is None or not box_inside(end_joint, box):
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
    inside = [m for m in modes if box_inside(m.tight.box, box)]
    return inside[0] if len(inside) == 1 else None


def follow_path(g: Geometry, rho1, path, start, *, modes: tuple[Mode, ...] | None = None,
          timeout: float | None = None, min_piece: float = MIN_PIECE,
          max_pieces: int = MAX_PIECES, _model: SliceModel | None = None) -> Motion:
    """Certify the motion of the pose along the closed path ``path`` (vertices (rho2, rho3),
    exact rationals or their text, the last equal to the first) of the slice rho1, from the
    assembly mode ``start`` at path[0] (a 1-based mode index of ``assembly_modes``, or a float
    pose (x, y, c, s) near it).  Raises ``CertificationError`` naming the piece that cannot be
    certified (e.g. a path through the singular curve, or a mode that meets a fold)."""
    t0 = time.perf_counter()
    v = parse_rho1(rho1)
    path = tuple((parse_positive(a, "rho2"), parse_positive(b, "rho3"))
                 for a, b in path)
    if len(path) < 3 or path[0] != path[-1]:
        raise GeometryError("path: give at least 2 distinct vertices and end at the first")
    model = _model or SliceModel(g, v)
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
    if changed and not boxes_disjoint(mode0.tight.box, end_mode.tight.box):
        raise CertificationError("the start and end boxes of two different modes overlap")
    return Motion(g, v, path, mode0.tight, end_mode.tight, modes, mode0.index, end_mode.index,
                  tuple(pieces), sign, changed, elapsed_s=time.perf_counter() - t0)
