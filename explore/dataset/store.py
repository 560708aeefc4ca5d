"""The Parquet dataset of a study: ``results/NAME/part-*.parquet``, written in atomic batches and
verified when read.

Writing: a batch is written to ``_staging/`` (Parquet with page checksums), fsynced, and renamed
into place (``os.replace``, atomic on POSIX), then the directory is fsynced.  Nothing a glob
``NAME/*.parquet`` sees is ever partial: readers (pandas, pyarrow, DuckDB) never meet a
half-written file, and a kill at any moment loses at most the batch not yet renamed.  One writer
at a time (an advisory ``flock`` on ``_lock``, released by the kernel even on SIGKILL); it never
stores a geometry_id twice.

Reading (``scan``): every part's page checksums and every row's digest are verified, and rows
that no certified analysis produces (odd counts, ...) are refused.  What cannot be used is
reported as a ``Problem`` naming the file, never returned as data:

* ``damaged``: unreadable, truncated or garbage file, checksum or digest mismatch;
* ``foreign``: a ``*.parquet`` file that is not a part of an explore dataset;
* ``duplicate``: rows that repeat rows of an earlier part (e.g. a copied part file);
* ``conflict``: a row for a geometry that an earlier part already holds with other values.

A row of an ``error``/``timeout`` geometry that a later part holds again was replaced by
``explore run --retry``: the later row is the one read (the replacement is atomic for readers:
the new part is renamed into place before the old row is removed).  The writer repairs on
opening: it moves damaged and foreign files into ``_damaged/`` (keeping their verified rows),
drops duplicates and finishes an interrupted retry; the designs it could not keep are simply
missing, so the run recomputes them.
"""
from __future__ import annotations

import fcntl
import json
import os
import re
import uuid
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from .rows import FAILED, SCHEMA, row_digest, row_problem, status_counts

__all__ = ["ResultStore", "StoreBusy", "Problem", "Scan", "DatasetWarning", "scan",
           "read_table", "part_files", "write_table_atomic", "STAGING", "DAMAGED"]

_PART = re.compile(r"^part-(\d{6,})-[0-9a-f]{8}\.parquet$")
STAGING, DAMAGED = "_staging", "_damaged"
_LEGACY = b"1"          # explore before row digests: same columns minus trial, strategy, digest


class StoreBusy(RuntimeError):
    """Another process is writing this results directory."""


class DatasetWarning(UserWarning):
    """Part of a dataset cannot be used (the message names the file and what to do)."""


@dataclass(frozen=True)
class Problem:
    """Something in a dataset directory that is not used as data: ``kind`` is damaged,
    foreign, duplicate, conflict or legacy (readable, but written before row digests)."""
    path: Path
    kind: str
    detail: str
    rows: int = 0          # rows of the file that are not used

    def line(self) -> str:
        """One line: which file, what is wrong, what to do."""
        todo = {"damaged": "`explore run` moves it to _damaged/ and recomputes its designs",
                "foreign": "it is not read; move it out of the results directory",
                "duplicate": "the copies are ignored; `explore run` removes them",
                "conflict": "the later rows are ignored; `explore run` moves them to _damaged/",
                "legacy": "its values cannot be checked; rerun the study to get verified rows"}
        unused = f", {self.rows} rows not used" if self.rows else ""
        return f"{self.path}: {self.kind} ({self.detail}{unused}); {todo[self.kind]}"


@dataclass
class Scan:
    """What ``scan`` found: the usable ``rows`` (one dict per geometry_id, in write order),
    the ``problems``, and per part file the rows it holds (``parts``), for the writer."""
    rows: list[dict]
    problems: list[Problem]
    parts: dict[Path, list[dict]] = field(default_factory=dict)
    superseded: dict[Path, set[str]] = field(default_factory=dict)   # old retried rows
    unused: dict[Path, set[str]] = field(default_factory=dict)       # duplicate / conflict ids
    location: dict[str, Path] = field(default_factory=dict)          # geometry_id -> its part
    index: dict[str, int] = field(default_factory=dict)              # geometry_id -> in rows

    def table(self, columns=None) -> pa.Table:
        t = pa.Table.from_pylist(self.rows, schema=SCHEMA)
        return t.select(columns) if columns else t


