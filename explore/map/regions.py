"""The regions of a map drawn from its boundaries: the plane cut by the traced curves, one exact
analysis inside each piece, the pieces of one count merged; and the stored tables.

Geometry is in the plane's unit coordinates (t, u) (shapely, floats): the curves are polylines
through their vertices (each certified on its lattice line, or flagged), the frame closes them,
``polygonize`` gives the faces.  Each face gets a sample point inside it, on the study's
decimals grid when one lies inside (else a finer rational), and that design's exact analysis
(a row of the map's dataset) gives the face's count.  What is proven: each region's count at
its sample point; that the count is the same over the whole region rests on the curves (floats
between certified vertices) and on nothing crossing the plane unseen between seed lines.  The
checks say where the pieces disagree with what the seed lines' families proved: every
sub-segment of a seed family (its ladder: an exact analysis or arithmetic from one, as its
``counts_by`` says) against the region its midpoint lies in.

Stored (sealed, like rows): ``boundaries/vertices.parquet`` (one row per vertex:
``VERTEX_SCHEMA``) and ``regions/part-0.parquet`` (one row per region: ``REGION_SCHEMA``);
``explore.load_boundaries`` and ``explore.load_regions`` read them (``results/README.md``).
"""
from __future__ import annotations

import json
import warnings
from fractions import Fraction
from pathlib import Path

import pandas as pd
import pyarrow as pa
import shapely
from shapely.geometry import LineString, Point, Polygon, box
from shapely.ops import polygonize, unary_union

from ..dataset.sealed import Damaged, move_aside, read_sealed, write_sealed
from ..dataset.store import DatasetWarning
from ..study.design import exact_str

__all__ = ["VERTEX_SCHEMA", "REGION_SCHEMA", "faces", "sample_point", "merge_regions",
           "side_counts", "seed_disagreements", "write_vertices", "write_regions",
           "read_vertices", "read_regions", "load_regions", "repair_drawn", "region_at"]

VERTICES = ("boundaries", "vertices.parquet")
REGIONS = ("regions", "part-0.parquet")
KINDS = ("swap", "fold", "degenerate")
VERTEX_SCHEMA = pa.schema([
    ("curve", pa.int32()), ("seq", pa.int32()), ("x", pa.string()), ("y", pa.string()),
    ("x_lo", pa.string()), ("x_hi", pa.string()), ("y_lo", pa.string()), ("y_hi", pa.string()),
    ("kind", pa.string()), ("max_cusps_a", pa.int32()), ("max_cusps_b", pa.int32()),
    ("certified", pa.bool_()), ("certified_by", pa.string()), ("x_float", pa.float64()),
    ("y_float", pa.float64()), ("row_digest", pa.string())],
    metadata={b"explore.vertex_schema": b"1"})
REGION_SCHEMA = pa.schema([
    ("region", pa.int32()), ("max_cusps", pa.int32()), ("status", pa.string()),
    ("sample_x", pa.string()), ("sample_y", pa.string()), ("geometry_id", pa.string()),
    ("polygon", pa.string()), ("area", pa.float64()), ("faces", pa.int32()),
    ("thin", pa.bool_()), ("agrees", pa.bool_()), ("disagreements", pa.string()),
    ("certified_by", pa.string()), ("row_digest", pa.string())],
    metadata={b"explore.region_schema": b"1"})


# -- geometry -----------------------------------------------------------------------------------

def faces(polylines: list[list[tuple[float, float]]]) -> list[Polygon]:
    """The faces of the unit square cut by the polylines (unit coordinates), largest first.
    Ends that stop inside the square (a curve that stalled) cut nothing."""
    frame = box(0, 0, 1, 1)
    lines = [LineString(p) for p in polylines if len(p) >= 2]
    noded = unary_union([frame.boundary] + [ln.intersection(frame) for ln in lines])
    out = [f for f in polygonize(noded) if f.area > 0]
    return sorted(out, key=lambda f: -f.area)


def sample_point(face: Polygon, to_xy, decimals: int, margin: float, finest: int | None = None
                 ) -> tuple[Fraction, Fraction] | None:
    """An exact point (x, y) inside ``face`` (unit coordinates; ``to_xy`` maps (t, u) to exact
    (x, y)): the face's representative point rounded to ``decimals`` digits when that stays at
    least ``margin`` inside, else with up to 6 more digits, else the point itself (exact
    binary); None for a face thinner than 2 x margin everywhere.  A face thinner than that
    (a thin band between two curves) is sampled, when ``finest`` is given, between two of its
    corners on one lattice line (k / finest in t or u): certified vertices of the curves around
    it.  Elsewhere its sides are chords between vertices, off the curves by more than a thin
    band is wide (3e-4 against 5e-5 on the paper's plane), so a point inside the face can lie
    outside the band."""
    inner = face.buffer(-margin)
    if inner.is_empty:
        inner = face
        p = _on_lattice(face, finest) if finest else None
        p = face.representative_point() if p is None else p
    else:
        p = inner.representative_point()
    x, y = to_xy(Fraction(p.x), Fraction(p.y))
    from_xy = _inverse(to_xy)
    for d in range(decimals, decimals + 7):
        scale = 10 ** d
        q = (Fraction(round(x * scale), scale), Fraction(round(y * scale), scale))
        t, u = from_xy(*q)
        if inner.contains(Point(float(t), float(u))):
            return q
    return (x, y) if face.contains(p) else None


