"""The figure of a family (``cuspcore family --plot``): the DV points against t."""
from __future__ import annotations

from fractions import Fraction

import numpy as np

from ..family import Family

__all__ = ["plot_family"]


ZOOM_SHARE = 0.5       # a zoom is drawn only when its band is at most this share of the view


def plot_family(fam: Family, ax=None, zoom_ax=None):
    """rho1 of every tracked DV point against t (solid: births, minima of rho1 on the cusp
    curve; dashed: deaths, maxima), the max-count region of each segment shaded (between the
    tracked DV points that bound the max-count intervals of the segment's sample), events
    marked and numbered, each segment's exact max_cusps written in.  With ``ax`` None, a new
    Figure: the whole family and, when the max-count regions are thin at the scale of all DV
    points (their rho1 band at most half of the view), a second panel below that zooms on that
    band; else it draws on ``ax`` (and the zoom on ``zoom_ax`` if given and useful; an unused
    ``zoom_ax`` is hidden).  Returns the (top) Axes.  Display only: the lines are the float
    tracking; the events' enclosures and the segments' counts are the certified ones."""
    regions = _max_regions(fam)
    band = _zoom_band(fam, regions)
    if ax is None:
        from matplotlib.figure import Figure
        if band is None:
            ax = Figure(figsize=(10, 5), layout="constrained").subplots()
        else:
            fig = Figure(figsize=(10, 8.5), layout="constrained")
            ax, zoom_ax = fig.subplots(2, 1, height_ratios=[1.2, 1])
    _draw(fam, ax, regions, full=True)
    ax.set_title("DV points along the family (solid: births, dashed: deaths; shaded: the "
                 "max-count intervals)\nvertical lines: certified events, orange where "
                 "max_cusps changes", fontsize=9)
    if zoom_ax is not None and band is None:
        zoom_ax.set_visible(False)
    elif zoom_ax is not None:
        _draw(fam, zoom_ax, regions, full=False)
        lo, hi = band
        zoom_ax.set_ylim(lo, hi)
        zoom_ax.set_title(f"zoom: rho1 in [{lo:.3f}, {hi:.3f}], where the max-count intervals "
                          "lie", fontsize=9)
        ax.axhspan(lo, hi, color="0.5", alpha=0.12, lw=0, gid="zoom-band")
    return ax


def _zoom_band(fam: Family, regions) -> tuple[float, float] | None:
    """The rho1 band of the zoom panel: the max-count regions with a margin, or None when that
    band would show most of the full view anyway (then no zoom is drawn)."""
    if not regions:
        return None
    lo = min(float(np.nanmin(r[1])) for r in regions)
    hi = max(float(np.nanmax(r[2])) for r in regions)
    pad = max(0.6 * (hi - lo), 2e-3 * hi)
    rhos = [v for p in fam.tracking.points for v in p.rho]
    view = (max(rhos) - min(rhos)) if rhos else 0.0
    if view <= 0 or (hi - lo + 2 * pad) > ZOOM_SHARE * view:
        return None
    return lo - pad, hi + pad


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


def _max_regions(fam: Family) -> list:
    """(t grid, lower rho1, upper rho1) of each bounded max-count interval of each segment's
    sample, between the tracked DV points that bound it (floats, for drawing)."""
    tr = fam.tracking
    out = []
    for s in fam.segments:
        ts = float(s.sample)
        alive = [p for p in tr.points if p.stopped is None or p.ts[-1] >= ts]
        rhos = {p.label: float(np.hypot(*p.state_at(ts)[:2])) for p in alive}
        by_value = sorted(rhos, key=rhos.get)
        for n, count in enumerate(s.counts):
            if count != s.max_cusps or n >= len(by_value):
                continue          # the unbounded last interval is not a region to shade
            lo_l = by_value[n - 1] if 1 <= n <= len(by_value) else None
            hi_l = by_value[n]
            grid = np.linspace(float(s.t_lo), float(s.t_hi), 40)
            lo = [0.0 if lo_l is None else np.hypot(*tr.points[lo_l].state_at(t)[:2])
                  for t in grid]
            hi = [np.hypot(*tr.points[hi_l].state_at(t)[:2]) for t in grid]
            out.append((grid, np.array(lo), np.array(hi)))
    return out


def _draw(fam: Family, ax, regions, *, full: bool):
    """The lines, the shaded ``regions`` (``_max_regions``), events and counts on ``ax``."""
    tr = fam.tracking
    kinds = fam.analyses[Fraction(0)].steps
    order = np.argsort([p.rho[0] for p in tr.points])
    rank = {int(p): r for r, p in enumerate(order)}
    for p in tr.points:
        kind = kinds[rank[p.label]] if rank[p.label] < len(kinds) else 0
        ax.plot(p.ts, p.rho, "-" if kind > 0 else "--", lw=1 if full else 1.4,
                color="tab:blue" if kind > 0 else "tab:red" if kind < 0 else "grey")
    for grid, lo, hi in regions:
        ax.fill_between(grid, lo, hi, color="gold", alpha=0.5, lw=0, gid="max-region")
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
