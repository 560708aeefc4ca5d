"""Re-verification of stored ok rows (``explore verify``): ``cuspcore.verify.verify`` on each
geometry, plus a check that the stored row equals a fresh ``cuspcore.analyze`` (counts exactly,
DV points to 1e-9).
"""
from __future__ import annotations

import math

import cuspcore.verify
from cuspcore import Geometry, GeometryError, analyze, ladder

from ..study.spec import FIELDS

__all__ = ["verify_rows", "compare_row", "refused_again"]


def compare_row(row: dict, analysis) -> list[str]:
    """Differences between a stored row and an ``Analysis`` of the same geometry (empty: equal)."""
    diffs = []
    if row["max_cusps"] != analysis.max_cusps:
        diffs.append(f"max_cusps stored {row['max_cusps']} != {analysis.max_cusps}")
    stored = list(row["intervals"])
    if len(stored) != len(analysis.intervals):
        diffs.append(f"{len(stored)} intervals stored != {len(analysis.intervals)}")
        return diffs
    for i, (s, iv) in enumerate(zip(stored, analysis.intervals)):
        hi = None if math.isinf(ladder.upper(s["hi"])) else s["hi"]
        same_hi = (hi is None and iv.hi_float is None) or (
            hi is not None and iv.hi_float is not None and math.isclose(hi, iv.hi_float,
                                                                        rel_tol=1e-9, abs_tol=1e-12))
        if s["cusps"] != iv.cusps or not math.isclose(s["lo"], iv.lo_float, rel_tol=1e-9,
                                                      abs_tol=1e-12) or not same_hi:
            diffs.append(f"interval {i}: stored ({s['lo']}, {hi}, {s['cusps']}) != "
                         f"({iv.lo_float}, {iv.hi_float}, {iv.cusps})")
    return diffs


def _geometry(row: dict) -> Geometry:
    return Geometry(*(row[f] for f in FIELDS), sigma=int(row["sigma"]))


def refused_again(df):
    """``(geometry_id, None)`` for each row of ``df`` (invalid rows) that cuspcore refuses
    again, else ``(geometry_id, "accepted")``."""
    for row in df.to_dict(orient="records"):
        try:
            _geometry(row)
        except (GeometryError, TypeError, ValueError):
            yield row["geometry_id"], None
            continue
        yield row["geometry_id"], "accepted"


def _check(row: dict, compare: bool) -> tuple[str, bool, str]:
    try:
        g = _geometry(row)
    except (GeometryError, TypeError, ValueError) as exc:   # a forged or damaged value
        return row["geometry_id"], False, f"the stored geometry is not one: {exc}"
    analysis, notes = None, ""
    if compare:
        # one fresh analysis serves both the comparison and the verifier
        try:
            analysis = analyze(g, workers=1)
            diffs = compare_row(row, analysis)
        except Exception as exc:    # noqa: BLE001
            diffs = [f"analyze raised {type(exc).__name__}: {exc}"]
        notes = ("\nstored row differs from a fresh analysis:\n  " + "\n  ".join(diffs) if diffs
                 else "\nstored row equals a fresh analysis")
    try:
        result = cuspcore.verify.verify(g, workers=1, analysis=analysis)
        good, text = bool(result.ok), str(result.table())
    except Exception as exc:        # noqa: BLE001 - a verifier that fails is a failed check
        good, text = False, f"verify raised {type(exc).__name__}: {exc}"
    if compare and "differs" in notes:
        good = False
    return row["geometry_id"], good, text + notes


def verify_rows(df, workers: int = 2, compare: bool = True):
    """Yield ``(geometry_id, ok, report text)`` for every row of ``df`` (ok rows of a study),
    in order; ``workers`` > 1 checks rows in parallel processes (each single-threaded)."""
    rows = [dict(r) for r in df.to_dict(orient="records")]
    if workers == 1:
        for r in rows:
            yield _check(r, compare)
        return
    from joblib import Parallel, delayed
    yield from Parallel(n_jobs=workers, backend="loky", return_as="generator")(
        delayed(_check)(r, compare) for r in rows)