def part_files(path) -> list[Path]:
    """The dataset's part files (by their names), in write order."""
    path = Path(path)
    return sorted((p for p in path.iterdir() if _PART.match(p.name)), key=_order)


def _order(p: Path):
    return int(_PART.match(p.name).group(1)), p.name


def _read_part(p: Path) -> tuple[list[dict] | None, Problem | None]:
    """The rows of one part file, verified, or the reason it cannot be used."""
    try:
        pf = pq.ParquetFile(p, page_checksum_verification=True)
        version = (pf.schema_arrow.metadata or {}).get(b"explore.schema")
        if version not in (SCHEMA.metadata[b"explore.schema"], _LEGACY):
            return None, Problem(p, "foreign", "not a part file of an explore dataset")
        table = pf.read()
    except Exception as exc:   # noqa: BLE001 - whatever pyarrow raises for a broken file
        text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        return None, Problem(p, "damaged", f"cannot be read: {text[:160]}")
    legacy = version == _LEGACY
    expected = SCHEMA if not legacy else pa.schema(
        [f for f in SCHEMA if f.name not in ("trial", "strategy", "row_digest")])
    if not table.schema.equals(expected, check_metadata=False):
        return None, Problem(p, "damaged", "its columns are not the explore schema")
    rows = table.to_pylist()
    bad = 0
    for r in rows:
        if legacy:
            r.update(trial=None, strategy=None)
            r["row_digest"] = row_digest(r)       # semantic checks still apply below
        if row_problem(r):
            bad += 1
            r["_bad"] = row_problem(r)
    if bad:
        first = next(r["_bad"] for r in rows if "_bad" in r)
        return [r for r in rows if "_bad" not in r], Problem(
            p, "damaged", f"{bad} of {len(rows)} rows fail verification: {first}", bad)
    if legacy:
        return rows, Problem(p, "legacy", "written by explore before row digests")
    return rows, None


def scan(path) -> Scan:
    """Read and verify every part of the dataset at ``path`` (see the module docstring)."""
    path = Path(path)
    if not path.is_dir():
        raise FileNotFoundError(f"{path}: no such results directory")
    problems, parts = [], {}
    for p in sorted(path.glob("*.parquet")):
        if not _PART.match(p.name) and not p.name.startswith((".", "_")):
            problems.append(Problem(p, "foreign", "not named like an explore part file"))
    for p in part_files(path):
        rows, problem = _read_part(p)
        if problem:
            problems.append(problem)
        if rows is not None and (problem is None or problem.kind in ("legacy", "damaged")):
            parts[p] = rows
    result = Scan([], problems, parts)
    where: dict[str, tuple[Path, dict]] = {}
    for p, rows in parts.items():
        dup = conflict = 0
        for r in rows:
            gid = r["geometry_id"]
            if gid not in where:
                where[gid] = (p, r)
                continue
            first_part, first = where[gid]
            if first["row_digest"] == r["row_digest"]:
                dup += 1
            elif first["status"] in FAILED:
                # a retry: this later row replaces the failed one
                result.superseded.setdefault(first_part, set()).add(gid)
                where[gid] = (p, r)
                continue
            else:
                conflict += 1
            result.unused.setdefault(p, set()).add(gid)
        if dup:
            problems.append(Problem(p, "duplicate", f"{dup} of its {len(rows)} rows repeat "
                                    "rows of an earlier part", dup))
        if conflict:
            problems.append(Problem(p, "conflict", f"{conflict} of its rows hold other values "
                                    "for geometries an earlier part holds", conflict))
    result.rows = [r for _, r in where.values()]
    result.location = {gid: p for gid, (p, _) in where.items()}
    result.index = {gid: i for i, gid in enumerate(where)}
    return result


