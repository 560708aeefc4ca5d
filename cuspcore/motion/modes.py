"""The assembly modes at one leg-length point of a slice, joined by certified motions along
loops around the slice's cusps (``mode_graph``; docs/design.md section 10)."""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from ..analysis.cusp import cusps as slice_cusps
from ..analysis.cusp import parse_rho1
from ..arith.exact import to_str
from ..errors import CertificationError, GeometryError
from ..kinematics import FloatDK
from ..model import Geometry
from .loops import _decimal, loop_around
from .path import MAX_PIECES, assembly_modes, follow_path, parse_positive
from .pose import SliceModel
from .results import Mode, Motion

__all__ = ["ModeEdge", "ModeGraph", "mode_graph", "base_point"]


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


def base_point(g: Geometry, rho1, points, *, grid: int = 41, _dk: FloatDK | None = None):
    """A rational leg-length point (rho2, rho3) for ``mode_graph``: on a ``grid`` x ``grid``
    lattice over the cusps' bounding box (enlarged by half), the point with the most real
    assembly modes whose neighbours at a fifth of the step have as many (away from the singular
    curve), nearest the cusps' centre; 4 decimals.  Floats: a choice, not a claim."""
    v = parse_rho1(rho1)
    dk = _dk or FloatDK(g, v)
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
    dk = FloatDK(g, v)
    if at is None:
        at = base_point(g, v, points, _dk=dk)
    at = (parse_positive(at[0], "rho2"), parse_positive(at[1], "rho3"))
    model = SliceModel(g, v)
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
                mo = follow_path(g, v, path, m.index, modes=modes, max_pieces=max_pieces,
                           _model=model)
            except CertificationError as exc:
                failures.append((k, m.index, str(exc)))
                continue
            edges.append(ModeEdge(k, mo.start_mode, mo.end_mode, mo))
    return ModeGraph(g, v, at, modes, tuple(edges), tuple(failures),
                     time.perf_counter() - t0)
