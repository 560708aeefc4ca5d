"""Re-verification of stored ok rows (``explore verify``): ``cuspcore.checks.verify.verify`` on each
geometry, plus a check that the stored row equals a fresh ``cuspcore.analyze`` (counts exactly,
DV points to 1e-9).
"""
from __future__ import annotations

import json
import math
from fractions import Fraction

import pandas as pd

import cuspcore.checks.verify
from cuspcore import Geometry, GeometryError, analyze, ladder

from ..study.spec import FIELDS

__all__ = ["verify_rows", "compare_row", "refused_again", "check_boundaries", "check_drawn"]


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
        hi, fresh = ladder.upper(s["hi"]), ladder.upper(iv.hi_float)
        same = [math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)     # isclose(inf, inf) holds
                for a, b in ((s["lo"], iv.lo_float), (hi, fresh))]
        if s["cusps"] != iv.cusps or not all(same):
            diffs.append(f"interval {i}: stored ({s['lo']}, {hi}, {s['cusps']}) != "
                         f"({iv.lo_float}, {fresh}, {iv.cusps})")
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
        result = cuspcore.checks.verify.verify(g, workers=1, analysis=analysis)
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


def _on_segment(point, a: dict, b: dict, axes) -> bool:
    """The exact box ``point`` (x_lo..y_hi) lies on the segment from design a to design b."""
    (x, y) = axes
    ax, ay, bx, by = (Fraction(v) for v in (a[x], a[y], b[x], b[y]))
    lo = [Fraction(point[k]) for k in ("x_lo", "y_lo")]
    hi = [Fraction(point[k]) for k in ("x_hi", "y_hi")]
    ts = []
    for (p, q), l, h in zip(((ax, bx), (ay, by)), lo, hi):
        if p == q:
            if not l == h == p:
                return False
            continue
        ts += [(l - p) / (q - p), (h - p) / (q - p)]
    return all(0 <= t <= 1 for t in ts)


def check_boundaries(rows, boundaries, families, axes) -> list[str]:
    """What is wrong with a map's boundary points (``explore.load_boundaries``) against its
    verified rows and families (empty: every point holds): both designs are ok rows of the
    dataset; a bracket's counts are theirs and its ends are their exact designs; an event lies
    on the segment between them, with counts of opposite sides, and its family (a verified row of
    ``families/``) holds a certified event with that enclosure."""
    by_id = {r["geometry_id"]: r for r in rows.to_dict("records")}
    fams = {(r["from_" + axes[0]], r["from_" + axes[1]], r["to_" + axes[0]],
             r["to_" + axes[1]]): r for r in families.to_dict("records")} if len(families) else {}
    out = []
    for n, p in enumerate(boundaries.to_dict("records"), 1):
        a, b = by_id.get(p["geometry_id_a"]), by_id.get(p["geometry_id_b"])
        if a is None or b is None or a["status"] != "ok" or b["status"] != "ok":
            out.append(f"boundary point {n}: its designs are not ok rows of the dataset")
            continue
        if p["kind"] == "bracket":
            if (a["max_cusps"], b["max_cusps"]) != (p["max_cusps_a"], p["max_cusps_b"]):
                out.append(f"boundary point {n}: counts {p['max_cusps_a']} / {p['max_cusps_b']} "
                           f"!= the rows' {a['max_cusps']} / {b['max_cusps']}")
            ends = [Fraction(p[k]) for k in ("x_lo", "y_lo", "x_hi", "y_hi")]
            if ends != [Fraction(v) for v in (a[axes[0]], a[axes[1]], b[axes[0]], b[axes[1]])]:
                out.append(f"boundary point {n}: its ends are not the designs of its rows")
            continue
        if not _on_segment(p, a, b, axes):
            out.append(f"boundary point {n}: its enclosure is not on the edge of its rows")
            continue
        fam = fams.get((a[axes[0]], a[axes[1]], b[axes[0]], b[axes[1]]))
        events = json.loads(fam["events"]) if fam is not None and fam["status"] == "ok" else []
        span = [Fraction(v) for v in (a[axes[0]], b[axes[0]], a[axes[1]], b[axes[1]])]
        k = 0 if span[0] != span[1] else 2
        t_of = lambda v: (Fraction(v) - span[k]) / (span[k + 1] - span[k])  # noqa: E731
        key = "x" if k == 0 else "y"
        want = (t_of(p[f"{key}_lo"]), t_of(p[f"{key}_hi"]))
        if not any(e["certified"] and (Fraction(e["t_lo"]), Fraction(e["t_hi"])) == want
                   and (e["max_cusps_before"], e["max_cusps_after"])
                   == (p["max_cusps_a"], p["max_cusps_b"]) for e in events):
            out.append(f"boundary point {n}: no certified event of the family of its edge has "
                       "this enclosure and these counts")
    return out


