"""The rows of a families dataset: ``DIR/families/family-<family_id>.parquet``, one per family.

Each file is a sealed table (``explore.dataset.sealed``: written atomically as soon as the
family's result arrives, every row with the SHA-256 of its values), so a kill loses only the
families in flight and a resumed run computes only those.  On reading, a file that cannot be
read, whose checksums or digest do not match, that holds other than one row, or whose name is
not its row's family_id, is reported (``DatasetWarning``, naming the file and why) and left
out; the writer (the process holding the directory's lock, ``explore.dataset.store.
ResultStore``) moves it into ``families/_damaged/`` and says so (``repair_families``), and the
run computes that family again.
"""
from __future__ import annotations

import hashlib
import warnings
from pathlib import Path

import pandas as pd
import pyarrow as pa

from ..dataset.sealed import Damaged, move_aside, read_sealed, write_sealed
from ..dataset.store import DatasetWarning
from ..study.spec import FIELDS

__all__ = ["FAMILY_SCHEMA", "FOLDER", "family_id", "write_family", "scan_families",
           "load_families", "repair_families"]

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


def family_id(start_id: str, end_id: str, tubes: bool = False) -> str:
    """The id of the family from the design ``start_id`` to ``end_id`` (their geometry ids),
    computed with certified tubes or not: the two are different rows (a map drawn again with
    tubes must not reuse a seed line's row without them)."""
    return hashlib.sha256(f"{start_id}>{end_id}{'+tubes' if tubes else ''}".encode()
                          ).hexdigest()[:16]


def _folder(path) -> Path:
    return Path(path) / FOLDER


def write_family(path, row: dict) -> Path:
    """Write one family's row (its digest added) to ``path/families/``, atomically."""
    return write_sealed(_folder(path) / f"family-{row['family_id']}.parquet", [row],
                        FAMILY_SCHEMA)


def _read(p: Path) -> dict:
    """The verified row of one family file, else ``Damaged``."""
    rows = read_sealed(p, FAMILY_SCHEMA)
    if len(rows) != 1:
        raise Damaged(f"{len(rows)} rows (one expected)")
    r = rows[0]
    if p.name != f"family-{r['family_id']}.parquet":
        raise Damaged("its name is not its family_id")
    if r["status"] not in STATUSES:
        raise Damaged(f"unknown status {r['status']!r}")
    return r


def _scan(path) -> tuple[list[dict], list[tuple[Path, str]]]:
    rows, problems = [], []
    folder = _folder(path)
    if not folder.is_dir():
        return rows, problems
    for p in sorted(folder.glob("*.parquet")):
        try:
            rows.append(_read(p))
        except Damaged as exc:
            problems.append((p, str(exc)))
    rows.sort(key=lambda r: r["family_id"])
    return rows, problems


def scan_families(path) -> tuple[list[dict], list[str]]:
    """The verified rows of ``path/families/`` (sorted by family_id), and one line per file left
    out (unreadable, foreign, damaged), naming it and why."""
    rows, problems = _scan(path)
    return rows, [f"{p}: left out: {why}" for p, why in problems]


def repair_families(path) -> list[str]:
    """For the writer: move every family file that cannot be used into ``families/_damaged/``;
    one line per file moved (what, why, what happens next)."""
    lines = []
    for p, why in _scan(path)[1]:
        target = move_aside(p)
        lines.append(f"{p}: {why}; moved to {target.parent.name}/, the family it held (if any "
                     "of this run) is computed again")
    return lines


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
