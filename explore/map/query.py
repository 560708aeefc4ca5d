"""What a stored map says at one point of its plane (``explore map FILE --query x=V,y=W``).

Answers from the stored regions and vertices only (nothing is computed): the region holding the
point, its count and how that count is known, and the nearest boundary vertex.  ``verify``
adds an exact analysis at the point and whether it agrees.
"""
from __future__ import annotations

import math
from fractions import Fraction
from pathlib import Path

import shapely
import shapely.geometry
from shapely.geometry import Point

from ..dataset.sealed import Damaged
from ..study.design import exact_str
from .regions import read_regions, read_vertices

__all__ = ["MapNotDrawn", "parse_point", "query", "format_query"]


class MapNotDrawn(LookupError):
    """The map has no stored regions (not run yet, quadtree, or damaged files)."""


def parse_point(text: str, m) -> dict[str, Fraction]:
    """``x=V,y=W`` (the map's axes, exact decimals or p/q) as exact values; ``ValueError``
    naming what is wrong."""
    out = {}
    for item in text.split(","):
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or name not in (m.x, m.y):
            raise ValueError(f"--query: expected {m.x}=V,{m.y}=W, got {item.strip()!r}")
        try:
            out[name] = Fraction(value.strip())
        except (ValueError, ZeroDivisionError):
            raise ValueError(f"--query: {name}: not a number: {value.strip()!r}") from None
    missing = [a for a in (m.x, m.y) if a not in out]
    if missing:
        raise ValueError(f"--query: {missing[0]} is missing (expected {m.x}=V,{m.y}=W)")
    for a in (m.x, m.y):
        lo, hi = m.study.params[a].range
        if not lo <= out[a] <= hi:
            raise ValueError(f"--query: {a}={float(out[a]):g} is outside the map's range "
                             f"[{float(lo):g}, {float(hi):g}]")
    return out


def query(path, m, point: dict[str, Fraction], *, verify: bool = False,
          timeout: float | None = None) -> dict:
    """The stored map's answer at ``point`` ({x: V, y: W}): ``max_cusps`` (None on a boundary,
    nearer to a curve's polyline than that polyline's tolerance there (``distance_to_curve``,
    ``curve_tolerance``: fractions of the frame; see ``_near_curve``), in a region without a
    count, or in a region that disagrees with its seed lines; the region's count is then
    ``region_max_cusps``), ``region``, ``how`` (what establishes the count), ``thin``,
    ``agrees`` (the region against its seed lines), the nearest boundary vertex and its
    distance (in the plane's units); with ``verify`` also the exact analysis there
    (``exact_max_cusps``, ``verified``).  ``MapNotDrawn`` when there is no stored map."""
    try:
        regions, vertices = read_regions(path), read_vertices(path)
    except Damaged as exc:
        raise MapNotDrawn(f"{Path(path)}: the stored map cannot be used ({exc}); run `explore "
                          "map` again") from None
    if not regions:
        raise MapNotDrawn(f"{Path(path)}: no map drawn from its boundaries here yet (run "
                          "`explore map` first)")
    x, y = float(point[m.x]), float(point[m.y])
    p = Point(x, y)
    # the regions tile the frame: a point inside one is covered by it alone, a point on a curve
    # between two by both (on the frame's own edge, by one: it has that region's count)
    covering = [r for r in regions if shapely.from_wkt(r["polygon"]).covers(p)]
    hit = covering[0] if len(covering) == 1 else None
    on_edge = len(covering) > 1
    out = {m.x: exact_str(point[m.x]), m.y: exact_str(point[m.y])}
    lo_hi = [tuple(float(v) for v in m.study.params[a].range) for a in (m.x, m.y)]
    to_unit = lambda a, b: ((a - lo_hi[0][0]) / (lo_hi[0][1] - lo_hi[0][0]),  # noqa: E731
                            (b - lo_hi[1][0]) / (lo_hi[1][1] - lo_hi[1][0]))
    close = _near_curve(vertices or [], to_unit(x, y), to_unit)
    if close is not None:
        out["distance_to_curve"], out["curve_tolerance"] = close[1], close[2]
    if hit is None:
        out.update(max_cusps=None, region=None, how="on a boundary of the stored regions"
                   if on_edge else "in no stored region (a face without a sample point)")
    elif close is not None and close[1] <= close[2]:
        out.update(max_cusps=None, region=hit["region"], region_max_cusps=hit["max_cusps"],
                   thin=hit["thin"], agrees=hit["agrees"],
                   how=f"near a boundary: {close[1]:.2g} of the frame from curve {close[0]}'s "
                       f"polyline, which may be off the curve by ~{close[2]:.2g} there (its "
                       "chords between certified vertices, floats); the side is not known")
    elif not hit["agrees"]:
        # a seed family contradicts the region somewhere: a boundary is missing inside it, so
        # its count is known at its sample point only, not at this point
        out.update(max_cusps=None, region=hit["region"], region_max_cusps=hit["max_cusps"],
                   thin=hit["thin"], agrees=False,
                   how=f"in region {hit['region']}, which disagrees with its seed lines (a "
                       f"boundary is missing inside it): its count {hit['max_cusps']} holds at "
                       "its sample point, not across it")
    else:
        out.update(max_cusps=hit["max_cusps"], region=hit["region"], how=hit["certified_by"],
                   thin=hit["thin"], agrees=True)
    if vertices:
        near = min(vertices, key=lambda v: (v["x_float"] - x) ** 2 + (v["y_float"] - y) ** 2)
        out["nearest_vertex"] = {k: near[k] for k in ("curve", "seq", "x", "y", "kind",
                                                      "certified")}
        out["distance_to_vertex"] = float(((near["x_float"] - x) ** 2
                                           + (near["y_float"] - y) ** 2) ** 0.5)
    if verify:
        from cuspcore import Geometry, analyze
        values = {f: v for f, v in m.design(0, 0).items()}
        values.update(point)
        a = analyze(Geometry(*(values[f] for f in Geometry.FIELDS), sigma=m.sigma),
                    timeout=timeout, workers=1)
        out["exact_max_cusps"] = a.max_cusps
        # None: the map claims no count here, so there is nothing to verify
        out["verified"] = None if out["max_cusps"] is None else out["max_cusps"] == a.max_cusps
    return out


