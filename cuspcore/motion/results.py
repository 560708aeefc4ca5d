"""What a certified motion is made of: pose boxes, assembly modes, pieces, the motion (data and
views; docs/design.md section 10)."""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from fractions import Fraction

import flint
import numpy as np

from ..analysis.cusp import CuspPoint
from ..arith.balls import PRECISION, arb_precision, ball
from ..arith.exact import Bounds, to_str
from ..model import POSE, Geometry

__all__ = ["Box4", "PoseBox", "Mode", "Frame", "Piece", "Motion", "Refusal", "box_inside",
           "boxes_disjoint", "frame_holds", "motions_table"]


Box4 = tuple[Bounds, Bounds, Bounds, Bounds]


def _box_str(box) -> dict:
    return {v: [to_str(lo), to_str(hi)] for v, (lo, hi) in zip(POSE, box)}


def box_inside(a, b) -> bool:
    """Box a contained in box b (closed)."""
    return all(b[0] <= a[0] and a[1] <= b[1] for a, b in zip(a, b))


def boxes_disjoint(a, b) -> bool:
    return any(x[1] < y[0] or y[1] < x[0] for x, y in zip(a, b))


def frame_holds(frame, box, tau=0) -> bool:
    """The axis box ``box`` (exact bounds) lies in the parallelepiped of ``frame`` at ``tau``
    (a ``Frame``, or any object with its fields, numbers taken exactly): decided in arb, the
    coordinates axes^-1 (box - centre - tau drift - tau^2 bend) enclosed inside [lo, hi]."""
    tau = Fraction(tau)
    centre = [Fraction(c) + tau * Fraction(p) + tau * tau * Fraction(b) if p or b else c
              for c, p, b in zip(frame.centre, frame.drift, frame.bend)]
    if all(frame.axes[i][k] == (i == k) for i in range(4) for k in range(4)):
        q = Fraction
        return all(q(lo) + q(c) <= q(a) and q(b) <= q(hi) + q(c) for (a, b), c, lo, hi in
                   zip(box, centre, frame.lo, frame.hi))
    with arb_precision(PRECISION["motion"]):
        V = flint.arb_mat([[_arb(v) for v in row] for row in frame.axes])
        try:
            W = V.inv()
        except ZeroDivisionError:
            return False
        d = flint.arb_mat([[ball(a, b) - _arb(c)] for (a, b), c in zip(box, centre)])
        u = W * d
        return all(u[k, 0].lower() >= _arb(lo) and u[k, 0].upper() <= _arb(hi)
                   for k, (lo, hi) in enumerate(zip(frame.lo, frame.hi)))


def _arb(v) -> flint.arb:
    return v if isinstance(v, flint.arb) else ball(v)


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
class Frame:
    """The box of poses of a piece, exact: at the piece's parameter tau in [-1/2, 1/2], the
    parallelepiped {centre + tau drift + tau^2 bend + V u : lo <= u <= hi} (V = ``axes``, its
    columns the box's axes; an axis box has V = I, no drift and no bend)."""
    centre: tuple[Fraction, ...]
    axes: tuple[tuple[Fraction, ...], ...]     # axes[i][k]: component i of axis k
    lo: tuple[Fraction, ...]
    hi: tuple[Fraction, ...]
    drift: tuple[Fraction, ...] = (Fraction(0),) * 4
    bend: tuple[Fraction, ...] = (Fraction(0),) * 4

    def hull(self) -> Box4:
        """An exact axis box holding the box at every tau."""
        out = []
        for i, c in enumerate(self.centre):
            zero = Fraction(0)
            lo = c - abs(self.drift[i]) / 2 + min(self.bend[i], zero) / 4
            hi = c + abs(self.drift[i]) / 2 + max(self.bend[i], zero) / 4
            for v, a, b in zip(self.axes[i], self.lo, self.hi):
                lo += min(v * a, v * b)
                hi += max(v * a, v * b)
            out.append((lo, hi))
        return tuple(out)

    def to_dict(self) -> dict:
        return {"centre": [to_str(v) for v in self.centre],
                "axes": [[to_str(v) for v in row] for row in self.axes],
                "lo": [to_str(v) for v in self.lo], "hi": [to_str(v) for v in self.hi],
                "drift": [to_str(v) for v in self.drift], "bend": [to_str(v) for v in self.bend]}