def read_table(path, columns=None) -> pa.Table:
    """The usable rows as one Arrow table with the explicit schema (empty if no part yet);
    each problem found is issued as a ``DatasetWarning``."""
    s = scan(path)
    for problem in s.problems:
        warnings.warn(problem.line(), DatasetWarning, stacklevel=2)
    return s.table(columns)


def _fsync_dir(path: Path):
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_table_atomic(table: pa.Table, staging: Path, target: Path):
    """``table`` to ``target`` through a file in ``staging`` (same filesystem), atomically."""
    tmp = staging / f"{uuid.uuid4().hex}.parquet"
    try:
        with open(tmp, "xb") as fh:        # never through a file or link already there
            pq.write_table(table, fh, compression="zstd", write_page_checksum=True)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    _fsync_dir(target.parent)


def _sealed_table(rows: list[dict]) -> pa.Table:
    """Rows as a table with their digests, computed from the values as Arrow stores them."""
    clean = [{k: v for k, v in r.items() if k != "row_digest"} for r in rows]
    table = pa.Table.from_pylist(clean, schema=SCHEMA)
    digests = [row_digest(r) for r in table.to_pylist()]
    i = SCHEMA.get_field_index("row_digest")
    return table.set_column(i, SCHEMA.field(i), pa.array(digests, pa.string()))


