"""The rows of a families dataset: ``DIR/families/family-<family_id>.parquet``, one per family.

Each file is written atomically (``write_table_atomic``: a staging file with page checksums,
fsynced, renamed into place) as soon as the family's result arrives, so a kill loses only the
families in flight and a resumed run computes only those.  Every row carries the SHA-256 of its
values (``row_digest``); on reading, a file that cannot be read, whose checksums or digest do
not match, or whose name is not its row's family_id, is reported (``DatasetWarning``) and left
out, so that a resumed run computes that family again.  The writer is the process that holds
the directory's lock (``explore.dataset.store.ResultStore``).
"""
from __future__ import annotations

import hashlib
import json
import warnings
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from ..dataset.store import STAGING, DatasetWarning, write_table_atomic
from ..study.spec import FIELDS

__all__ = ["FAMILY_SCHEMA", "FOLDER", "family_id", "write_family", "scan_families",
           "load_families"]

FOLDER = "families"
STATUSES = ("ok", "invalid", "error", "timeout")
FAMILY_SCHEMA = pa.schema(
    [("family_id", pa.string()), ("study", pa.string()), ("status", pa.string()),
     ("error", pa.string()), ("sigma", pa.int8())]
    + [(f"from_{f}", pa.string()) for f in FIELDS] + [(f"to_{f}", pa.string()) for f in FIELDS]
    + [("n_events", pa.int32()), ("n_certified", pa.int32()), ("max_cusps_from", pa.int32()),
       ("max_cusps_to", pa.int32()), ("max_cusps_min", pa.int32()),
       ("max_cusps_max", pa.int32()), ("events", pa.string()), ("segments", pa.string()),
       ("elapsed_s", pa.float64()), ("version", pa.string()), ("row_digest", pa.string())],
    metadata={b"explore.family_schema": b"1"})
_DIGESTED = [n for n in FAMILY_SCHEMA.names if n != "row_digest"]


def family_id(start_id: str, end_id: str) -> str:
    """The id of the family from the design ``start_id`` to ``end_id`` (their geometry ids)."""
    return hashlib.sha256(f"{start_id}>{end_id}".encode()).hexdigest()[:16]


def _digest(row: dict) -> str:
    body = json.dumps([row.get(k) for k in _DIGESTED], separators=(",", ":"), ensure_ascii=True)
    return hashlib.sha256(body.encode()).hexdigest()


def _folder(path) -> Path:
    return Path(path) / FOLDER


def write_family(path, row: dict) -> Path:
    """Write one family's row (its digest added) to ``path/families/``, atomically."""
    folder = _folder(path)
    (folder / STAGING).mkdir(parents=True, exist_ok=True)
    table = pa.Table.from_pylist([{k: v for k, v in row.items() if k != "row_digest"}],
                                 schema=FAMILY_SCHEMA)
    back = table.to_pylist()[0]
    table = table.set_column(FAMILY_SCHEMA.get_field_index("row_digest"),
                             FAMILY_SCHEMA.field("row_digest"), pa.array([_digest(back)]))
    target = folder / f"family-{row['family_id']}.parquet"
    write_table_atomic(table, folder / STAGING, target)
    return target


def _problem(p: Path, rows: list[dict]) -> str | None:
    if len(rows) != 1:
        return f"{len(rows)} rows (one expected)"
    r = rows[0]
    if r.get("row_digest") != _digest(r):
        return "its digest does not match its values"
    if p.name != f"family-{r['family_id']}.parquet":
        return "its name is not its family_id"
    if r["status"] not in STATUSES:
        return f"unknown status {r['status']!r}"
    return None


def scan_families(path) -> tuple[list[dict], list[str]]:
    """The verified rows of ``path/families/`` (sorted by family_id), and one line per file left
    out (unreadable, foreign, damaged)."""
    rows, problems = [], []
    folder = _folder(path)
    if not folder.is_dir():
        return rows, problems
    for p in sorted(folder.glob("*.parquet")):
        try:
            table = pq.read_table(p, schema=FAMILY_SCHEMA)
            got = table.to_pylist()
        except Exception as exc:              # noqa: BLE001 -- any unreadable file is reported
            problems.append(f"{p}: unreadable ({type(exc).__name__}: {str(exc)[:120]})")
            continue
        why = _problem(p, got)
        if why is not None:
            problems.append(f"{p}: left out: {why}")
            continue
        rows.append(got[0])
    rows.sort(key=lambda r: r["family_id"])
    return rows, problems


def load_families(path) -> pd.DataFrame:
    """The families of a dataset directory as a DataFrame (columns of ``FAMILY_SCHEMA``; the
    ``events`` and ``segments`` columns hold the JSON of issue 14's contract).  A file that
    cannot be used is left out with a ``DatasetWarning`` naming it."""
    rows, problems = scan_families(path)
    for line in problems:
        warnings.warn(line + " (run the families again to recompute it)", DatasetWarning,
                      stacklevel=2)
    if not rows:
        return FAMILY_SCHEMA.empty_table().to_pandas()
    return pa.Table.from_pylist(rows, schema=FAMILY_SCHEMA).to_pandas()
