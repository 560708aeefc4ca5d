"""Loops aimed at a cusp: a small polygon of leg lengths around a certified cusp of the slice,
designed from the cusp's local geometry in floats (the two branches of the singular curve at
the cusp, ``branches``), and the certified assembly-mode changing motion along it (``motion``,
``motions`` for every cusp of a slice).  Floats choose the loop; what is claimed is the motion
``follow_path`` certifies, and that the loop winds around this cusp and no other (exact, from
the cusps' certified boxes; docs/design.md section 10)."""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from decimal import Decimal
from fractions import Fraction

import numpy as np

from ..analysis.cusp import cusps as slice_cusps
from ..analysis.cusp import parse_rho1
from ..arith.exact import to_str
from ..errors import CertificationError, GeometryError
from ..kinematics import FloatDK
from ..model import Geometry
from .branches import CuspBranches, trace_branches
from .path import MAX_PIECES, MIN_PIECE, assembly_modes, follow_path
from .pose import SliceModel
from .results import Motion, Refusal

__all__ = ["Loop", "loop_around", "winding", "motion", "loop_motion", "motions",
           "real_mode_count", "RADIUS"]

RADIUS = 0.03          # largest loop radius, relative to rho1
NEIGHBOUR = 0.45       # largest loop radius, relative to the distance to the nearest other cusp
SHRINKS = 16           # loop radii looked at, each a third of the one before
TRIES = 3              # loops certified at most (those the other branches do not cross)
WIDE, NARROW = 8.0, 3.0  # a loop's half-width, in half-widths of the cusp region at its tip
BEHIND = 1.0           # how far the loop goes behind the cusp, in its depth into the region
BACK_WIDTH = 1.0       # its half-width there, in half-widths of the region at its tip


