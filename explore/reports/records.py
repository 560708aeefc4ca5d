"""Records: for each value of max_cusps found in some datasets, the best witnesses, re-checked.

A witness is an ok row; the best ones have the widest max-count interval (the largest relative
width, docs/design.md section 14: the most robust designs).  Each witness is re-established from scratch, by routes that do not
share the stored row:

1. a fresh certified ``cuspcore.analyze`` (its max_cusps must be the row's);
2. at the shortest rational rho1 inside the widest max-count interval, a proof by interval
   arithmetic alone (``cuspcore.checks.proof``, Krawczyk) of that many distinct cusps;
3. a direct certified solve of the paper's full 9-equation cusp system at that rho1
   (``cuspcore.checks.verify.direct_count``), which must find the same number;
4. ``cuspcore.checks.verify`` (parity, mirror, scaling, random direct solves, multiplicity 3), unless
   turned off.

A record is ``ok`` only if every check agrees; it is reported either way, with the reasons.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import pandas as pd

from cuspcore import CertificationError, Geometry, GeometryError, analyze, ladder
from cuspcore.arith.exact import to_str
from cuspcore.checks.proof import prove_cusps
from cuspcore.checks.verify import direct_count, verify

from ..dataset.frames import ranked
from ..study.spec import FIELDS

__all__ = ["Record", "find_records", "format_records", "witnesses"]


@dataclass
class Record:
    """One witness of ``max_cusps`` and what re-checking it established.  ``stored`` holds the
    row's geometry as written (``geometry`` is None when those values are not a geometry)."""
    geometry: Geometry | None
    stored: dict
    max_cusps: int
    source: str
    geometry_id: str
    lo: str = ""               # exact bounds of the max-count interval ]lo, hi[ ("" : 0 / inf)
    hi: str = ""
    lo_float: float = 0.0
    hi_float: float | None = None
    rho1: str = ""
    proven: int | None = None  # cusps proven by the Krawczyk certificates at rho1
    direct: int | None = None  # cusps of the full 9-equation system at rho1
    verified: bool | None = None
    problems: list[str] = field(default_factory=list)
    proof: dict | None = None
    elapsed_s: float = 0.0

    @property
    def ok(self) -> bool:
        return (not self.problems and self.proven == self.max_cusps == self.direct
                and self.verified is not False)

    def to_dict(self) -> dict:
        return {**self.stored, "max_cusps": self.max_cusps, "ok": self.ok,
                "interval": {"lo": self.lo, "hi": self.hi, "lo_float": self.lo_float,
                             "hi_float": self.hi_float},
                "rho1": self.rho1, "proven_cusps": self.proven, "direct_cusps": self.direct,
                "verify": self.verified, "problems": self.problems, "source": self.source,
                "geometry_id": self.geometry_id, "proof": self.proof}


def witnesses(frames: list[pd.DataFrame], per_value: int = 1, min_cusps: int = 0):
    """The best ``per_value`` ok rows of each max_cusps value (``ranked``: widest max-count
    interval first), over all the datasets, highest value first, each design once."""
    rows = ranked(pd.concat(frames, ignore_index=True)).drop_duplicates("geometry_id")
    rows = rows[rows["max_cusps"] >= min_cusps]
    return rows.groupby("max_cusps", sort=False).head(per_value)


def check(row, do_verify: bool = True) -> Record:
    """Re-establish one witness row (see the module docstring)."""
    t0 = time.monotonic()
    stored = {**{f: str(row[f]) for f in FIELDS}, "sigma": int(row["sigma"])}
    rec = Record(None, stored, int(row["max_cusps"]), str(row.get("study", "")),
                 row["geometry_id"])
    try:
        g = rec.geometry = Geometry(*(row[f] for f in FIELDS), sigma=int(row["sigma"]))
    except GeometryError as exc:        # a forged or damaged value: nothing to re-establish
        rec.problems.append(f"the stored geometry is not one: {exc}")
        return rec
    try:
        a = analyze(g, workers=1)
    except (ArithmeticError, RuntimeError) as exc:
        rec.problems.append(f"analyze: {type(exc).__name__}: {exc}")
        return rec
    if a.max_cusps != rec.max_cusps:
        rec.problems.append(f"a fresh analysis gives max_cusps {a.max_cusps}, "
                            f"the row {rec.max_cusps}")
    best = ladder.widest(a.intervals)
    rec.lo, rec.hi = best.exact_ends()
    rec.lo_float, rec.hi_float = best.lo_float, best.hi_float
    rec.rho1 = to_str(best.sample)
    try:
        proof = prove_cusps(g, best.sample)
        rec.proven, rec.proof = proof.count, proof.to_dict()
    except (CertificationError, RuntimeError) as exc:
        rec.problems.append(f"Krawczyk proof: {exc}")
    try:
        rec.direct = direct_count(g, best.sample)
    except (ArithmeticError, RuntimeError) as exc:
        rec.problems.append(f"direct solve: {type(exc).__name__}: {exc}")
    for name, n in (("Krawczyk proof", rec.proven), ("direct 9-equation solve", rec.direct)):
        if n is not None and n != a.max_cusps:
            rec.problems.append(f"{name}: {n} cusps at rho1={rec.rho1}, expected {a.max_cusps}")
    if do_verify:
        report = verify(g, analysis=a)
        rec.verified = report.ok
        rec.problems += [f"verify: {c.name}: {c.detail}" for c in report.failures]
    rec.elapsed_s = time.monotonic() - t0
    return rec


def find_records(frames: list[pd.DataFrame], per_value: int = 1, min_cusps: int = 0,
                 verify: bool = True) -> list[Record]:
    """The checked witnesses of every max_cusps value (see ``witnesses`` and ``check``)."""
    return [check(row, verify) for _, row in witnesses(frames, per_value, min_cusps).iterrows()]


def format_records(records: list[Record]) -> str:
    """A readable table, one witness per line, then its problems."""
    head = (f"{'cusps':>5}  {'ok':<4} {'geometry (A2x, A3x, A3y, d1, d2, d3, sigma)':<52} "
            f"{'max-count interval of rho1':<30} {'rho1':>12}  proven direct verify")
    lines = [head]
    for r in records:
        s = r.stored
        geo = ", ".join(s[f] for f in FIELDS) + f", {s['sigma']:+d}"
        hi = "inf" if r.hi_float is None else f"{r.hi_float:.8g}"
        span = f"]{r.lo_float:.8g}, {hi}["
        verdict = "-" if r.verified is None else "pass" if r.verified else "FAIL"
        lines.append(f"{r.max_cusps:>5}  {'yes' if r.ok else 'NO':<4} {geo:<52} {span:<30} "
                     f"{r.rho1:>12}  {_n(r.proven):>6} {_n(r.direct):>6} {verdict:>6}")
        lines += [f"       problem: {p}" for p in r.problems]
    return "\n".join(lines)


def _n(v) -> str:
    return "-" if v is None else str(v)
