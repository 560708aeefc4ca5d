"""The result row of one geometry: its explicit Arrow schema, how rows are built, and the row
digest that lets a reader prove a row is the one that was written.

A row always has the candidate's identity columns; ``status`` says which result columns are
filled: ``ok`` -> max_cusps, n_boundaries, boundaries, boundaries_exact, intervals; ``invalid``
/ ``error`` / ``timeout`` -> ``error`` holds the message and the result columns are null.
``trial`` and ``strategy`` are set by searches (null in studies).  ``row_digest`` is the
SHA-256 of every other value of the row (``row_digest``): a byte flipped on disk that changes a
value read back changes the digest, so the row is reported, never used.  The digest detects
corruption, not forgery: anyone can recompute it for a rewritten row.  ``row_problem`` also
refuses values that no certified analysis produces (odd counts, a count jumping by more than 2
at a DV point of one solution, ...), and only ``explore records`` / ``explore verify``
re-establish a stored value from scratch.
"""
from __future__ import annotations

import hashlib
import json
import math
from fractions import Fraction

import pyarrow as pa

from cuspcore.arith.exact import to_ratio

from ..study.design import Candidate
from ..study.spec import FIELDS

__all__ = ["SCHEMA", "SCHEMA_VERSION", "STATUSES", "FAILED", "RESULT_COLUMNS", "status_counts",
           "format_statuses", "build_row",
           "ok_result", "failure", "float_column", "row_digest", "row_problem"]

SCHEMA_VERSION = b"2"
STATUSES = ("ok", "invalid", "error", "timeout")
FAILED = ("error", "timeout")            # statuses that `--retry` recomputes
MERGED = Fraction(1, 2 ** 256)   # DV points narrower than this may hold several DV solutions

INTERVAL = pa.struct([("lo", pa.float64()), ("hi", pa.float64()), ("cusps", pa.int32())])
EXACT_POINT = pa.struct([("lo", pa.string()), ("hi", pa.string())])


def float_column(field: str) -> str:
    return f"{field}_float"


SCHEMA = pa.schema(
    [("geometry_id", pa.string()), ("study", pa.string()), ("sample_index", pa.int64())]
    + [(f, pa.string()) for f in FIELDS]
    + [(float_column(f), pa.float64()) for f in FIELDS]
    + [("sigma", pa.int8()),
       ("status", pa.string()),
       ("error", pa.string()),
       ("max_cusps", pa.int32()),
       ("n_boundaries", pa.int32()),
       ("boundaries", pa.list_(pa.float64())),          # DV points rho1 > 0, sorted
       ("boundaries_exact", pa.list_(EXACT_POINT)),     # their isolating intervals, "p/q"
       ("intervals", pa.list_(INTERVAL)),               # hi null: +infinity
       ("elapsed_s", pa.float64()),
       ("version", pa.string()),                        # cuspcore version
       ("trial", pa.int64()),                           # search trial number (null: a study)
       ("strategy", pa.string()),                       # search strategy (null: a study)
       ("row_digest", pa.string())],                    # sha256 of all the values above
    metadata={b"explore.schema": SCHEMA_VERSION})

RESULT_COLUMNS = ("max_cusps", "n_boundaries", "boundaries", "boundaries_exact", "intervals")
_DIGESTED = tuple(n for n in SCHEMA.names if n != "row_digest")


def build_row(c: Candidate, study: str, result: dict, *, trial: int | None = None,
              strategy: str | None = None) -> dict:
    """The complete row of one geometry: the identity columns of candidate ``c`` (deterministic)
    and the result columns of its evaluation (``ok_result`` or ``failure``, with ``elapsed_s``
    and ``version``).  Every row of a study or a search is built here."""
    row = {"geometry_id": c.geometry_id, "study": study, "sample_index": c.index}
    row.update({f: c.values[f] for f in FIELDS})
    row.update({float_column(f): float(Fraction(c.values[f])) for f in FIELDS})
    row["sigma"] = c.sigma
    row["trial"], row["strategy"] = trial, strategy
    missing = [k for k in ("status", "error", *RESULT_COLUMNS, "elapsed_s", "version")
               if k not in result]
    if missing:
        raise ValueError(f"result of {c.geometry_id}: missing {', '.join(missing)}")
    row.update(result)
    return row


