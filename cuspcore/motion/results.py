"""What a certified motion is made of: pose boxes, assembly modes, pieces, the motion (data and
views; docs/design.md section 10)."""
from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from ..analysis.cusp import CuspPoint
from ..arith.exact import Bounds, to_str
from ..model import POSE, Geometry

__all__ = ["Box4", "PoseBox", "Mode", "Piece", "Motion", "box_inside", "boxes_disjoint"]


Box4 = tuple[Bounds, Bounds, Bounds, Bounds]


def _box_str(box) -> dict:
    return {v: [to_str(lo), to_str(hi)] for v, (lo, hi) in zip(POSE, box)}


def box_inside(a, b) -> bool:
    """Box a contained in box b (closed)."""
    return all(b[0] <= a[0] and a[1] <= b[1] for a, b in zip(a, b))


def boxes_disjoint(a, b) -> bool:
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
