"""The assembly modes at one leg-length point of a slice, joined by certified motions through
loops around the slice's cusps (``mode_graph``; docs/design.md section 10).

For each cusp, the leg lengths go from the graph's point to the loop's first vertex along a
path planned around the singular curve (``approach``), around the loop, and back: a closed
path.  Every mode at the point is followed along it (certified); where the path avoids the
singular curve every mode reaches the cusp region, and the two that arrive as the cusp's outer
local modes are exchanged by the loop."""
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
from .approach import approach_path, slice_regions
from .branches import trace_branches
from .loops import _decimal, loop_motion
from .path import MAX_PIECES, assembly_modes, follow_path, parse_positive
from .pose import SliceModel
from .results import Mode, Motion
from .torus import SliceTorus, aspects

__all__ = ["ModeEdge", "ModePair", "ModeGraph", "mode_graph", "base_point"]


@dataclass(frozen=True)
class ModeEdge:
    """The certified closed motion ``motion`` from mode ``start`` of the graph's point: along
    the approach path to the loop around cusp ``cusp``, around the loop, and back (along the
    approach path, or along another certified path back), ending on mode ``end`` (the same
    mode if the loop does not change it)."""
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
class ModePair:
    """Two modes of the graph's point: ``joined`` (proven: a chain of certified edges, or
    ``apart``: proven never joined, their det J having opposite signs) and why."""
    a: int
    b: int
    joined: bool
    apart: bool
    reason: str

    def to_dict(self) -> dict:
        return {"modes": [self.a, self.b], "joined": self.joined, "apart": self.apart,
                "reason": self.reason}


