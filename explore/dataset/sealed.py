"""Small verified tables beside a dataset's rows (a family's row, a map's boundary points): one
Parquet file each, every row carrying the SHA-256 of its values, written atomically.

``write_sealed`` adds the digests and writes through ``store.write_table_atomic`` (a staging
file with page checksums, fsynced, renamed into place: readers see the old file or the new one).
``read_sealed`` returns the rows only when the file is what was written: readable, the
expected columns and kind, every digest matching its values; otherwise it raises ``Damaged``
with the reason.  ``move_aside`` puts such a file into ``_damaged/`` beside it, as the study
store does with its parts, so that the next run recomputes what it held.
"""
from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from .store import DAMAGED, STAGING, write_table_atomic

__all__ = ["Damaged", "digest", "write_sealed", "read_sealed", "move_aside"]

DIGEST = "row_digest"


class Damaged(ValueError):
    """A sealed file that cannot be used; the message says why."""


def digest(row: dict, schema: pa.Schema) -> str:
    """The SHA-256 of a row's values in ``schema``'s order (its digest column left out), as
    Arrow gives them back (JSON text)."""
    body = json.dumps([row.get(k) for k in schema.names if k != DIGEST],
                      separators=(",", ":"), ensure_ascii=True)
    return hashlib.sha256(body.encode()).hexdigest()


def write_sealed(target: Path, rows: list[dict], schema: pa.Schema) -> Path:
    """``rows`` (dicts of ``schema``'s columns, its ``row_digest`` computed here) written to
    ``target`` atomically; the staging directory is ``target``'s ``_staging/``."""
    target = Path(target)
    staging = target.parent / STAGING
    staging.mkdir(parents=True, exist_ok=True)
    table = pa.Table.from_pylist([{k: v for k, v in r.items() if k != DIGEST} for r in rows],
                                 schema=schema)
    sums = [digest(r, schema) for r in table.to_pylist()]
    i = schema.get_field_index(DIGEST)
    table = table.set_column(i, schema.field(i), pa.array(sums, pa.string()))
    write_table_atomic(table, staging, target)
    return target


def read_sealed(target: Path, schema: pa.Schema) -> list[dict]:
    """The rows of a sealed file, verified; ``Damaged`` (with the reason) when the file cannot
    be read, is not a file of ``schema``'s kind (its metadata), has other columns, or a row
    whose digest does not match its values."""
    try:
        pf = pq.ParquetFile(target, page_checksum_verification=True)
        kind = set(schema.metadata or {}) & set(pf.schema_arrow.metadata or {})
        table = pf.read()
    except Exception as exc:     # noqa: BLE001 - whatever pyarrow raises for a broken file
        text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise Damaged(f"cannot be read: {text[:160]}") from None
    if not kind:
        raise Damaged("not a file of this kind (its schema metadata)")
    if not table.schema.equals(schema, check_metadata=False):
        raise Damaged("its columns are not the expected ones")
    rows = table.to_pylist()
    bad = sum(r[DIGEST] != digest(r, schema) for r in rows)
    if bad:
        raise Damaged(f"{bad} of {len(rows)} rows do not match their digest (edited)")
    return rows


def move_aside(path: Path) -> Path:
    """Move ``path`` into ``_damaged/`` beside it (a file of that name there is replaced);
    returns the new path."""
    folder = Path(path).parent / DAMAGED
    folder.mkdir(exist_ok=True)
    target = folder / Path(path).name
    os.replace(path, target)
    return target
