"""A study's report: one self-contained HTML file (figures embedded as base64 PNG, no script,
no network) that a study's owner opens first.

Sections: status counts and timing percentiles; the distribution of max_cusps per sigma; the
parameters against max_cusps (parallel coordinates); the top designs, the first few of them
re-analysed with ``cuspcore.analyze`` (certified) and drawn (count ladder and the slice at the
sample inside the widest max-count interval); the failures; and, for a search dataset (columns
``trial`` and ``strategy`` present and non-null), the best count against evaluations per
strategy.  Figures are ``matplotlib.figure.Figure`` objects (no pyplot); floats are for display.
"""
from __future__ import annotations

import base64
import html
import io
import json
import math
import os
import tempfile
import time
from fractions import Fraction
from pathlib import Path

import numpy as np
import pandas as pd

import cuspcore
from cuspcore import Geometry, ladder
from cuspcore.arith.exact import to_str
from cuspcore.display.plots import counts_figure, plot_slice

from ..dataset.frames import load, summary, top
from ..study.spec import FIELDS

__all__ = ["report_html", "write_report", "families_section", "families_figure", "is_search", "search_figure",
           "search_evaluations", "best_so_far", "max_cusps_figure", "parallel_figure"]

MAX_FAILURES = 200          # rows of the failures table (the rest is counted)
PALETTE = ["#4c72b0", "#dd8452", "#55a868", "#c44e52", "#8172b3", "#937860", "#da8bc3",
           "#8c8c8c", "#ccb974", "#64b5cd"]

CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; margin: 2em auto;
       max-width: 1180px; padding: 0 1em; color: #222; line-height: 1.4; }