def check_drawn(m, rows, regions, vertices, *, sample: int, seed: int = 0,
                analyse=None) -> tuple[list[str], int]:
    """What is wrong with a map drawn from its boundaries against fresh analyses (empty: all
    holds), and the number of analyses made.  Every region's count is its sample's row in the
    dataset and a fresh ``cuspcore.analyze`` there; for ``sample`` certified lattice vertices
    drawn at random (not on the frame, not junctions), fresh analyses on the vertex's line just
    outside its enclosure (the shortest rationals within 2^-40 of the range) have the counts
    ``max_cusps_a`` and ``max_cusps_b`` it states."""
    import random

    from cuspcore import Geometry, analyze
    from cuspcore.arith.exact import simplest_between

    analyse = analyse or (lambda g: analyze(g, workers=1).max_cusps)
    fixed = m.design(0, 0)

    def count_at(x, y):
        values = dict(fixed)
        values[m.x], values[m.y] = Fraction(x), Fraction(y)
        return analyse(Geometry(*(values[f] for f in Geometry.FIELDS), sigma=m.sigma))

    by_id = {r["geometry_id"]: r for r in rows.to_dict("records")}
    out, n = [], 0
    for r in regions.to_dict("records"):
        if r["status"] != "ok":
            continue
        row = by_id.get(r["geometry_id"])
        if row is None or row["status"] != "ok" or row["max_cusps"] != r["max_cusps"]:
            out.append(f"region {r['region']}: its sample is not an ok row of the dataset with "
                       f"{r['max_cusps']} cusps")
            continue
        fresh = count_at(r["sample_x"], r["sample_y"])
        n += 1
        if fresh != r["max_cusps"]:
            out.append(f"region {r['region']}: {r['max_cusps']} stored, a fresh analysis at "
                       f"its sample gives {fresh}")
    # the vertices on the frame have no region on their outer side, and a junction is a point
    # of two curves (no single crossing to step across): not sampled
    certified = [v for v in vertices.to_dict("records") if v["certified"]
                 and not v["certified_by"].startswith("junction")
                 and not pd.isna(v["max_cusps_a"]) and not pd.isna(v["max_cusps_b"])]
    rng = random.Random(seed)
    for v in rng.sample(certified, min(sample, len(certified))):
        lo = [Fraction(v["x_lo"]), Fraction(v["y_lo"])]
        hi = [Fraction(v["x_hi"]), Fraction(v["y_hi"])]
        k = 0 if lo[0] != hi[0] else 1                 # the coordinate that moves on the line
        span = m.study.params[m.x if k == 0 else m.y].range
        step = (span[1] - span[0]) / 2 ** 40
        below, above = list(lo), list(hi)
        # the shortest rationals just outside (the enclosure's ends have ~30 digits)
        below[k] = simplest_between(lo[k] - step, lo[k])
        above[k] = simplest_between(hi[k], hi[k] + step)
        got = (count_at(*below), count_at(*above))
        n += 2
        stated = (int(v["max_cusps_a"]), int(v["max_cusps_b"]))
        if got != stated:
            out.append(f"vertex {v['curve']}.{v['seq']}: counts {stated[0]} / {stated[1]} "
                       f"stated, fresh analyses just outside its enclosure give {got[0]} / "
                       f"{got[1]}")
    return out, n
