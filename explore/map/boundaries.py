"""The boundary points of a map, and their Parquet file ``results/NAME/boundaries/``.

One row per boundary point: the two adjacent nodes at the finest step of the lattice, both ok,
whose certified max_cusps differ.  Contract (``results/README.md``): ``x_lo``, ``x_hi``,
``y_lo``, ``y_hi`` (exact strings: the enclosure of the point in the two parameters; on a grid
edge one pair is equal), ``max_cusps_a`` and ``max_cusps_b`` (the certified counts at the lower
and the upper end), ``kind`` ("bracket": the boundary crosses the segment between two certified
designs; "event": a certified event of the family along it, ``explore.map.events``),
``certified_by``,
``geometry_id_a``, ``geometry_id_b``, and float views ``x``, ``y`` (the segment's midpoint, for
drawing only).
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from ..study.design import exact_str

__all__ = ["BOUNDARY_SCHEMA", "boundary_points", "write_boundaries", "load_boundaries"]

DIRECTORY = "boundaries"
BOUNDARY_SCHEMA = pa.schema([
    ("x_lo", pa.string()), ("x_hi", pa.string()), ("y_lo", pa.string()), ("y_hi", pa.string()),
    ("max_cusps_a", pa.int32()), ("max_cusps_b", pa.int32()), ("kind", pa.string()),
    ("certified_by", pa.string()), ("geometry_id_a", pa.string()),
    ("geometry_id_b", pa.string()), ("x", pa.float64()), ("y", pa.float64())])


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
    """``path/boundaries/part-0.parquet``, replaced atomically (readers see the old file or the
    new one, never a part of one)."""
    folder = Path(path) / DIRECTORY
    folder.mkdir(exist_ok=True)
    target = folder / "part-0.parquet"
    table = pa.Table.from_pylist(points, schema=BOUNDARY_SCHEMA)
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".part-", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            pq.write_table(table, fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target


def load_boundaries(path) -> pd.DataFrame:
    """The boundary points of the map dataset ``path`` as a DataFrame (columns of
    ``BOUNDARY_SCHEMA``); empty when the map has none or was not run to its end."""
    target = Path(path) / DIRECTORY / "part-0.parquet"
    if not target.is_file():
        return BOUNDARY_SCHEMA.empty_table().to_pandas()
    return pq.read_table(target, schema=BOUNDARY_SCHEMA).to_pandas()