h1 { font-size: 1.6em; margin-bottom: 0.2em; }
h2 { font-size: 1.25em; border-bottom: 1px solid #ccc; padding-bottom: 0.2em; margin-top: 2em; }
h3 { font-size: 1.05em; margin-bottom: 0.3em; }
p.meta { color: #555; margin-top: 0; }
table { border-collapse: collapse; margin: 0.6em 0; font-size: 0.88em; }
th, td { border: 1px solid #d5d5d5; padding: 0.25em 0.6em; text-align: right; }
th { background: #f2f2f2; }
td.text, th.text { text-align: left; }
td.err { text-align: left; font-family: ui-monospace, monospace; font-size: 0.9em;
         max-width: 46em; overflow-wrap: anywhere; }
img { max-width: 100%; height: auto; display: block; margin: 0.4em 0; }
figure { margin: 0.8em 0; }
figcaption { color: #555; font-size: 0.88em; }
.note { color: #555; font-size: 0.9em; }
.warn { color: #a00; font-weight: bold; }
.slice { max-width: 720px; }
"""


# -- helpers ---------------------------------------------------------------------------------------

def _esc(x) -> str:
    return html.escape(str(x), quote=True)


def _png(fig, dpi: int = 100) -> str:
    """The figure as an <img> with a base64 PNG data URI (no metadata, no external reference)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
    data = base64.b64encode(buf.getvalue()).decode("ascii")
    return f'<img alt="figure" src="data:image/png;base64,{data}">'


def _figure(fig, caption: str = "", dpi: int = 100) -> str:
    cap = f"<figcaption>{_esc(caption)}</figcaption>" if caption else ""
    return f"<figure>{_png(fig, dpi)}{cap}</figure>"


def _table(rows: list[list], header: list[str], text_cols=(), err_cols=()) -> str:
    def cell(tag, j, v):
        cls = (' class="err"' if j in err_cols and tag == "td" else
               ' class="text"' if j in text_cols else "")
        return f"<{tag}{cls}>{_esc(v)}</{tag}>"
    head = "".join(cell("th", j, h) for j, h in enumerate(header))
    body = "".join("<tr>" + "".join(cell("td", j, v) for j, v in enumerate(r)) + "</tr>"
                   for r in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _fmt(v, digits: int = 3) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)) or v is pd.NA:
        return "-"
    if isinstance(v, float):
        return "inf" if math.isinf(v) else f"{v:.{digits}f}"
    return str(v)


def _width(v) -> str:
    """A max-count interval's width: significant digits (widths go down to 1e-11)."""
    return _fmt(v) if not isinstance(v, float) or math.isnan(v) or math.isinf(v) else f"{v:.3g}"


def _new_figure(w: float, h: float):
    from matplotlib.figure import Figure
    return Figure(figsize=(w, h), layout="constrained")


def is_search(df: pd.DataFrame) -> bool:
    """True for a search dataset: columns ``trial`` and ``strategy`` present and non-null."""
    return ({"trial", "strategy"} <= set(df.columns) and bool(df["trial"].notna().any())
            and bool(df["strategy"].notna().any()))


def _geometry(row) -> Geometry:
    return Geometry(*(row[f] for f in FIELDS), sigma=int(row["sigma"]))


# -- sections --------------------------------------------------------------------------------------

def _status_section(df: pd.DataFrame) -> str:
    s = summary(df)
    total = max(s["geometries"], 1)
    rows = [[k, v, f"{100 * v / total:.1f}%"] for k, v in s["status"].items()]
    out = ["<h2>Status and timing</h2>",
           _table(rows, ["status", "rows", "share"], text_cols=(0,))]
    t = s["elapsed_s"]
    if t:
        keys = ("mean", "p50", "p90", "p99", "max", "total")
        out.append(_table([[f"{t[k]:.2f}" for k in keys]], [f"{k} (s)" for k in keys]))
        out.append('<p class="note">elapsed_s per geometry (every status).</p>')
    if s["error_kinds"]:
        out.append(_table([[k, v] for k, v in s["error_kinds"].items()],
                          ["error kind (text before the first ':')", "rows"], text_cols=(0,)))
    return "\n".join(out)


def max_cusps_figure(ok: pd.DataFrame):
    """Bars: how many ok designs reach each max_cusps, one bar per sigma (gid ``sigma+1`` /
    ``sigma-1``), labelled with their heights."""
    counts = sorted(int(v) for v in ok["max_cusps"].dropna().unique())
    sigmas = sorted(int(s) for s in ok["sigma"].unique())
    fig = _new_figure(7.5, 3.6)
    ax = fig.add_subplot()
    width = 0.8 / max(len(sigmas), 1)
    for k, sg in enumerate(sigmas):
        sub = ok[ok["sigma"] == sg]["max_cusps"].value_counts()
        ys = [int(sub.get(c, 0)) for c in counts]
        xs = np.arange(len(counts)) + (k - (len(sigmas) - 1) / 2) * width
        bars = ax.bar(xs, ys, width * 0.95, color=PALETTE[k % len(PALETTE)],
                      label=f"sigma = {sg:+d} ({int(sub.sum())} designs)", gid=f"sigma{sg:+d}")
        ax.bar_label(bars, [str(y) if y else "" for y in ys], fontsize=8, padding=1)
    ax.set_xticks(np.arange(len(counts)), [str(c) for c in counts])
    ax.set_xlabel("max_cusps (certified maximum over rho1)")
    ax.set_ylabel("designs")
    ax.margins(y=0.15)
    ax.legend(fontsize=8, frameon=False)
    ax.set_title("distribution of max_cusps per platform orientation", fontsize=10)
    return fig


def parallel_figure(ok: pd.DataFrame):
    """Parallel coordinates: one polyline per ok design over the six parameters (each axis
    scaled to its own range) and max_cusps, coloured by max_cusps, highest drawn last."""
    from matplotlib.collections import LineCollection
    from matplotlib.lines import Line2D
    cols = [f"{f}_float" for f in FIELDS]
    data = ok[cols].to_numpy(dtype=float)
    mc = ok["max_cusps"].to_numpy(dtype=float)
    table = np.column_stack([data, mc])
    lo, hi = table.min(axis=0), table.max(axis=0)
    span = np.where(hi > lo, hi - lo, 1.0)
    scaled = np.where(hi > lo, (table - lo) / span, 0.5)
    # on an axis with few distinct values the lines would hide each other: spread them a little
    rng = np.random.default_rng(0)
    for j in range(table.shape[1]):
        if len(np.unique(table[:, j])) <= 12:
            scaled[:, j] += rng.uniform(-0.025, 0.025, len(table))
    levels = sorted(set(int(v) for v in mc))
    color_of = {c: PALETTE[i % len(PALETTE)] for i, c in enumerate(levels)}
    order = np.argsort(mc, kind="stable")
    xs = np.arange(table.shape[1])
    segs = [np.column_stack([xs, scaled[i]]) for i in order]
    colors = [color_of[int(mc[i])] for i in order]
    fig = _new_figure(10.5, 4.6)
    ax = fig.add_subplot()
    # common counts fade with the number of lines; rare ones (< 5% of the designs, usually the
    # highest counts, the interesting ones) stay opaque and a little thicker
    base = 0.8 if len(ok) <= 100 else 0.35 if len(ok) <= 1000 else 0.2
    share = {c: float(np.mean(mc == c)) for c in levels}
    rare = [share[int(mc[i])] < 0.05 for i in order]
    ax.add_collection(LineCollection(
        segs, colors=colors, gid="parameters",
        linewidths=[1.4 if r else 0.9 for r in rare],
        alpha=None if not len(segs) else [0.9 if r else base for r in rare]))
    names = [*FIELDS, "max_cusps"]
    for j in xs:
        ax.axvline(j, color="0.3", lw=0.8, zorder=3)
        digits = "g" if j == len(xs) - 1 else ".4g"
        ax.text(j, -0.06, f"{lo[j]:{digits}}", ha="center", va="top", fontsize=9)
        if hi[j] > lo[j]:
            ax.text(j, 1.06, f"{hi[j]:{digits}}", ha="center", va="bottom", fontsize=9)
    ax.set_xticks(xs, names, fontsize=9)
    ax.tick_params(axis="x", pad=16, length=0)
    ax.set_yticks([])
    ax.set_xlim(-0.3, len(xs) - 0.7)
    ax.set_ylim(-0.14, 1.14)
    for side in ("top", "right", "left", "bottom"):
        ax.spines[side].set_visible(False)
    handles = [Line2D([], [], color=color_of[c], lw=2.5) for c in levels]
    ax.legend(handles, [f"{c} cusps" for c in levels], loc="upper left",
              bbox_to_anchor=(1.0, 1.0), fontsize=8, frameon=False, title="max_cusps",
              title_fontsize=8)
    ax.set_title("parameters against max_cusps: one line per ok design; each axis from its "
                 "minimum to its maximum (discrete values spread slightly)", fontsize=10)
    return fig


def _reanalysed(best: pd.DataFrame, n_figures: int, workers, timeout) -> dict:
    """geometry_id -> a fresh ``cuspcore.analyze`` (or the exception it raised) of the first
    ``n_figures`` top designs."""
    out = {}
    for _, r in best.head(n_figures).iterrows():
        try:
            out[r.geometry_id] = cuspcore.analyze(_geometry(r), workers=workers, timeout=timeout)
        except Exception as exc:  # noqa: BLE001 - a report shows what failed and goes on
            out[r.geometry_id] = exc
    return out


def _established(r, fresh: dict) -> str:
    a = fresh.get(r.geometry_id)
    if a is None:
        return "stored"
    if isinstance(a, BaseException):
        return "re-analysis failed"
    return "re-established" if a.max_cusps == int(r.max_cusps) else "DIFFERS"


SHORT = 16


def _short(value) -> str:
    """A stored exact value as the table shows it: itself, or to 10 digits with an ellipsis
    when longer than ``SHORT`` characters."""
    text = str(value)
    if len(text) <= SHORT:
        return text
    return f"{float(Fraction(text)):.10g}\u2026"


def _top_section(df: pd.DataFrame, n_top: int, n_figures: int, workers, timeout) -> str:
    best = top(df, n_top)
    out = [f"<h2>Top {len(best)} designs</h2>",
           '<p class="note">Ranked by max_cusps, then by the width of the rho1 range reaching '
           "it (width: the relative width of the widest max-count interval), then geometry_id. "
           "The values are the stored ones; the column <em>count</em> says which were "
           "re-established now by a fresh certified analysis (the first "
           f"{min(n_figures, len(best))}, drawn below) and which are only stored (a stored "
           "row is checked for corruption, not re-proven: <code>explore verify --all</code> "
           "and <code>explore records</code> re-establish them). An exact value longer than "
           f"{SHORT} characters (a map's sample point in a thin region) is shown to 10 "
           "digits, marked with an ellipsis; the dataset holds it exactly.</p>"]
    if best.empty:
        out.append("<p>No ok rows.</p>")
        return "\n".join(out)
    fresh = _reanalysed(best, n_figures, workers, timeout)
    rows = [[i + 1, r.geometry_id, *(_short(r[f]) for f in FIELDS), f"{int(r.sigma):+d}",
             r.max_cusps, _established(r, fresh), _width(r.width), r.n_boundaries,
             _fmt(r.elapsed_s, 2)]
            for i, r in best.iterrows()]
    out.append(_table(rows, ["#", "geometry_id", *FIELDS, "sigma", "max_cusps", "count", "width",
                             "DV points", "elapsed_s"], text_cols=(1, 10)))
    for i, r in best.head(n_figures).iterrows():
        g = _geometry(r)
        out.append(f"<h3>#{i + 1} {_esc(r.geometry_id)}: {_esc(str(g))}</h3>")
        a = fresh[r.geometry_id]
        if isinstance(a, BaseException):
            out.append(f'<p class="warn">re-analysis failed: {_esc(type(a).__name__)}: '
                       f"{_esc(a)}</p>")
            continue
        if a.max_cusps != int(r.max_cusps):
            out.append(f'<p class="warn">the stored row says {r.max_cusps} cusps, the '
                       f"re-analysis {a.max_cusps}: the stored result is out of date.</p>")
        iv = ladder.widest(a.intervals)
        hi = f"{ladder.upper(iv.hi_float):.9g}"
        width = "unbounded" if iv.hi is None else f"width {ladder.width(iv):.3g}"
        sample = to_str(iv.sample)
        fig_counts = counts_figure(a)
        try:
            fig_slice = plot_slice(g, iv.sample).figure
            slice_html = _figure(fig_slice, f"the slice rho1 = {sample}, inside the widest "
                                            f"interval with {a.max_cusps} cusps")
        except Exception as exc:  # noqa: BLE001
            slice_html = f'<p class="warn">slice failed: {_esc(exc)}</p>'
        out.append(f'<p class="note">Re-analysed now with cuspcore.analyze (certified): '
                   f"{len(a.dv_points)} DV points, at most {a.max_cusps} cusps; widest "
                   f"max-count interval ]{iv.lo_float:.9g}, {hi}[ ({width}).</p>")
        out.append(_figure(fig_counts, "the count ladder (the paper's Table 3, for this design): "
                           "true scale above, every interval at the same width below"))
        out.append(f'<div class="slice">{slice_html}</div>')
    return "\n".join(out)


def _failures_section(df: pd.DataFrame) -> str:
    bad = df[df["status"] != "ok"]
    out = [f"<h2>Failures ({len(bad)} rows)</h2>"]
    if bad.empty:
        out.append("<p>None: every row is ok.</p>")
        return "\n".join(out)
    rows = []
    for r in bad.head(MAX_FAILURES).itertuples(index=False):
        err = "" if r.error is None or (isinstance(r.error, float)) else str(r.error)
        rows.append([r.sample_index, r.geometry_id, r.status,
                     *(getattr(r, f) for f in FIELDS), f"{int(r.sigma):+d}",
                     err if len(err) <= 300 else err[:297] + "..."])
    out.append(_table(rows, ["sample_index", "geometry_id", "status", *FIELDS, "sigma", "error"],
                      text_cols=(1, 2, len(FIELDS) + 4), err_cols=(len(FIELDS) + 4,)))
    if len(bad) > MAX_FAILURES:
        out.append(f'<p class="note">... and {len(bad) - MAX_FAILURES} more rows.</p>')
    return "\n".join(out)


def search_evaluations(df: pd.DataFrame) -> dict:
    """strategy -> one row per evaluation (a trial: a design, with both its orientations when
    both are searched) in evaluation order: ``max_cusps`` (the better ok orientation, NaN when
    none is ok), ``rows`` and ``ok`` (its rows, and how many are ok)."""
    rows = df[df["strategy"].notna()].copy()
    rows["_ok"] = (pd.to_numeric(rows["max_cusps"], errors="coerce").astype("float64")
                   .where(rows["status"] == "ok"))
    # rows written without a trial number (none should be) are evaluations of their own
    rows["_eval"] = rows["trial"].astype("Int64").astype(str).where(rows["trial"].notna(),
                                                                      "row" + rows["geometry_id"])
    out = {}
    for name, sub in rows.groupby("strategy", sort=True):
        per = sub.groupby("_eval", sort=False).agg(first=("sample_index", "min"),
                                                  max_cusps=("_ok", "max"),
                                                  rows=("status", "size"),
                                                  ok=("status", lambda s: int((s == "ok").sum())))
        out[str(name)] = per.sort_values("first", kind="stable").reset_index(drop=True)
    return out


def best_so_far(evaluations: pd.DataFrame) -> np.ndarray:
    """The best max_cusps after each evaluation (NaN before the first ok one); ``max_cusps``
    is NaN (or the row not ``ok``, when a ``status`` column is given) for a failed one."""
    counts = pd.to_numeric(evaluations["max_cusps"], errors="coerce").to_numpy(dtype=float)
    if "status" in evaluations:
        counts = np.where(evaluations["status"].to_numpy() == "ok", counts, np.nan)
    best = np.fmax.accumulate(np.nan_to_num(counts, nan=-1.0))
    return np.where(best >= 0, best, np.nan)


def search_figure(df: pd.DataFrame):
    """Best certified count against evaluations (designs), one step line per strategy (gid
    ``search-best``, label starting with the strategy's name); improvements are marked."""
    fig = _new_figure(9.5, 3.8)
    ax = fig.add_subplot()
    styles = ["-", "--", "-.", ":"]
    for k, (name, evals) in enumerate(search_evaluations(df).items()):
        best = best_so_far(evals)
        n = np.arange(1, len(best) + 1)
        color = PALETTE[k % len(PALETTE)]
        ax.step(n, best, where="post", lw=1.8, ls=styles[k % len(styles)], color=color,
                label=f"{name} ({len(evals)} evaluations)", gid="search-best")
        up = np.nonzero(np.diff(np.nan_to_num(best, nan=-1.0), prepend=-1.0) > 0)[0]
        ax.plot(n[up], best[up], linestyle="none", marker="o", ms=5, color=color)
    ax.set_xlabel("evaluations of the strategy (designs, in the order they were evaluated)")
    ax.set_ylabel("best max_cusps so far")
    ax.yaxis.get_major_locator().set_params(integer=True)
    ax.margins(y=0.12)
    ax.grid(True, lw=0.4, color="0.88")
    ax.legend(fontsize=8, frameon=False, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    ax.set_title("search: best certified count against evaluations, per strategy "
                 "(dots: improvements)", fontsize=10)
    return fig


def _search_section(df: pd.DataFrame) -> str:
    table = []
    for name, evals in search_evaluations(df).items():
        best = best_so_far(evals)
        reached = "-" if np.all(np.isnan(best)) else int(np.nanmax(best))
        first = "-" if reached == "-" else int(np.argmax(best == reached)) + 1
        table.append([name, len(evals), int(evals["rows"].sum()), int(evals["ok"].sum()),
                      reached, first])
    return "\n".join(["<h2>Search progress</h2>", _figure(search_figure(df)),
                      "<p>One evaluation is one design (a trial), with both its platform "
                      "orientations when both are searched; it is worth its better one.</p>",
                      _table(table, ["strategy", "evaluations", "rows", "rows ok",
                                     "best max_cusps", "evaluations to reach it"],
                             text_cols=(0,))])


# -- the report ------------------------------------------------------------------------------------

def report_html(df: pd.DataFrame, *, name: str | None = None, n_top: int = 10,
                n_figures: int = 3, workers: int | None = None,
                timeout: float | None = 300, chart: str = "", kind: str | None = None) -> str:
    """The report of the study rows ``df`` (as from ``explore.load``) as one HTML document.

    The first ``n_figures`` of the ``n_top`` best designs are re-analysed with
    ``cuspcore.analyze`` (``workers``, ``timeout``) and drawn.  Search columns ``trial`` and
    ``strategy`` are optional (their section appears only when they are present); ``chart``
    is the HTML of a map's chart (``map_section``) or of a dataset's families
    (``families_section``), placed first; ``kind`` titles the report (default: Search or
    Study).  Without rows (a families dataset) only ``chart`` is shown."""
    name = name or ", ".join(sorted(df["study"].dropna().unique())) or "study"
    ok = df[df["status"] == "ok"]
    stamp = time.strftime("%Y-%m-%d %H:%M:%S %Z")
    kind = kind or ("Search" if is_search(df) else "Study")
    parts = [f"<h1>{kind} {_esc(name)}</h1>",
             f'<p class="meta">{len(df)} geometries, {len(ok)} ok; report written {stamp} by '
             f"cuspcore {_esc(cuspcore.__version__)}. Every count is certified (exact "
             "arithmetic and certified root isolation); figures are drawn in floats, for "
             "display only.</p>", chart]
    if not df.empty:
        parts.append(_status_section(df))
        if len(ok):
            parts += ["<h2>max_cusps</h2>", _figure(max_cusps_figure(ok)),
                      "<h2>Parameters against max_cusps</h2>", _figure(parallel_figure(ok))]
        parts.append(_top_section(df, n_top, n_figures, workers, timeout))
        if is_search(df):
            parts.append(_search_section(df))
        parts.append(_failures_section(df))
    body = "\n".join(parts)
    return ("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
            f"<title>{_esc(name)}: cusp-explorer report</title>\n<style>{CSS}</style>\n"
            f"</head>\n<body>\n{body}\n</body>\n</html>\n")


def map_section(results: Path, df: pd.DataFrame) -> str:
    """The chart of a map dataset (its spec read back from ``_study.json``), or "" for another
    kind of dataset."""
    import tomllib

    from ..map.boundaries import load_boundaries
    from ..map.regions import load_regions
    from ..map.spec import parse_map
    from ..study.spec import StudySpecError, parse_spec
    from .map_chart import map_figure, regions_figure
    try:
        meta = json.loads((Path(results) / "_study.json").read_text())
        if meta.get("identity", {}).get("kind") != "map":
            return ""
        spec = parse_map(parse_spec(tomllib.loads(meta["spec"]), meta.get("source", "")))
    except (OSError, ValueError, KeyError, StudySpecError, tomllib.TOMLDecodeError) as exc:
        return f'<p class="warn">the map chart cannot be drawn: {_esc(exc)}</p>'
    b, regions = load_boundaries(results), load_regions(results)
    if len(regions):
        wrong = int((~regions["agrees"]).sum())
        return ("<h2>The map</h2>" + _figure(regions_figure(spec, regions, b), f"max_cusps "
                f"over ({spec.x}, {spec.y}), drawn from its boundaries: {len(regions)} regions "
                f"(each count an exact analysis inside it; {wrong} disagreeing with a seed "
                f"line), {len(b)} curve vertices ({int(b['certified'].sum())} certified by "
                "Krawczyk boxes)", dpi=150))
    return ("<h2>The map</h2>" + _figure(map_figure(spec, df, b), f"max_cusps over "
            f"({spec.x}, {spec.y}): {len(df)} certified designs, {len(b)} boundary points "
            "(brackets between two certified designs of different counts)", dpi=150))


def families_figure(fams: pd.DataFrame):
    """max_cusps along each ok family (one step line per family over t in [0, 1], from its
    segments' exact analyses; gid ``families``), certified events that change it marked."""
    fig = _new_figure(9, 3.8)
    ax = fig.add_subplot()
    ok = fams[fams["status"] == "ok"]
    for n, (_, r) in enumerate(ok.iterrows()):
        segs = json.loads(r["segments"])
        ts = [float(Fraction(s["t_lo"])) for s in segs] + [1.0]
        ys = [s["max_cusps"] for s in segs]
        offset = 0.12 * (n - (len(ok) - 1) / 2) / max(len(ok), 1)     # overlapping lines apart
        ax.stairs([y + offset for y in ys], ts, color=PALETTE[n % len(PALETTE)], lw=1.4,
                  label=f"family {n + 1}", gid="families", baseline=None)
        for e in json.loads(r["events"]):
            if e["certified"] and e["max_cusps_before"] != e["max_cusps_after"]:
                t = float((Fraction(e["t_lo"]) + Fraction(e["t_hi"])) / 2)
                ax.plot([t], [max(e["max_cusps_before"], e["max_cusps_after"]) + offset],
                        "D", ms=4, color="crimson", gid="events")
    ax.set_xlim(0, 1)
    ax.set_xlabel("t along the family (0: the start design, 1: the end design)")
    ax.set_ylabel("max_cusps (exact analyses)")
    ax.set_title("max_cusps along each family; diamonds: certified events that change it",
                 fontsize=10)
    if 0 < len(ok) <= 14:
        ax.legend(fontsize=7, frameon=False, ncols=2, loc="best")
    return fig


def families_section(fams: pd.DataFrame) -> str:
    """The families of a dataset (``explore.load_families``): one table row per family (its end
    as the parameters that differ from its start, status, events certified / found, max_cusps
    at both ends and along it) and the figure ``families_figure``; "" without families."""
    if fams.empty:
        return ""
    # one start (families from a design to its neighbours): each row names its end by what
    # moved; several (a map's seed lines and checks): each row names both ends by the
    # parameters that differ between the families
    one_start = all(fams["from_" + f].nunique() == 1 for f in FIELDS)
    varying = [f for f in FIELDS
               if len(set(fams["from_" + f]) | set(fams["to_" + f])) > 1]
    rows = []
    for n, (_, r) in enumerate(fams.iterrows(), 1):
        if one_start:
            ends = [", ".join(f"{f}={r['to_' + f]}" for f in FIELDS
                              if r["to_" + f] != r["from_" + f]) or "(same)"]
        else:
            ends = [", ".join(f"{f}={r[side + f]}" for f in varying)
                    for side in ("from_", "to_")]
        if r["status"] == "ok":
            rows.append([n, *ends, r["status"], f"{r['n_certified']}/{r['n_events']}",
                         f"{r['max_cusps_from']} -> {r['max_cusps_to']}",
                         f"{r['max_cusps_min']}..{r['max_cusps_max']}", _fmt(r["elapsed_s"], 1)])
        else:
            rows.append([n, *ends, r["status"], "-", "-", (r["error"] or "")[:80],
                         _fmt(r["elapsed_s"], 1)])
    start = fams.iloc[0]
    if one_start:
        begin = ", ".join(f"{f}={start['from_' + f]}" for f in FIELDS)
        what = f"{len(fams)} families from {_esc(begin)}"
    else:
        fixed = ", ".join(f"{f}={start['from_' + f]}" for f in FIELDS if f not in varying)
        what = (f"{len(fams)} families between designs with {_esc(fixed or 'nothing fixed')}"
                f" (the rows give {_esc(', '.join(varying))} at both ends)")
    heads = ["#", "to"] if one_start else ["#", "from", "to"]
    k = len(heads) - 1
    out = ["<h2>Families</h2>",
           f'<p class="note">{what}, sigma {int(start["sigma"]):+d}. Counts are exact analyses; '
           "events marked certified are Krawczyk proofs (see the guarantee in each family's "
           "JSON).</p>",
           _table(rows, heads + ["status", "events certified/found", "max_cusps from -> to",
                                 "along (min..max)", "elapsed (s)"],
                  text_cols=tuple(range(1, k + 2)), err_cols=(k + 4,))]
    if (fams["status"] == "ok").any():
        out.append(_figure(families_figure(fams)))
    return "\n".join(out)


def write_report(results, out_dir=None, **options) -> Path:
    """Writes ``<out_dir>/<NAME>-report.html`` for the dataset ``results`` (a study's directory,
    read with ``explore.load``, and its families, read with ``explore.load_families``;
    ``out_dir`` defaults to it) and returns its path.  ``options`` go to ``report_html``."""
    from ..family.store import load_families
    results = Path(results)
    df = load(results)
    fams = load_families(results)
    if df.empty and fams.empty:
        raise ValueError(f"{results}: no rows stored yet")
    out_dir = Path(out_dir) if out_dir is not None else results
    out_dir.mkdir(parents=True, exist_ok=True)
    name = results.resolve().name
    target = out_dir / f"{name}-report.html"
    chart = map_section(results, df)
    kind = "Map" if chart else "Families" if df.empty else None
    text = report_html(df, name=name, chart=chart + families_section(fams), kind=kind,
                       **options)
    # an unpredictable name created exclusively in the target directory: a planted symlink is
    # never followed, and nothing is left behind when the rename fails
    fd, tmp = tempfile.mkstemp(dir=out_dir, prefix=f".{name}-report.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.chmod(tmp, 0o644)
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target