def _near_curve(vertices: list[dict], p, to_unit):
    """(curve, distance, tolerance) of the curve polyline nearest to ``p`` (unit coordinates),
    the tolerance that of its nearest segment: its length times the larger turning angle of the
    polyline at its two ends, over 4 (twice the sagitta of a circular arc through them: how far
    the curve may pass from the chord); None without vertices."""
    by_curve: dict = {}
    for v in vertices:
        by_curve.setdefault(v["curve"], []).append(v)
    best = None
    for curve, vs in by_curve.items():
        pts = [to_unit(v["x_float"], v["y_float"]) for v in sorted(vs, key=lambda v: v["seq"])]
        for k, (a, b) in enumerate(zip(pts, pts[1:])):
            d = shapely.geometry.LineString([a, b]).distance(Point(*p)) if a != b else \
                math.dist(a, p)
            if best is not None and d >= best[1]:
                continue
            turn = max(_turn(pts, k), _turn(pts, k + 1))
            best = (curve, d, math.dist(a, b) * turn / 4)
    return best


def _turn(pts: list, i: int) -> float:
    """The turning angle of a polyline at its point i (0 at its ends)."""
    if i <= 0 or i >= len(pts) - 1:
        return 0.0
    (ax, ay), (bx, by), (cx, cy) = pts[i - 1], pts[i], pts[i + 1]
    u, w = (bx - ax, by - ay), (cx - bx, cy - by)
    return abs(math.atan2(u[0] * w[1] - u[1] * w[0], u[0] * w[0] + u[1] * w[1]))


def format_query(answer: dict) -> str:
    """The answer as a few lines of text."""
    lines = [f"{k} = {answer[k]}" for k in list(answer)[:2]]
    if answer["max_cusps"] is None:
        lines.append(f"max_cusps: unknown ({answer['how']})")
    else:
        lines.append(f"max_cusps = {answer['max_cusps']} (region {answer['region']}"
                     + (", thin" if answer.get("thin") else "") + ")")
        lines.append(f"  known by: {answer['how']}")
    if "nearest_vertex" in answer:
        v = answer["nearest_vertex"]
        lines.append(f"nearest boundary vertex: curve {v['curve']} #{v['seq']} ({v['kind']}, "
                     f"{'certified' if v['certified'] else 'not certified'}), "
                     f"{answer['distance_to_vertex']:.3g} away")
    if "exact_max_cusps" in answer:
        lines.append(f"exact analysis here: {answer['exact_max_cusps']} -> "
                     + ("the map claims no count here" if answer["verified"] is None else
                        "agrees" if answer["verified"] else "DISAGREES"))
    return "\n".join(lines)
