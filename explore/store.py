"""The Parquet dataset of a study: ``results/NAME/part-*.parquet``, written in atomic batches.

Guarantees: a batch is written to a hidden temporary file in the same directory, fsynced, and
renamed into place (``os.replace``, atomic on POSIX), then the directory is fsynced; readers
(pandas, pyarrow, DuckDB) skip names starting with '.' or '_', so a reader never sees a partial
file and a kill at any moment loses at most the batches not yet renamed.  One writer at a time
(an advisory ``flock`` on ``_lock``, released by the kernel even on SIGKILL).  The writer never
stores a geometry_id twice.
"""
from __future__ import annotations

import fcntl
import json
import os
import re
import uuid
from pathlib import Path

import pyarrow as pa
import pyarrow.dataset as pads
import pyarrow.parquet as pq

from .rows import SCHEMA

__all__ = ["ResultStore", "StoreBusy", "read_table", "part_files"]

_PART = re.compile(r"^part-(\d{6,})-[0-9a-f]{8}\.parquet$")


class StoreBusy(RuntimeError):
    """Another process is writing this results directory."""


def part_files(path) -> list[Path]:
    """The dataset's visible part files, in write order."""
    path = Path(path)
    return sorted((p for p in path.iterdir() if _PART.match(p.name)), key=lambda p: p.name)


def read_table(path, columns=None) -> pa.Table:
    """All stored rows as one Arrow table with the explicit schema (empty if no part yet)."""
    path = Path(path)
    if not path.is_dir():
        raise FileNotFoundError(f"{path}: no such results directory")
    files = [str(p) for p in part_files(path)]
    if not files:
        table = SCHEMA.empty_table()
        return table.select(columns) if columns else table
    return pads.dataset(files, schema=SCHEMA, format="parquet").to_table(columns=columns)


def _fsync_dir(path: Path):
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


class ResultStore:
    """Writer for one study's directory.  Use as a context manager (takes the lock)."""

    def __init__(self, path):
        self.path = Path(path)
        self._lock_fd = None
        self._ids: set[str] = set()
        self._seq = 0

    def __enter__(self) -> "ResultStore":
        self.path.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path / "_lock", os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise StoreBusy(f"{self.path}: another explore run is writing these results") from None
        self._lock_fd = fd
        # temporary files of a killed writer: never renamed, so never part of the dataset
        for p in self.path.glob(".tmp-*"):
            p.unlink(missing_ok=True)
        parts = part_files(self.path)
        self._seq = max((int(_PART.match(p.name).group(1)) for p in parts), default=-1) + 1
        self._ids = set(read_table(self.path, ["geometry_id"]).column("geometry_id").to_pylist())
        return self

    def __exit__(self, *exc):
        if self._lock_fd is not None:
            fcntl.flock(self._lock_fd, fcntl.LOCK_UN)
            os.close(self._lock_fd)
            self._lock_fd = None

    @property
    def ids(self) -> frozenset[str]:
        """geometry_ids already stored."""
        return frozenset(self._ids)

    def write(self, rows: list[dict]) -> Path | None:
        """Store rows as one new part file, atomically; rows whose id is already stored are
        dropped (and so are repeats within ``rows``).  Returns the part's path (None if empty)."""
        fresh, seen = [], set()
        for r in rows:
            if r["geometry_id"] not in self._ids and r["geometry_id"] not in seen:
                seen.add(r["geometry_id"])
                fresh.append(r)
        if not fresh:
            return None
        table = pa.Table.from_pylist(fresh, schema=SCHEMA)
        name = f"part-{self._seq:06d}-{uuid.uuid4().hex[:8]}.parquet"
        tmp = self.path / f".tmp-{uuid.uuid4().hex}.parquet"
        try:
            with open(tmp, "wb") as fh:
                pq.write_table(table, fh, compression="zstd")
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, self.path / name)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
        _fsync_dir(self.path)
        self._seq += 1
        self._ids.update(seen)
        return self.path / name

    def write_meta(self, meta: dict):
        """``_study.json`` (spec text and versions of the first run), atomically, once."""
        target = self.path / "_study.json"
        if target.exists():
            return
        tmp = self.path / f".tmp-{uuid.uuid4().hex}.json"
        with open(tmp, "w") as fh:
            json.dump(meta, fh, indent=2)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
        _fsync_dir(self.path)
