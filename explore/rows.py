"""The result row of one geometry: its explicit Arrow schema and how rows are built.

A row always has the candidate's identity columns; ``status`` says which result columns are
filled: ``ok`` -> max_cusps, n_boundaries, boundaries, boundaries_exact, intervals; ``invalid``
/ ``error`` / ``timeout`` -> ``error`` holds the message and the result columns are null.
"""
from __future__ import annotations

from fractions import Fraction

import pyarrow as pa

from .design import Candidate
from .spec import FIELDS

__all__ = ["SCHEMA", "STATUSES", "RESULT_COLUMNS", "identity", "ok_result", "failure",
           "float_column"]

STATUSES = ("ok", "invalid", "error", "timeout")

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
       ("version", pa.string())],                        # cuspcore version
    metadata={b"explore.schema": b"1"})

RESULT_COLUMNS = ("max_cusps", "n_boundaries", "boundaries", "boundaries_exact", "intervals")


def identity(c: Candidate, study: str) -> dict:
    """The columns that depend only on the candidate (deterministic)."""
    row = {"geometry_id": c.geometry_id, "study": study, "sample_index": c.index}
    row.update({f: c.values[f] for f in FIELDS})
    row.update({float_column(f): float(Fraction(c.values[f])) for f in FIELDS})
    row["sigma"] = c.sigma
    return row


def _ratio(q: Fraction) -> str:
    """'p/q' (or an integer): DV bounds are dyadic with long expansions; this stays compact."""
    return str(q.numerator) if q.denominator == 1 else f"{q.numerator}/{q.denominator}"


def ok_result(analysis) -> dict:
    """Result columns of a successful ``cuspcore.Analysis``."""
    return {"status": "ok", "error": None,
            "max_cusps": analysis.max_cusps,
            "n_boundaries": len(analysis.boundaries),
            "boundaries": [p.value for p in analysis.boundaries],
            "boundaries_exact": [{"lo": _ratio(p.lo), "hi": _ratio(p.hi)}
                                 for p in analysis.boundaries],
            "intervals": [{"lo": iv.lo_float, "hi": iv.hi_float, "cusps": iv.cusps}
                          for iv in analysis.intervals]}


def failure(status: str, message: str) -> dict:
    """Result columns of a geometry that did not produce an analysis."""
    assert status in STATUSES[1:], status
    return {"status": status, "error": message, **{k: None for k in RESULT_COLUMNS}}