@dataclass(frozen=True)
class Piece:
    """One certified piece: the path from ``a`` to ``b`` (points (rho2, rho3), exact) and the
    parallelepiped ``frame`` holding exactly one solution for every leg lengths of the piece."""
    edge: int
    a: tuple[Fraction, Fraction]
    b: tuple[Fraction, Fraction]
    frame: Frame                   # the Krawczyk box (K inside its interior, in its coordinates)
    enclosure: Box4                # the axis hull of centre + V K: holds the pose; det J != 0
    detJ: tuple[float, float]      # det J at a point of the enclosure (its sign holds on it)

    @property
    def box(self) -> Box4:
        """The axis hull of the piece's parallelepiped (it holds the pose)."""
        return self.frame.hull()

    def to_dict(self) -> dict:
        return {"edge": self.edge, "from": [to_str(v) for v in self.a],
                "to": [to_str(v) for v in self.b], "frame": self.frame.to_dict(),
                "box": _box_str(self.box), "enclosure": _box_str(self.enclosure),
                "detJ": list(self.detJ)}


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
    end_modes: tuple[Mode, ...] | None = None    # an open path: the modes at its last vertex
    cusp_index: int | None = None
    cusp: CuspPoint | None = None
    radius: float | None = None
    crossings: int | None = None     # float observation: real-mode count changes along the loop
    region_width: float | None = None  # the cusp region's angle at the loop's radius (floats)
    elapsed_s: float = 0.0
    certified: bool = True

    def reversed(self) -> "Motion":
        """The same certified pieces read from the end to the start: the motion back along
        the reversed path (each box at tau is the box at -tau: the drift changes sign)."""
        n = len(self.path) - 1
        pieces = tuple(Piece(n + 1 - p.edge, p.b, p.a, replace(p.frame, drift=tuple(
            -v for v in p.frame.drift)), p.enclosure, p.detJ) for p in reversed(self.pieces))
        closed = self.end_modes is None
        modes = self.modes if closed else self.end_modes
        return replace(self, path=self.path[::-1], start=self.end, end=self.start,
                       modes=modes, start_mode=self.end_mode, end_mode=self.start_mode,
                       pieces=pieces, end_modes=None if closed else self.modes,
                       cusp_index=None, cusp=None, radius=None, crossings=None,
                       region_width=None)

    def then(self, other: "Motion") -> "Motion":
        """This motion followed by ``other``, which starts where this one ends (the same leg
        lengths and the same tight box of the same mode: both motions' boxes hold it, so the
        pose is the same there).  A path that ends where it began ends among its first
        modes."""
        if self.path[-1] != other.path[0] or self.end.box != other.start.box:
            raise ValueError("the motions do not meet: another point or another mode")
        if self.detJ_sign != other.detJ_sign:
            raise ValueError("the motions have opposite signs of det J")
        offset = len(self.path) - 1
        pieces = self.pieces + tuple(replace(p, edge=p.edge + offset) for p in other.pieces)
        path = self.path + other.path[1:]
        last = other.end_modes if other.end_modes is not None else other.modes
        closed = path[0] == path[-1]
        end_mode = other.end_mode
        if closed:
            match = [m.index for m in self.modes if m.tight.box == other.end.box]
            if len(match) != 1:
                raise ValueError("the end pose is not one of the start modes' boxes")
            end_mode = match[0]
        return Motion(self.geometry, self.rho1, path, self.start, other.end, self.modes,
                      self.start_mode, end_mode, pieces, self.detJ_sign,
                      closed and end_mode != self.start_mode,
                      end_modes=None if closed else last,
                      elapsed_s=self.elapsed_s + other.elapsed_s)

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
            "crossings": self.crossings, "region_width": self.region_width,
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
        if self.cusp_index is not None:
            what += (f"; the loop winds once around cusp #{self.cusp_index} and around no other "
                     "cusp of the slice (exact, with the cusps' certified boxes)")
        if self.end_modes is not None:
            return what + (f"; it ends, at the other end of the path, in mode {self.end_mode} "
                           "of the modes there")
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
        X += [[float(c) for c in p.frame.centre] for p in self.pieces]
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


@dataclass(frozen=True)
class Refusal:
    """No certified motion around cusp ``cusp_index`` of the slice rho1, and why (every
    reason tried; the CLI's exit status 3)."""
    geometry: Geometry
    rho1: Fraction
    cusp_index: int
    cusp: CuspPoint
    reason: str
    elapsed_s: float = 0.0
    certified: bool = False

    def to_dict(self) -> dict:
        return {"geometry": self.geometry.as_strings(), "rho1": to_str(self.rho1),
                "cusp": {"index": self.cusp_index, "rho2": self.cusp.rho2,
                         "rho3": self.cusp.rho3},
                "certified": False, "reason": self.reason, "elapsed_s": self.elapsed_s}


def motions_table(found) -> str:
    """One line per cusp of a slice (``loops.motions``): certified with its pieces, loop depth,
    modes and seconds, or refused with the reason."""
    if not found:
        return "no cusps"
    first = found[0]
    lines = [f"Robot {first.geometry}", f"slice rho1 = {to_str(first.rho1)}: {len(found)} cusps",
             f"  {'cusp':>4}  {'rho2':>10}  {'rho3':>10}  {'certified':>9}  {'pieces':>6}  "
             f"{'depth':>8}  {'modes':>7}  {'s':>6}"]
    for m in found:
        head = f"  {m.cusp_index:4d}  {m.cusp.rho2:10.5f}  {m.cusp.rho3:10.5f}"
        if m.certified:
            lines.append(f"{head}  {'yes':>9}  {len(m.pieces):6d}  {m.radius:8.2g}  "
                         f"{f'{m.start_mode}->{m.end_mode}/{len(m.modes)}':>7}  "
                         f"{m.elapsed_s:6.2f}")
        else:
            lines.append(f"{head}  {'NO':>9}  {'-':>6}  {'-':>8}  {'-':>7}  {m.elapsed_s:6.2f}"
                         f"  {m.reason[:300]}")
    ok = sum(1 for m in found if m.certified)
    lines.append(f"certified {ok} of {len(found)}: each a loop winding once around its cusp alone, "
                 "every piece a Krawczyk box (docs/design.md section 10)")
    return "\n".join(lines)