@dataclass(frozen=True)
class ModeGraph:
    """The assembly modes at the leg lengths (rho1, ``at``) and, for each cusp of the slice and
    each of those modes, the certified closed motion through the loop around the cusp
    (``edges``), or why it could not be certified (``failures``: (cusp, mode or None when the
    loop itself was refused, reason)).  ``aspects``: for each mode, its aspect in the float
    picture of the slice's torus (a component of det J != 0; None when undecided), used only
    to explain the pairs that are not joined.

    An edge from mode i to mode j != i proves that i and j are joined by a non-singular motion
    of the slice (``components``: the classes of that relation).  Two modes whose det J have
    opposite signs are proven never joined (det J keeps its sign along a non-singular motion;
    the signs are certified).  Other modes in different components are *not* proven apart
    (``pairs``)."""
    geometry: Geometry
    rho1: Fraction
    at: tuple[Fraction, Fraction]
    modes: tuple[Mode, ...]
    edges: tuple[ModeEdge, ...]
    failures: tuple[tuple[int, int | None, str], ...] = field(default=())
    aspects: tuple[int | None, ...] = field(default=())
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

    def pairs(self) -> list[ModePair]:
        """Every pair of modes: joined (proven), apart (proven) or neither, with the reason."""
        comp = {i: k for k, c in enumerate(self.components()) for i in c}
        via: dict[tuple[int, int], list[int]] = {}
        for e in self.edges:
            if e.start != e.end:
                via.setdefault(tuple(sorted((e.start, e.end))), []).append(e.cusp)
        out = []
        for m in self.modes:
            for n in self.modes:
                if n.index <= m.index:
                    continue
                a, b = m.index, n.index
                if comp[a] == comp[b]:
                    cusps = via.get((a, b))
                    why = (f"a certified motion through the loop around cusp #{cusps[0]}"
                           if cusps else "a chain of certified motions through the loops")
                    out.append(ModePair(a, b, True, False, why))
                elif m.detJ_sign != n.detJ_sign:
                    out.append(ModePair(a, b, False, True, "det J has opposite signs at the two "
                                        "modes (certified) and keeps its sign along any "
                                        "non-singular motion"))
                else:
                    sa, sb = (self.aspects[i - 1] if self.aspects else None for i in (a, b))
                    if sa is not None and sb is not None and sa != sb:
                        why = ("not proven apart; in the float picture of the slice's torus "
                               "they lie in different aspects (components of det J != 0), so "
                               "no non-singular motion of the slice is expected to join them")
                    else:
                        why = ("not proven either way: no certified motion through these loops "
                               "joins them" + (" (in the float picture they lie in the same "
                                              "aspect of the slice's torus)"
                                              if sa is not None and sa == sb else ""))
                    out.append(ModePair(a, b, False, False, why))
        return out

    def to_dict(self) -> dict:
        return {"geometry": self.geometry.as_strings(), "rho1": to_str(self.rho1),
                "at": [to_str(self.at[0]), to_str(self.at[1])],
                "modes": [m.to_dict() for m in self.modes],
                "edges": [e.to_dict() for e in self.edges],
                "components": self.components(),
                "pairs": [p.to_dict() for p in self.pairs()],
                "failures": [{"cusp": k, "mode": i, "error": e} for k, i, e in self.failures],
                "certified": True,
                "proven": "each edge: a certified non-singular motion (Krawczyk boxes, as for "
                          "one motion) from its mode to its end mode at the same leg lengths; "
                          "components: modes joined by such motions; pairs with apart = true: "
                          "certified opposite signs of det J, never joined; other pairs: not "
                          "proven either way",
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
        lines.append("pairs of modes:")
        for p in self.pairs():
            word = "joined" if p.joined else "apart" if p.apart else "open"
            lines.append(f"  {p.a} - {p.b}  {word}: {p.reason}")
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
    ``base_point``'s choice).  For each cusp (``cusps``: 1-based indices, default all): its
    certified loop (``loops.loop_motion``), an approach path from ``at`` to the loop's first
    vertex planned around the singular curve (``approach.approach_path``), and for every mode
    at ``at`` the certified motion along the approach (``follow_path``), then around the loop
    (the loop's own motion, reversed, or certified from the mode reached), then back along the
    approach of the mode that arrived there (reversed), else along the approach reversed
    (certified again).  ``points``: the slice's cusps, if already computed.  A motion that
    cannot be certified is a failure with its reason, not an edge."""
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
    regions = slice_regions(dk, [(float(at[0]), float(at[1]))] + [(p.rho2, p.rho3)
                                                                  for p in points])
    kw = dict(modes=modes, max_pieces=max_pieces, _model=model)
    edges, failures = [], []
    for k in which:
        try:
            loop, design, _ = loop_motion(g, v, k, points=points, timeout=timeout,
                                                 max_pieces=max_pieces, _model=model, _dk=dk)
        except CertificationError as exc:
            failures.append((k, None, str(exc)))
            continue
        # the approach enters the cusp region through its mouth: trace its branches that far
        far = trace_branches(g, v, points[k - 1], regions.extent)
        path = approach_path(at, design, far, regions)
        arrived = {}                          # mode at `at` -> its certified approach
        for m in modes:
            try:
                arrived[m.index] = follow_path(g, v, path, m.index, end_modes=loop.modes,
                                               **kw)
            except CertificationError as exc:
                failures.append((k, m.index, f"on the approach to the loop: {exc}"))
        by_end = {a.end_mode: a for a in arrived.values()}
        for i, a in arrived.items():
            try:
                edges.append(ModeEdge(k, i, *_through_loop(g, v, a, loop, by_end, kw)))
            except CertificationError as exc:
                failures.append((k, i, str(exc)))
    labels = aspects(SliceTorus(g, v), [list(m.tight.pose.values()) for m in modes])
    return ModeGraph(g, v, at, modes, tuple(edges), tuple(failures), tuple(labels),
                     time.perf_counter() - t0)


def _through_loop(g, v, approach: Motion, loop: Motion, by_end: dict, kw) -> tuple[int, Motion]:
    """The mode the certified ``approach`` reaches at the loop's first vertex, followed around
    ``loop`` and back to the graph's point: (end mode, the whole closed motion)."""
    e = approach.end_mode
    if e == loop.start_mode:
        around = loop
    elif e == loop.end_mode:
        around = loop.reversed()
    else:
        try:
            around = follow_path(g, v, loop.path, e, modes=loop.modes, _model=kw["_model"],
                                 max_pieces=kw["max_pieces"])
        except CertificationError as exc:
            raise CertificationError(f"reaches mode {e} at the loop's start (not one of the two "
                                     f"outer local modes {loop.start_mode}, {loop.end_mode}), "
                                     f"whose loop meets the singular curve: {exc}") from None
    back = by_end.get(around.end_mode)
    if back is not None:
        back = back.reversed()
    else:
        try:
            back = follow_path(g, v, approach.path[::-1], around.end_mode, modes=loop.modes,
                               end_modes=kw["modes"], _model=kw["_model"],
                               max_pieces=kw["max_pieces"])
        except CertificationError as exc:
            raise CertificationError(f"after the loop (mode {around.end_mode} at its start) the "
                                     f"way back meets the singular curve: {exc}") from None
    whole = approach.then(around).then(back)
    return whole.end_mode, whole
