"""The boundary points of a map, and their Parquet file ``results/NAME/boundaries/``.

One row per boundary point: the two adjacent nodes at the finest step of the lattice, both ok,
whose certified max_cusps differ.  Contract (``results/README.md``): ``x_lo``, ``x_hi``,
``y_lo``, ``y_hi`` (exact strings: the enclosure of the point in the two parameters; on a grid
edge one pair is equal), ``max_cusps_a`` and ``max_cusps_b`` (the certified counts at the lower
and the upper end), ``kind`` ("bracket": the boundary crosses the segment between two certified
designs; "event": a certified event of the family along it, ``explore.map.events``),
``certified_by``,
``geometry_id_a``, ``geometry_id_b``, float views ``x``, ``y`` (the segment's midpoint, for
drawing only) and ``row_digest``.  The file is a sealed table (``explore.dataset.sealed``:
atomic, every row digested): a file that cannot be read or was edited is left out with a
``DatasetWarning``, moved into ``boundaries/_damaged/`` by the next map run
(``repair_boundaries``), which writes it again.
"""
from __future__ import annotations

import warnings
from pathlib import Path

import pandas as pd
import pyarrow as pa

from ..dataset.sealed import Damaged, move_aside, read_sealed, write_sealed
from ..dataset.store import DatasetWarning
from ..study.design import exact_str

__all__ = ["BOUNDARY_SCHEMA", "boundary_points", "write_boundaries", "load_boundaries",
           "read_boundaries", "repair_boundaries"]

DIRECTORY = "boundaries"
FILE = "part-0.parquet"
KINDS = ("bracket", "event")
BOUNDARY_SCHEMA = pa.schema([
    ("x_lo", pa.string()), ("x_hi", pa.string()), ("y_lo", pa.string()), ("y_hi", pa.string()),
    ("max_cusps_a", pa.int32()), ("max_cusps_b", pa.int32()), ("kind", pa.string()),
    ("certified_by", pa.string()), ("geometry_id_a", pa.string()),
    ("geometry_id_b", pa.string()), ("x", pa.float64()), ("y", pa.float64()),
    ("row_digest", pa.string())], metadata={b"explore.boundaries_schema": b"1"})


def boundary_points(lattice) -> list[dict]:
    """The boundary points of a lattice (``explore.map.run.Lattice``), in lattice order."""
    m = lattice.spec
    out = []
    for (i, j) in sorted(lattice.rows, key=lambda n: (n[1], n[0])):
        a = lattice.max_cusps((i, j))
        if a is None:
            continue
        for other in ((i + 1, j), (i, j + 1)):
            b = lattice.max_cusps(other)
            if b is None or b == a:
                continue
            lo, hi = m.design(i, j), m.design(*other)
            ra, rb = lattice.rows[(i, j)], lattice.rows[other]
            out.append({
                "x_lo": exact_str(lo[m.x]), "x_hi": exact_str(hi[m.x]),
                "y_lo": exact_str(lo[m.y]), "y_hi": exact_str(hi[m.y]),
                "max_cusps_a": a, "max_cusps_b": b, "kind": "bracket",
                "certified_by": "certified analyses of both ends (the map's rows "
                                f"{ra['geometry_id']} and {rb['geometry_id']})",
                "geometry_id_a": ra["geometry_id"], "geometry_id_b": rb["geometry_id"],
                "x": float((lo[m.x] + hi[m.x]) / 2), "y": float((lo[m.y] + hi[m.y]) / 2)})
    return out


def write_boundaries(path: Path, points: list[dict]) -> Path:
    """``path/boundaries/part-0.parquet`` (sealed: digests, atomic replacement)."""
    return write_sealed(Path(path) / DIRECTORY / FILE, points, BOUNDARY_SCHEMA)


def read_boundaries(path) -> list[dict]:
    """The verified boundary rows of the map dataset ``path`` ([] when there is no file yet);
    ``Damaged`` when the file cannot be used (also for a row whose kind is unknown or whose
    counts are not two different even numbers: no certified map writes one)."""
    target = Path(path) / DIRECTORY / FILE
    if not target.is_file():
        return []
    rows = read_sealed(target, BOUNDARY_SCHEMA)
    for r in rows:
        a, b = r["max_cusps_a"], r["max_cusps_b"]
        if r["kind"] not in KINDS or a is None or b is None or a == b or a % 2 or b % 2 \
                or min(a, b) < 0:
            raise Damaged(f"a row no map writes (kind {r['kind']!r}, max_cusps {a} / {b})")
    return rows


def load_boundaries(path) -> pd.DataFrame:
    """The boundaries of the map dataset ``path`` as a DataFrame: for a map drawn from its
    boundaries, one row per vertex of its traced curves (``explore.map.regions.VERTEX_SCHEMA``);
    for a quadtree map, one row per boundary point (``BOUNDARY_SCHEMA``).  Empty when the map
    has none, was not run to its end, or its file cannot be used (then with a
    ``DatasetWarning`` naming it)."""
    from .regions import VERTEX_SCHEMA, VERTICES, read_vertices
    try:
        vertices = read_vertices(path)
    except Damaged as exc:
        warnings.warn(f"{Path(path).joinpath(*VERTICES)}: left out: {exc} (the next `explore "
                      "map` run writes it again)", DatasetWarning, stacklevel=2)
        return pa.Table.from_pylist([], schema=VERTEX_SCHEMA).to_pandas()
    if vertices is not None:
        return pa.Table.from_pylist(vertices, schema=VERTEX_SCHEMA).to_pandas()
    try:
        rows = read_boundaries(path)
    except Damaged as exc:
        warnings.warn(f"{Path(path) / DIRECTORY / FILE}: left out: {exc} (the next `explore "
                      "map` run writes it again)", DatasetWarning, stacklevel=2)
        rows = []
    return pa.Table.from_pylist(rows, schema=BOUNDARY_SCHEMA).to_pandas()


def repair_boundaries(path) -> list[str]:
    """For the writer: a boundaries file that cannot be used moved into
    ``boundaries/_damaged/``; one line saying so (none when the file is sound or absent)."""
    try:
        read_boundaries(path)
    except Damaged as exc:
        target = Path(path) / DIRECTORY / FILE
        moved = move_aside(target)
        return [f"{target}: {exc}; moved to {moved.parent.name}/, the boundary points are "
                "written again at the end of this run"]
    return []
