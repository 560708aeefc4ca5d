"""Reading a study's results as pandas DataFrames: rows, intervals, the best geometries, a summary.

Everything here is read-only and works on a study still being written (it sees the batches
already renamed into place).
"""
from __future__ import annotations

import warnings

import numpy as np
import pandas as pd

from cuspcore import ladder

from .rows import STATUSES
from ..study.spec import FIELDS
from .store import DatasetWarning, scan

__all__ = ["load", "intervals", "ranked", "top", "summary", "format_summary"]


def load(path) -> pd.DataFrame:
    """One row per geometry, in sampling order (``sample_index``), with the columns of
    ``explore.dataset.rows.SCHEMA``.  ``boundaries`` holds lists of floats and ``intervals`` lists of
    dicts {lo, hi, cusps} (hi None: +infinity).  Empty DataFrame if nothing is stored yet.

    Only verified rows are returned (page checksums, row digests, certified-count sanity):
    each file that cannot be used (damaged, foreign, duplicated) is reported as a
    ``DatasetWarning`` naming it, and listed in ``df.attrs["problems"]``."""
    s = scan(path)
    for problem in s.problems:
        warnings.warn(problem.line(), DatasetWarning, stacklevel=2)
    df = s.table().to_pandas()
    for col in ("boundaries", "boundaries_exact", "intervals"):
        df[col] = [None if v is None else list(v) for v in df[col]]
    for col in ("max_cusps", "n_boundaries"):
        df[col] = df[col].astype("Int32")
    df["trial"] = df["trial"].astype("Int64")
    df = df.sort_values("sample_index", kind="stable").reset_index(drop=True)
    df.attrs["problems"] = [p.line() for p in s.problems]
    return df


def intervals(df: pd.DataFrame) -> pd.DataFrame:
    """One row per (geometry, interval) of the ok rows: geometry_id, interval (0-based position),
    lo, hi (``inf`` for the last, unbounded one) and cusps (the constant count on ]lo, hi[)."""
    out = {"geometry_id": [], "interval": [], "lo": [], "hi": [], "cusps": []}
    for gid, ivs in zip(df["geometry_id"], df["intervals"]):
        if ivs is None:
            continue
        for i, iv in enumerate(ivs):
            out["geometry_id"].append(gid)
            out["interval"].append(i)
            out["lo"].append(float(iv["lo"]))
            out["hi"].append(ladder.upper(iv["hi"]))
            out["cusps"].append(int(iv["cusps"]))
    res = pd.DataFrame(out)
    return res.astype({"interval": "int32", "lo": "float64", "hi": "float64", "cusps": "int32"})


def ranked(df: pd.DataFrame) -> pd.DataFrame:
    """The ok rows, best first: most cusps, then the largest ``width`` (a column added here:
    the relative width of the widest max-count interval, ``cuspcore.ladder.design_width``),
    then geometry_id, so the order is deterministic.  ``top``, the records and the seeds of a
    search all rank with this."""
    ok = df[df["status"] == "ok"].copy()
    ok["width"] = [ladder.design_width(v) for v in ok["intervals"]]
    return ok.sort_values(["max_cusps", "width", "geometry_id"], ascending=[False, False, True],
                          kind="stable")


def top(df: pd.DataFrame, n: int = 10) -> pd.DataFrame:
    """The ``n`` best ok geometries (``ranked``) with their ``width``."""
    cols = ["geometry_id", *FIELDS, "sigma", "max_cusps", "width", "n_boundaries", "elapsed_s"]
    return ranked(df)[cols].head(n).reset_index(drop=True)


def summary(df: pd.DataFrame) -> dict:
    """Counts by status, the distribution of max_cusps (ok rows) and timing percentiles (s)."""
    status = {s: int((df["status"] == s).sum()) for s in STATUSES}
    status.update({s: int(c) for s, c in df["status"].value_counts().items() if s not in status})
    ok = df[df["status"] == "ok"]
    dist = {int(k): int(v) for k, v in ok["max_cusps"].value_counts().sort_index().items()}
    t = df["elapsed_s"].dropna().to_numpy(dtype=float)
    timing = {}
    if len(t):
        timing = {"mean": float(t.mean()), "p50": float(np.percentile(t, 50)),
                  "p90": float(np.percentile(t, 90)), "p99": float(np.percentile(t, 99)),
                  "max": float(t.max()), "total": float(t.sum())}
    errors = df.loc[df["status"] != "ok", "error"].dropna()
    common = {str(k): int(v) for k, v in
              errors.str.split(":").str[0].value_counts().head(5).items()}
    return {"study": sorted(df["study"].unique().tolist()), "geometries": int(len(df)),
            "status": status, "max_cusps": dist, "elapsed_s": timing, "error_kinds": common}


def format_summary(s: dict) -> str:
    """The summary as readable text."""
    lines = [f"study {', '.join(s['study']) or '-'}: {s['geometries']} geometries"]
    lines.append("status:    " + "  ".join(f"{k} {v}" for k, v in s["status"].items()))
    if s["max_cusps"]:
        total = sum(s["max_cusps"].values())
        lines.append("max_cusps: (ok rows)")
        for k, v in s["max_cusps"].items():
            lines.append(f"  {k:>3} : {v:>6}  {100 * v / total:5.1f}%  {'#' * max(1, round(40 * v / total))}")
    if s["elapsed_s"]:
        t = s["elapsed_s"]
        lines.append("elapsed_s: " + "  ".join(f"{k} {t[k]:.2f}" for k in
                                              ("mean", "p50", "p90", "p99", "max", "total")))
    if s["error_kinds"]:
        lines.append("errors:    " + "  ".join(f"{k} {v}" for k, v in s["error_kinds"].items()))
    return "\n".join(lines)
