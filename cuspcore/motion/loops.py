"""Loops aimed at a cusp: a small polygon of leg lengths around a certified cusp of the slice,
found in floats (the real-mode count of the direct kinematics along it), and the certified
assembly-mode changing motion along it (``motion``).  Floats choose the loop; what is claimed
is the motion ``follow_path`` certifies (docs/design.md section 10)."""
from __future__ import annotations

import math
import time
from decimal import Decimal
from fractions import Fraction

import numpy as np

from ..analysis.cusp import cusps as slice_cusps
from ..analysis.cusp import parse_rho1
from ..arith.exact import to_str
from ..errors import CertificationError, GeometryError
from ..kinematics import FloatDK
from ..model import Geometry
from .path import MAX_PIECES, MIN_PIECE, assembly_modes, follow_path
from .pose import SliceModel
from .results import Motion

__all__ = ["loop_around", "motion", "real_mode_count", "RADIUS"]

RADIUS = 0.03                      # largest loop radius, relative to rho1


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
                radius: float | None = None, _dk: FloatDK | None = None):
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
    dk = _dk or FloatDK(g, v)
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
    model = SliceModel(g, v)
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
            mo = follow_path(g, v, path, m.index, modes=modes, min_piece=min_piece,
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