def _on_lattice(face: Polygon, finest: int) -> Point | None:
    """The middle of the longest segment between two corners of ``face`` on one lattice line
    (certified vertices of its curves) that lies inside it, or None."""
    lines: dict = {}
    for x, y in face.exterior.coords[:-1]:
        for axis, v, w in ((0, x, y), (1, y, x)):
            k = round(v * finest)
            if abs(v * finest - k) < 1e-9:
                lines.setdefault((axis, k), []).append((w, (x, y)))
    best, length = None, 0.0
    for corners in lines.values():
        corners.sort()
        for (wa, a), (wb, b) in zip(corners, corners[1:]):
            mid = Point((a[0] + b[0]) / 2, (a[1] + b[1]) / 2)
            if wb - wa > length and face.contains(mid):
                best, length = mid, wb - wa
    return best


def _inverse(to_xy):
    (x0, y0), (x1, y1) = to_xy(0, 0), to_xy(1, 1)
    return lambda x, y: ((Fraction(x) - x0) / (x1 - x0), (Fraction(y) - y0) / (y1 - y0))


def merge_regions(fs: list[Polygon], counts: list) -> list[dict]:
    """The regions: the faces of one count that touch merged (shapely union), each with its
    count, geometry, and the indices of its faces (the first: its largest)."""
    out = []
    by_count: dict = {}
    for i, c in enumerate(counts):
        by_count.setdefault(c, []).append(i)
    for count, members in by_count.items():
        union = unary_union([fs[i] for i in members]) if count is not None else None
        parts = ([union] if isinstance(union, Polygon) else list(union.geoms)) \
            if union is not None else [fs[i] for i in members]
        for part in parts:
            mine = [i for i in members if part.buffer(1e-12).contains(fs[i].representative_point())]
            out.append({"max_cusps": count, "geometry": part, "faces": mine})
    return sorted(out, key=lambda r: (-r["geometry"].area))


def region_at(regions: list[dict], t: float, u: float, tol: float = 1e-9):
    """The index of the region holding (t, u) (unit coordinates), or None (outside the frame,
    or on a boundary within ``tol``)."""
    p = Point(t, u)
    for n, r in enumerate(regions):
        g = r["geometry"]
        if g.contains(p) and g.exterior.distance(p) > tol and all(
                hole.distance(p) > tol for hole in g.interiors):
            return n
    return None


def side_counts(regions: list[dict], tu: tuple[float, float], axis: str, delta: float):
    """The counts of the regions just below and just above a vertex along its line (``axis``
    "u": a horizontal line, the vertex moved in t; "t": in u), ``delta`` away."""
    t, u = tu
    out = []
    for s in (-delta, delta):
        n = region_at(regions, t + s, u, 0) if axis == "u" else region_at(regions, t, u + s, 0)
        out.append(None if n is None else regions[n]["max_cusps"])
    return tuple(out)


def seed_disagreements(regions: list[dict], seed_lines: list[tuple]) -> dict[int, list[str]]:
    """region index -> where a seed family disagrees with it: for every sub-segment of every
    family along a lattice line (``seed_lines``: (axis, value, segments, (lo, hi)), segments
    as in the family JSON, the family from the line's own coordinate lo to hi), the region of
    its midpoint against the segment's max_cusps."""
    out: dict[int, list[str]] = {}
    for axis, value, segments, (lo, hi) in seed_lines:
        for s in segments:
            mid = lo + float((Fraction(s["t_lo"]) + Fraction(s["t_hi"])) / 2) * (hi - lo)
            t, u = (mid, value) if axis == "u" else (value, mid)
            n = region_at(regions, t, u)
            if n is not None and regions[n]["max_cusps"] != s["max_cusps"]:
                line = "u" if axis == "u" else "t"
                a, b = (lo + float(Fraction(s[k])) * (hi - lo) for k in ("t_lo", "t_hi"))
                what = "seed line" if (lo, hi) == (0.0, 1.0) else "handover check on the line"
                out.setdefault(n, []).append(
                    f"{what} {line}={value:.6g}, segment ]{a:.9g}, {b:.9g}[ (its own "
                    f"coordinate in the frame): the family says {s['max_cusps']} "
                    f"({s.get('counts_by') or 'exact analysis'}), the region "
                    f"{regions[n]['max_cusps']}")
    return out


def thin(region: Polygon, spacing: float) -> bool:
    """Thinner than the vertex spacing everywhere: nothing is left after shrinking it by half
    the spacing (unit coordinates)."""
    return region.buffer(-spacing / 2).is_empty


def to_wkt(geometry, to_xy_float) -> str:
    """The WKT of a unit-coordinate geometry in the map's (x, y)."""
    (x0, y0), (x1, y1) = to_xy_float(0.0, 0.0), to_xy_float(1.0, 1.0)
    g = shapely.affinity.affine_transform(geometry, [x1 - x0, 0, 0, y1 - y0, x0, y0])
    return shapely.to_wkt(g, rounding_precision=12)