class ResultStore:
    """Writer for one study's directory.  Use as a context manager (takes the lock, repairs
    what ``scan`` reports; ``repairs`` lists what it did, one line each)."""

    def __init__(self, path):
        self.path = Path(path)
        self._lock_fd = None
        self._status: dict[str, str] = {}     # geometry_id -> status
        self._best: dict[str, int] = {}       # geometry_id -> max_cusps (ok rows)
        self._part: dict[str, Path] = {}      # geometry_id -> the part file holding its row
        self._seq = 0
        self.repairs: list[str] = []

    def __enter__(self) -> "ResultStore":
        self.path.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path / "_lock", os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise StoreBusy(f"{self.path}: another explore run is writing these results") from None
        self._lock_fd = fd
        try:
            self._open()
        except BaseException:
            self.__exit__()
            raise
        return self

    def _open(self):
        staging = self.path / STAGING
        staging.mkdir(exist_ok=True)
        # files of a killed writer: never renamed, so never part of the dataset
        for p in [*staging.iterdir(), *self.path.glob(".tmp-*")]:
            p.unlink(missing_ok=True)
        parts = part_files(self.path)
        self._seq = max((_order(p)[0] for p in parts), default=-1) + 1
        s = scan(self.path)
        if any(p.kind != "legacy" for p in s.problems) or s.superseded:
            self._repair(s)
            s = scan(self.path)
        for gid, p in s.location.items():
            self._record([s.rows[s.index[gid]]], p)

    def _repair(self, s: Scan):
        damaged = {p.path for p in s.problems if p.kind in ("damaged", "foreign")}
        used = {id(r) for r in s.rows}
        for p in sorted(damaged):
            # its verified rows that are the ones read move to a new part; the rest is redone
            kept = [r for r in s.parts.get(p, []) if id(r) in used]
            if kept:
                self._write_part(kept)
            (self.path / DAMAGED).mkdir(exist_ok=True)
            os.replace(p, self.path / DAMAGED / p.name)
            why = next(x for x in s.problems if x.path == p)
            self.repairs.append(f"{p}: {why.kind} ({why.detail}); moved to {DAMAGED}/"
                                + (f", its {len(kept)} verified rows kept" if kept else "")
                                + "; the designs it held are recomputed")
        for p, ids in sorted(s.unused.items()):
            if p in damaged:
                continue
            rows = s.parts[p]
            dropped = [r for r in rows if r["geometry_id"] in ids]
            conflicts = [r for r in dropped if r["row_digest"] not in
                         {x["row_digest"] for x in s.rows if x["geometry_id"] in ids}]
            if conflicts:
                (self.path / DAMAGED).mkdir(exist_ok=True)
                write_table_atomic(_sealed_table(conflicts), self.path / STAGING,
                            self.path / DAMAGED / f"conflict-{p.name}")
            self._rewrite(p, [r for r in rows if r["geometry_id"] not in ids])
            self.repairs.append(f"{p}: {len(dropped) - len(conflicts)} duplicate rows removed"
                                + (f", {len(conflicts)} conflicting rows moved to {DAMAGED}/"
                                   if conflicts else ""))
        for p, ids in sorted(s.superseded.items()):
            if p in damaged:
                continue
            self._rewrite(p, [r for r in s.parts[p] if r["geometry_id"] not in ids])

    def __exit__(self, *exc):
        if self._lock_fd is not None:
            fcntl.flock(self._lock_fd, fcntl.LOCK_UN)
            os.close(self._lock_fd)
            self._lock_fd = None

    @property
    def ids(self) -> frozenset[str]:
        """geometry_ids already stored."""
        return frozenset(self._status)

    def failed_ids(self, statuses=FAILED) -> set[str]:
        """geometry_ids stored with one of ``statuses``."""
        return {g for g, s in self._status.items() if s in statuses}

    def _write_part(self, rows: list[dict]) -> Path:
        name = f"part-{self._seq:06d}-{uuid.uuid4().hex[:8]}.parquet"
        write_table_atomic(_sealed_table(rows), self.path / STAGING, self.path / name)
        self._seq += 1
        return self.path / name

    def _rewrite(self, part: Path, rows: list[dict]):
        """Replace ``part`` by a file holding only ``rows`` (or remove it), atomically."""
        if rows:
            write_table_atomic(_sealed_table(rows), self.path / STAGING, part)
        else:
            part.unlink()
            _fsync_dir(self.path)

    def write(self, rows: list[dict], *, replace_failed: bool = False) -> Path | None:
        """Store rows as one new part file, atomically; rows whose id is already stored are
        dropped (and so are repeats within ``rows``), except, with ``replace_failed``, rows
        whose stored row is an ``error``/``timeout``: the new row replaces it (new part
        first, then the old row is removed from its part).  Returns the new part's path."""
        fresh, seen = [], set()
        for r in rows:
            gid = r["geometry_id"]
            stored = self._status.get(gid)
            if gid in seen or (stored is not None and not (replace_failed and stored in FAILED)):
                continue
            seen.add(gid)
            fresh.append(r)
        if not fresh:
            return None
        replaced = {r["geometry_id"] for r in fresh if r["geometry_id"] in self._status}
        new = self._write_part(fresh)
        for p in sorted({self._part[g] for g in replaced}):
            rows, problem = _read_part(p)
            if problem is None:     # else readers already prefer the new row
                self._rewrite(p, [r for r in rows if r["geometry_id"] not in replaced])
        self._record(fresh, new)
        return new

    def _record(self, rows, part: Path):
        for r in rows:
            gid = r["geometry_id"]
            self._status[gid], self._part[gid] = r["status"], part
            if r.get("max_cusps") is not None:
                self._best[gid] = r["max_cusps"]
            else:
                self._best.pop(gid, None)

    def status_counts(self) -> dict[str, int]:
        """Stored rows by status."""
        return status_counts(self._status.values())

    def best_max_cusps(self) -> int | None:
        """The largest max_cusps stored (None if no ok row)."""
        return max(self._best.values(), default=None)

    def read_meta(self) -> dict | None:
        """``_study.json`` (None if absent); raises ValueError if it is not valid JSON."""
        target = self.path / "_study.json"
        if not target.exists():
            return None
        try:
            return json.loads(target.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ValueError(f"{target}: damaged ({exc}); remove it to re-create it from the "
                             "current spec") from None

    def write_meta(self, meta: dict):
        """``_study.json`` (the study's identity, spec and versions), atomically."""
        target = self.path / "_study.json"
        tmp = self.path / STAGING / f"{uuid.uuid4().hex}.json"
        with open(tmp, "w") as fh:
            json.dump(meta, fh, indent=2)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
        _fsync_dir(self.path)
