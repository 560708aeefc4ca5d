"""The figure of a family (``cuspcore family --plot``): the DV points against t."""
from __future__ import annotations

from fractions import Fraction

import numpy as np

from ..family import Family, _kinds

__all__ = ["plot_family"]


def plot_family(fam: Family, ax=None, zoom_ax=None):
    """rho1 of every tracked DV point against t (solid: births, minima of rho1 on the cusp
    curve; dashed: deaths, maxima), the max-count region of each segment shaded (between the
    tracked DV points that bound the max-count intervals of the segment's sample), events
    marked and numbered, each segment's exact max_cusps written in.  With ``ax`` None, a new
    Figure of two panels: the whole family, and below it a zoom on the rho1 band of the
    max-count regions (which are thin at the scale of all DV points); else it draws on ``ax``
    (and the zoom on ``zoom_ax`` if given).  Returns the (top) Axes.  Display only: the lines
    are the float tracking; the events' enclosures and the segments' counts are the certified
    ones."""
    if ax is None:
        from matplotlib.figure import Figure
        fig = Figure(figsize=(10, 8.5), layout="constrained")
        ax, zoom_ax = fig.subplots(2, 1, height_ratios=[1.2, 1])
    band = _draw(fam, ax, full=True)
    ax.set_title("DV points along the family (solid: births, dashed: deaths; shaded: the "
                 "max-count intervals)\nvertical lines: certified events, orange where "
                 "max_cusps changes", fontsize=9)
    if zoom_ax is not None and band is not None:
        _draw(fam, zoom_ax, full=False)
        lo, hi = band
        pad = max(0.6 * (hi - lo), 2e-3 * hi)
        zoom_ax.set_ylim(lo - pad, hi + pad)
        zoom_ax.set_title(f"zoom: rho1 in [{lo - pad:.3f}, {hi + pad:.3f}], where the "
                          "max-count intervals lie", fontsize=9)
        ax.axhspan(lo - pad, hi + pad, color="0.5", alpha=0.12, lw=0, gid="zoom-band")
    return ax


def _stagger(ts: list[float], width: float) -> list[int]:
    """A vertical slot (0, 1, 2) for each label at t, so that labels closer than ``width``
    in t do not print over each other."""
    slots, last = [], []
    for t in ts:
        used = {k for k, u in last if t - u < width}
        slot = next(k for k in range(4) if k not in used) % 3
        slots.append(slot)
        last = [(k, u) for k, u in last if t - u < width] + [(slot, t)]
    return slots


def _draw(fam: Family, ax, *, full: bool):
    """The lines, shading, events and counts on ``ax``; returns the rho1 band (lo, hi) of the
    shaded max-count regions, or None."""
    tr = fam.tracking
    kinds = _kinds(fam.analyses[Fraction(0)])
    order = np.argsort([p.rho[0] for p in tr.points])
    rank = {int(p): r for r, p in enumerate(order)}
    for p in tr.points:
        kind = kinds[rank[p.label]] if rank[p.label] < len(kinds) else 0
        ax.plot(p.ts, p.rho, "-" if kind > 0 else "--", lw=1 if full else 1.4,
                color="tab:blue" if kind > 0 else "tab:red" if kind < 0 else "grey")
    # shading: for each segment, the max-count intervals at the sample, bounded by tracked points
    band = []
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
                ax.fill_between(grid, lo, hi, color="gold", alpha=0.5, lw=0, gid="max-region")
                band += [float(np.nanmin(lo)), float(np.nanmax(hi))]
    # each run of segments with one max_cusps gets its count once (narrow segments would
    # overprint each other)
    runs = []
    for s in fam.segments:
        if runs and runs[-1][2] == s.max_cusps:
            runs[-1][1] = s.t_hi
        else:
            runs.append([s.t_lo, s.t_hi, s.max_cusps])
    for lo, hi, m in runs:
        ax.annotate(f"max {m}", ((float(lo) + float(hi)) / 2, 1.0), xytext=(0, -3),
                    xycoords=("data", "axes fraction"), textcoords="offset points",
                    ha="center", va="top", fontsize=8, gid="segment-max",
                    bbox=dict(boxstyle="round,pad=0.2", fc="white", ec="0.6", lw=0.5))
    mids = [float((e.t_lo + e.t_hi) / 2) for e in fam.events]
    slots = _stagger(mids, 0.025)
    for n, (e, t, slot) in enumerate(zip(fam.events, mids, slots), 1):
        changes = e.max_cusps_before != e.max_cusps_after
        ax.axvline(t, color="tab:orange" if changes else "k" if e.certified else "grey",
                   lw=1.6 if changes else 0.5, ls="-" if e.certified else ":", gid="event")
        if changes:
            ax.annotate(f"{e.max_cusps_before} -> {e.max_cusps_after}", (t, 0.02),
                        xycoords=("data", "axes fraction"), xytext=(-4, 0),
                        textcoords="offset points", ha="right", fontsize=8, color="tab:orange")
        if e.rho1:
            ax.plot([t] * len(e.rho1), e.rho1, "ko", ms=3)
            ax.annotate(str(n), (t, e.rho1[0]), textcoords="offset points",
                        xytext=(3, 3 + 9 * slot), fontsize=7, gid="event-number")
    ax.set_xlim(-0.02, 1.02)
    ax.set_xlabel("t  (0: from, 1: to)")
    ax.set_ylabel("rho1 of the DV points")
    return (min(band), max(band)) if band else None