# -- storage ----------------------------------------------------------------------------------

def write_vertices(path: Path, rows: list[dict]) -> Path:
    return write_sealed(Path(path).joinpath(*VERTICES), rows, VERTEX_SCHEMA)


def write_regions(path: Path, rows: list[dict]) -> Path:
    return write_sealed(Path(path).joinpath(*REGIONS), rows, REGION_SCHEMA)


def read_vertices(path) -> list[dict] | None:
    """The verified vertex rows of a map drawn from its boundaries (None when there is no such
    file); ``Damaged`` when it cannot be used."""
    target = Path(path).joinpath(*VERTICES)
    if not target.is_file():
        return None
    rows = read_sealed(target, VERTEX_SCHEMA)
    for r in rows:
        if r["kind"] not in KINDS:
            raise Damaged(f"a vertex of kind {r['kind']!r} (no map writes one)")
    return rows


def read_regions(path) -> list[dict] | None:
    """The verified region rows (None when there is no such file); ``Damaged`` otherwise."""
    target = Path(path).joinpath(*REGIONS)
    if not target.is_file():
        return None
    rows = read_sealed(target, REGION_SCHEMA)
    for r in rows:
        try:
            shapely.from_wkt(r["polygon"])
        except Exception:                  # noqa: BLE001 - shapely's GEOS errors
            raise Damaged(f"region {r['region']}: its polygon is not WKT") from None
    return rows


def load_regions(path) -> pd.DataFrame:
    """The regions of a map drawn from its boundaries as a DataFrame (``REGION_SCHEMA``);
    empty when there are none yet, or when the file cannot be used (then with a
    ``DatasetWarning`` naming it)."""
    try:
        rows = read_regions(path) or []
    except Damaged as exc:
        warnings.warn(f"{Path(path).joinpath(*REGIONS)}: left out: {exc} (the next `explore "
                      "map` run writes it again)", DatasetWarning, stacklevel=2)
        rows = []
    return pa.Table.from_pylist(rows, schema=REGION_SCHEMA).to_pandas()


def repair_drawn(path) -> list[str]:
    """For the writer: a vertices or regions file that cannot be used moved into ``_damaged/``
    beside it; one line each."""
    out = []
    for reader, parts in ((read_vertices, VERTICES), (read_regions, REGIONS)):
        try:
            reader(path)
        except Damaged as exc:
            target = Path(path).joinpath(*parts)
            moved = move_aside(target)
            out.append(f"{target}: {exc}; moved to {moved.parent.name}/, written again at the "
                       "end of this run")
    return out


def vertex_row(curve: int, seq: int, kind: str, t: tuple, u: tuple, certified: bool, point,
               counts, why: str) -> dict:
    """A vertex's row: its enclosure t = (lo, hi), u = (lo, hi) in unit coordinates (on a
    lattice line one of them is a point) mapped to (x, y) by ``point``."""
    (xa, ya), (xb, yb) = point(t[0], u[0]), point(t[1], u[1])
    x_lo, x_hi, y_lo, y_hi = min(xa, xb), max(xa, xb), min(ya, yb), max(ya, yb)
    return {"curve": curve, "seq": seq, "x": exact_str((x_lo + x_hi) / 2),
            "y": exact_str((y_lo + y_hi) / 2), "x_lo": exact_str(x_lo),
            "x_hi": exact_str(x_hi), "y_lo": exact_str(y_lo), "y_hi": exact_str(y_hi),
            "kind": kind, "max_cusps_a": counts[0], "max_cusps_b": counts[1],
            "certified": certified, "certified_by": why,
            "x_float": float((x_lo + x_hi) / 2), "y_float": float((y_lo + y_hi) / 2)}


def region_row(n: int, r: dict, sample, row, to_xy_float, spacing: float,
               disagreements: list[str]) -> dict:
    """A region's row: its count (the exact analysis ``row`` at ``sample``), its polygon in
    (x, y), its area (a fraction of the frame), and what establishes it."""
    status = row["status"] if row is not None else "missing"
    ok = status == "ok"
    if ok:
        why = (f"exact analysis at ({exact_str(sample[0])}, {exact_str(sample[1])}) (row "
               f"{row['geometry_id']}); the region's extent: the traced curves around it "
               "(floats between certified vertices)")
    else:
        why = f"no count: the analysis at its sample point is {status}"
    return {"region": n, "max_cusps": r["max_cusps"] if ok else None, "status": status,
            "sample_x": None if sample is None else exact_str(sample[0]),
            "sample_y": None if sample is None else exact_str(sample[1]),
            "geometry_id": None if row is None else row["geometry_id"],
            "polygon": to_wkt(r["geometry"], to_xy_float), "area": float(r["geometry"].area),
            "faces": len(r["faces"]), "thin": thin(r["geometry"], spacing),
            "agrees": not disagreements, "disagreements": json.dumps(disagreements),
            "certified_by": why}