def ok_result(analysis) -> dict:
    """Result columns of a successful ``cuspcore.Analysis``."""
    return {"status": "ok", "error": None,
            "max_cusps": analysis.max_cusps,
            "n_boundaries": len(analysis.dv_points),
            "boundaries": [p.value for p in analysis.dv_points],
            "boundaries_exact": [{"lo": to_ratio(p.lo), "hi": to_ratio(p.hi)}
                                 for p in analysis.dv_points],
            "intervals": [{"lo": iv.lo_float, "hi": iv.hi_float, "cusps": iv.cusps}
                          for iv in analysis.intervals]}


def failure(status: str, message: str) -> dict:
    """Result columns of a geometry that did not produce an analysis."""
    if status not in STATUSES[1:]:
        raise ValueError(f"status: a failed row is one of {', '.join(STATUSES[1:])}, "
                         f"got {status!r}")
    return {"status": status, "error": message, **{k: None for k in RESULT_COLUMNS}}


def _canonical(value):
    """Values as Arrow reads them back, in a form json encodes exactly (floats by repr)."""
    if isinstance(value, float):
        return {"f": value.hex()} if math.isfinite(value) else {"f": repr(value)}
    if isinstance(value, dict):
        return {k: _canonical(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_canonical(v) for v in value]
    return value


def row_digest(row: dict) -> str:
    """SHA-256 (hex) of every value of the row but the digest itself, in schema order, as
    Arrow reads them back (the store computes it from the table it writes)."""
    body = json.dumps([_canonical(row.get(k)) for k in _DIGESTED], separators=(",", ":"),
                      ensure_ascii=True)
    return hashlib.sha256(body.encode()).hexdigest()


def row_problem(row: dict) -> str | None:
    """Why a row read back cannot be used, or None: a digest that does not match its values,
    or values that no certified analysis produces (unknown status, odd counts, max_cusps not
    the intervals' maximum, DV points and intervals that do not fit together)."""
    if row.get("row_digest") != row_digest(row):
        return "its values do not match the row digest written with it"
    status = row.get("status")
    if status not in STATUSES:
        return f"unknown status {status!r}"
    if status != "ok":
        return None
    ivs, bounds = row.get("intervals"), row.get("boundaries")
    if not ivs or bounds is None or row.get("max_cusps") is None:
        return "an ok row without its intervals"
    counts = [iv["cusps"] for iv in ivs]
    if any(c is None or c < 0 or c % 2 for c in counts):
        return f"odd or negative counts {counts}"
    if row["max_cusps"] != max(counts):
        return f"max_cusps {row['max_cusps']} is not the largest interval count {max(counts)}"
    exact = row.get("boundaries_exact") or []
    if not (row.get("n_boundaries") == len(bounds) == len(ivs) - 1 == len(exact)):
        return "the numbers of DV points and intervals do not fit together"
    for i, (point, before, after) in enumerate(zip(exact, counts, counts[1:])):
        try:
            lo, hi = Fraction(point["lo"]), Fraction(point["hi"])
        except (TypeError, ValueError, ZeroDivisionError):
            return f"DV point {i + 1} has no exact isolating interval"
        if not lo <= hi:
            return f"DV point {i + 1} has an empty isolating interval"
        # one DV solution changes the count by 0 or +-2; only a point the 2^-512 refinement
        # could not split (narrower than MERGED) may hold several solutions
        if abs(after - before) > 2 and hi - lo > MERGED:
            return (f"the count jumps from {before} to {after} at DV point {i + 1}, which holds "
                    "one DV solution (a change of 0 or +-2)")
    return None


def status_counts(rows) -> dict[str, int]:
    """How many of ``rows`` (dicts with a ``status``, or the statuses themselves) have each
    status."""
    out: dict[str, int] = {}
    for r in rows:
        st = r if isinstance(r, str) else r["status"]
        out[st] = out.get(st, 0) + 1
    return out


def format_statuses(counts: dict[str, int]) -> str:
    """``1 error, 12 ok``: the counts of ``status_counts`` as every report line says them."""
    return ", ".join(f"{v} {k}" for k, v in sorted(counts.items()))
