"""The figure of a family (``cuspcore family --plot``): the DV points against t."""
from __future__ import annotations

from fractions import Fraction

import numpy as np

from ..family import Family, _kinds

__all__ = ["plot_family"]


def plot_family(fam: Family, ax=None):
    """rho1 of every tracked DV point against t (solid: births, minima of rho1 on the cusp
    curve; dashed: deaths, maxima), the max-count region of each segment shaded (between the
    tracked DV points that bound the max-count intervals of the segment's sample), events
    marked and numbered, each segment's exact max_cusps written in.  Draws on ``ax`` (a new
    Figure when None) and returns the Axes.  Display only: the lines are the float tracking;
    the events' enclosures and the segments' counts are the certified ones."""
    if ax is None:
        from matplotlib.figure import Figure
        ax = Figure(figsize=(10, 6), layout="constrained").add_subplot()
    tr = fam.tracking
    kinds = _kinds(fam.analyses[Fraction(0)])
    order = np.argsort([p.rho[0] for p in tr.points])
    rank = {int(p): r for r, p in enumerate(order)}
    for p in tr.points:
        kind = kinds[rank[p.label]] if rank[p.label] < len(kinds) else 0
        ax.plot(p.ts, p.rho, "-" if kind > 0 else "--", lw=1,
                color="tab:blue" if kind > 0 else "tab:red" if kind < 0 else "grey")
    # shading: for each segment, the max-count intervals at the sample, bounded by tracked points
    for s in fam.segments:
        a = fam.analyses[s.sample]
        ts = float(s.sample)
        rhos = {p.label: float(np.hypot(*p.state_at(ts)[:2])) for p in tr.points}
        by_value = sorted(rhos, key=rhos.get)
        for n, iv in enumerate(a.intervals):
            if iv.cusps != a.max_cusps:
                continue
            lo_l = by_value[n - 1] if n >= 1 and n - 1 < len(by_value) else None
            hi_l = by_value[n] if n < len(by_value) else None
            grid = np.linspace(float(s.t_lo), float(s.t_hi), 40)
            lo = [0.0 if lo_l is None else np.hypot(*tr.points[lo_l].state_at(t)[:2]) for t in grid]
            hi = [np.nan if hi_l is None else np.hypot(*tr.points[hi_l].state_at(t)[:2])
                  for t in grid]
            if hi_l is not None:
                ax.fill_between(grid, lo, hi, color="gold", alpha=0.35, lw=0)
    # each run of segments with one max_cusps gets its count once (narrow segments would
    # overprint each other)
    ymax = max(float(np.max(p.rho)) for p in tr.points)
    runs = []
    for s in fam.segments:
        if runs and runs[-1][2] == s.max_cusps:
            runs[-1][1] = s.t_hi
        else:
            runs.append([s.t_lo, s.t_hi, s.max_cusps])
    for lo, hi, m in runs:
        ax.text((float(lo) + float(hi)) / 2, ymax * 1.03, f"max {m}", ha="center", fontsize=8,
                gid="segment-max")
    for n, e in enumerate(fam.events, 1):
        t = float((e.t_lo + e.t_hi) / 2)
        changes = e.max_cusps_before != e.max_cusps_after
        ax.axvline(t, color="tab:orange" if changes else "k" if e.certified else "grey",
                   lw=1.6 if changes else 0.5, ls="-" if e.certified else ":", gid="event")
        if changes:
            ax.annotate(f"{e.max_cusps_before} -> {e.max_cusps_after}", (t, 0.02),
                        xycoords=("data", "axes fraction"), xytext=(-4, 0),
                        textcoords="offset points", ha="right", fontsize=8, color="tab:orange")
        if e.rho1:
            ax.plot([t] * len(e.rho1), e.rho1, "ko", ms=3)
            ax.annotate(str(n), (t, e.rho1[0]), textcoords="offset points", xytext=(3, 3),
                        fontsize=7)
    ax.set_xlabel("t  (0: from, 1: to)")
    ax.set_ylabel("rho1 of the DV points")
    ax.set_title("DV points along the family (solid: births, dashed: deaths; shaded: the "
                 "max-count intervals)\nvertical lines: certified events, orange where "
                 "max_cusps changes", fontsize=9)
    return ax