def real_mode_count(g: Geometry, rho1, points) -> np.ndarray:
    """Float count of the real assembly modes at the (rho2, rho3) ``points`` (steering and
    display only)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    return FloatDK(g, parse_rho1(rho1)).count(pts[:, 0], pts[:, 1])


def _transitions(counts: np.ndarray) -> list[int]:
    """Where the (cyclic) sequence of counts changes."""
    return [i for i in range(len(counts)) if counts[i] != counts[i - 1]]


def _decimal(x: float, places: int) -> Fraction:
    return Fraction(Decimal(repr(round(x, places))))


def _sample_path(path, per_edge: int) -> np.ndarray:
    out = []
    for p, q in zip(path, path[1:]):
        for t in np.linspace(0, 1, per_edge, endpoint=False):
            out.append((float(p[0]) + t * float(q[0] - p[0]), float(p[1]) + t * float(q[1] - p[1])))
    return np.array(out)


@dataclass(frozen=True)
class Loop:
    """A closed polygon around one cusp, chosen in floats: ``path`` (rational vertices, the
    last equal to the first), its depth into the cusp region (``radius``: the distance from
    the cusp to its first vertex, on the region's bisector, ``bisector``), its half-width
    across the cusp's tangent (``half_width``), the region's angular ``width`` at the first
    vertex (from the traced branches); ``crossings``: how often the float count of real modes
    changes along it (an observation: 2 when only the cusp's own branches cross it)."""
    path: tuple[tuple[Fraction, Fraction], ...]
    radius: float
    half_width: float
    bisector: float
    width: float
    crossings: int


def _largest_radius(g: Geometry, v: Fraction, points, k: int) -> float:
    p = points[k - 1]
    others = [math.hypot(q.rho2 - p.rho2, q.rho3 - p.rho3)
              for i, q in enumerate(points) if i != k - 1]
    return min([NEIGHBOUR * d for d in others] + [0.25 * p.rho2, 0.25 * p.rho3,
                                                   RADIUS * float(v)])


def loop_around(g: Geometry, rho1, points, k: int, *, radius: float | None = None,
                spread: float = WIDE, _branches: CuspBranches | None = None,
                _dk: FloatDK | None = None) -> Loop:
    """A closed polygon of rational vertices around cusp ``k`` (1-based) of ``points`` (the
    slice's cusps, as ``cusps()`` gives them), aimed at the cusp's local geometry: a
    rectangle along the cusp's tangent (the bisector of its region, the narrow sector between
    the two branches of the singular curve at the cusp), from ``radius`` into the region (its
    first vertex, in the middle of the region) back to BEHIND * ``radius`` behind the cusp,
    and ``spread`` times the region's half-width at ``radius`` on each side (at most 0.7
    ``radius``): it crosses each branch once and keeps close to them, away from the other
    branches of the slice.  ``radius``: by default the smallest of NEIGHBOUR times the distance
    to the nearest other cusp, a quarter of rho2 and rho3, RADIUS * rho1 and 0.8 times the
    distance both branches reach from the cusp.  Decimals: enough to keep the first vertex
    well inside the region.  Raises ``CertificationError`` when the branches do not reach
    ``radius``.  Floats only: what is certified is the motion along the path."""
    v = parse_rho1(rho1)
    p = points[k - 1]
    largest = _largest_radius(g, v, points, k)
    branches = _branches or trace_branches(g, v, p, (largest if radius is None else radius) / 0.8)
    r = min(largest, 0.8 * branches.reach) if radius is None else float(radius)
    region = branches.region(r) if r > 0 else None
    if region is None:
        raise CertificationError(f"cusp #{k}: its branches of the singular curve reach "
                                 f"{branches.reach:.3g} from it, not the loop's radius {r:.3g}")
    bisector, width = region
    half = r * math.tan(width / 2)             # the region's half-width at the first vertex
    h = min(spread * half, 0.7 * r)
    # the first vertex is `half` from the branches: round far below that
    places = max(6, int(math.ceil(-math.log10(max(half, 1e-300)))) + 3)
    c = np.array([p.rho2, p.rho3])
    u = np.array([math.cos(bisector), math.sin(bisector)])
    n = np.array([-u[1], u[0]])
    # behind the cusp as far as into the region: the local mode there is as well
    # conditioned as at the first vertex (e ~ r in the local model), not as close to the cusp
    back, hb = BEHIND * r, min(BACK_WIDTH * half, h)
    corners = [c + r * u, c + r * u + h * n, c - back * u + hb * n, c - back * u - hb * n,
               c + r * u - h * n]
    pts = [(_decimal(float(q[0]), places), _decimal(float(q[1]), places)) for q in corners]
    path = tuple(pts) + (pts[0],)
    dk = _dk or FloatDK(g, v)
    crossings = len(_transitions(dk.count(*_sample_path(path, 128).T)))
    return Loop(path, r, h, bisector, width, crossings)


def _side(p, q, x) -> Fraction:
    return (q[0] - p[0]) * (x[1] - p[1]) - (x[0] - p[0]) * (q[1] - p[1])


def winding(path, box) -> int | None:
    """The winding number of the closed polygon ``path`` (exact vertices) around the exact box
    ``box`` = (rho2 bounds, rho3 bounds), or None when an edge may meet the box (undecided):
    exact rational arithmetic."""
    corners = [(a, b) for a in box[0] for b in box[1]]
    for p, q in zip(path, path[1:]):
        sides = [_side(p, q, x) for x in corners]
        apart = (all(s > 0 for s in sides) or all(s < 0 for s in sides)
                 or max(p[0], q[0]) < box[0][0] or min(p[0], q[0]) > box[0][1]
                 or max(p[1], q[1]) < box[1][0] or min(p[1], q[1]) > box[1][1])
        if not apart:
            return None
    x = corners[0]
    wn = 0
    for p, q in zip(path, path[1:]):
        if p[1] <= x[1] < q[1] and _side(p, q, x) > 0:
            wn += 1
        elif q[1] <= x[1] < p[1] and _side(p, q, x) < 0:
            wn -= 1
    return wn


def _check_winding(path, points, k: int) -> None:
    """The loop winds once around cusp k and around no other cusp (exact), else
    ``CertificationError`` naming the cusp."""
    for i, q in enumerate(points, 1):
        w = winding(path, (q.rho2_box, q.rho3_box))
        if w is None:
            raise CertificationError(f"cusp #{k}: the loop passes through the box of cusp #{i}")
        if (i == k) != (abs(w) == 1) or (i != k and w != 0):
            raise CertificationError(f"cusp #{k}: the loop would {'not ' if i == k else ''}wind "
                                     f"around cusp #{i} (winding number {w})")


def motion(g: Geometry, rho1, cusp_index: int, *, points=None, timeout: float | None = None,
           radius: float | None = None, frame: str = "singular",
           min_piece: float = MIN_PIECE, max_pieces: int = MAX_PIECES) -> Motion:
    """The certified assembly-mode changing motion around cusp ``cusp_index`` (1-based, in the
    order of ``cusps(g, rho1)``) of the slice rho1.  Loops aimed at the cusp (``loop_around``)
    are looked at from the largest depth down, each a third of the one before (SHRINKS of
    them), at two half-widths (WIDE, NARROW); a loop along which the float count of modes
    changes other than twice (another branch crosses it) is passed over, unless ``radius`` (the
    only depth then) is given.  A loop must wind once around this cusp and around no other
    (exact, ``winding``); then the modes at its first vertex (``assembly_modes``) are followed
    (``follow_path``) from the two outer local modes (of the three nearest the cusp pose, the
    two that share the sign of det J), then the others; TRIES loops at most.  ``points``: the
    slice's cusps, if already computed; ``frame``: the pieces' boxes (``path.FRAMES``).
    Raises ``CertificationError`` when no motion can be certified (exit status 3 of the CLI),
    with every reason; ``GeometryError`` for a bad index."""
    return loop_motion(g, rho1, cusp_index, points=points, timeout=timeout, radius=radius,
                       frame=frame, min_piece=min_piece, max_pieces=max_pieces)[0]


def loop_motion(g: Geometry, rho1, cusp_index: int, *, points=None, timeout=None,
                radius: float | None = None, frame: str = "singular",
                min_piece: float = MIN_PIECE, max_pieces: int = MAX_PIECES,
                _model: SliceModel | None = None, _dk: FloatDK | None = None):
    """``motion``, with the ``Loop`` it goes along and the cusp's ``CuspBranches``."""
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
    model = _model or SliceModel(g, v)
    dk = _dk or FloatDK(g, v)
    largest = _largest_radius(g, v, points, cusp_index) if radius is None else float(radius)
    branches = trace_branches(g, v, p, largest / 0.8)
    if radius is not None:
        radii = [float(radius)]
    else:
        first = min(largest, 0.8 * branches.reach)
        radii = [first / 3 ** i for i in range(SHRINKS)]
    errors, tried = [], 0
    for r, spread in ((r, spread) for r in radii for spread in (WIDE, NARROW)):
        try:
            loop = loop_around(g, v, points, cusp_index, radius=r, spread=spread,
                               _branches=branches, _dk=dk)
            if loop.crossings != 2:
                note = (f"radius {r:.3g}, half-width {loop.half_width:.3g}: the float count of "
                        f"modes changes {loop.crossings} times along the loop (another branch "
                        "of the singular curve crosses it)")
                errors.append(note)
                if radius is None:
                    continue
            _check_winding(loop.path, points, cusp_index)
        except CertificationError as exc:
            errors.append(str(exc))
            continue
        mo = _certify_loop(g, v, loop, p, model, errors, timeout=timeout, frame=frame,
                           min_piece=min_piece, max_pieces=max_pieces)
        if mo is not None:
            return replace(mo, cusp_index=cusp_index, cusp=p, radius=loop.radius,
                           crossings=loop.crossings, region_width=loop.width,
                           elapsed_s=time.perf_counter() - t0), loop, branches
        tried += 1
        if tried == TRIES:
            break
    raise CertificationError(f"cusp #{cusp_index} at rho1={to_str(v)}: no certified assembly-mode "
                             f"changing motion around it ({'; '.join(errors)})")


def _certify_loop(g, v, loop: Loop, p, model, errors: list, **kw) -> Motion | None:
    """The certified mode-changing motion along ``loop`` from the first mode that gives one,
    or None (the reasons appended to ``errors``)."""
    timeout = kw.pop("timeout")
    modes = assembly_modes(g, v, *loop.path[0], timeout=timeout, _model=model)
    cusp_pose = np.array([p.B1x, p.B1y, p.alpha_x, p.alpha_y])
    weight = np.array([1 / float(v), 1 / float(v), 1.0, 1.0])

    def dist(m):
        return float(np.linalg.norm((np.array(list(m.tight.pose.values())) - cusp_pose) * weight))
    local = sorted(modes, key=dist)[:3]
    if len(local) < 3:
        errors.append(f"radius {loop.radius:.3g}: fewer than 3 assembly modes at the loop's start")
        return None
    # the two outer local modes share the sign of det J; the middle one has the other sign.
    # They are tried first; then the other modes, nearest the cusp pose first (the three
    # nearest modes may not be the local ones when the loop is not small at the cusp's scale)
    signs = [m.detJ_sign for m in local]
    outer = [m for m in local if signs.count(m.detJ_sign) == 2] or local
    rest = [m for m in sorted(modes, key=dist) if m not in outer]
    for m in outer + rest:
        try:
            mo = follow_path(g, v, loop.path, m.index, modes=modes, _model=model, **kw)
        except CertificationError as exc:
            errors.append(f"radius {loop.radius:.3g}, from mode {m.index}: {exc}")
            continue
        if mo.mode_changed:
            return mo
        errors.append(f"radius {loop.radius:.3g}, from mode {m.index}: the loop returns to the "
                      "same mode")
    return None


def motions(g: Geometry, rho1, *, points=None, timeout: float | None = None,
            **kw) -> tuple[Motion | Refusal, ...]:
    """``motion`` around every cusp of the slice rho1, in the order of ``cusps``: a Motion, or
    a ``Refusal`` with the reason (never a silent drop); empty for a slice without cusps."""
    v = parse_rho1(rho1)
    if points is None:
        points = slice_cusps(g, v, timeout=timeout)
    out = []
    for k in range(1, len(points) + 1):
        t0 = time.perf_counter()
        try:
            out.append(motion(g, v, k, points=points, timeout=timeout, **kw))
        except CertificationError as exc:
            out.append(Refusal(g, v, k, points[k - 1], str(exc),
                               elapsed_s=time.perf_counter() - t0))
    return tuple(out)
