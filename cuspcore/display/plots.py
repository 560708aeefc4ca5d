"""Figures of the paper's objects (matplotlib): the singular curve of a slice with its cusps,
the cusp count along rho1 (Table 3, drawn), and the cusp curve in joint space.

matplotlib's own habit: each ``plot_*`` function draws on the ``Axes`` it is given and returns
it; without one it creates a ``matplotlib.figure.Figure`` (never pyplot, never
``matplotlib.use()``), so that nothing stays alive after the caller drops the figure.  Save with
``ax.figure.savefig("x.png")`` (PNG or SVG by extension).  Floats are for display only: every
count and every cusp drawn comes from the certified functions of ``cuspcore``.

Artists carry a gid so that tests (and users) can read back what was drawn: ``singular-curve``,
``cusps`` (one marker per certified cusp), ``cusp-number``, ``counts`` (a StepPatch: values =
counts, edges = interval bounds), ``dv-points``, ``cusp-curve``, ``slice-cusps``.
"""
from __future__ import annotations

import math
from decimal import ROUND_DOWN, Decimal

import numpy as np

from ..analysis import ladder
from ..analysis.cusp import cusps as certified_cusps
from ..analysis.cusp import parse_rho1
from ..arith.exact import to_str

__all__ = ["plot_slice", "plot_counts", "counts_figure", "plot_curve", "bound_labels",
           "zoom_ticks"]

CURVE_COLOR = "#1f4e99"
CUSP_COLOR = "#c0392b"
MAX_COLOR = "#f6d55c"


def _axes(ax, figsize, projection=None):
    if ax is not None:
        return ax
    from matplotlib.figure import Figure
    fig = Figure(figsize=figsize, layout="constrained")
    return fig.add_subplot(projection=projection)


def _geometry_line(g) -> str:
    s = g.as_strings()
    return (f"A2x={s['A2x']}  A3=({s['A3x']}, {s['A3y']})  d=({s['d1']}, {s['d2']}, {s['d3']})"
            f"  sigma={g.sigma:+d}")


# -- the slice -----------------------------------------------------------------------------------

def _clusters(xy: np.ndarray, radius: float) -> list[list[int]]:
    """Groups of at least two cusps linked by distances below ``radius`` (single linkage)."""
    parent = list(range(len(xy)))

    def root(i):
        while parent[i] != i:
            i = parent[i]
        return i
    for i in range(len(xy)):
        for j in range(i + 1, len(xy)):
            if math.dist(xy[i], xy[j]) < radius:
                parent[root(j)] = root(i)
    groups: dict[int, list[int]] = {}
    for i in range(len(xy)):
        groups.setdefault(root(i), []).append(i)
    return [m for m in groups.values() if len(m) > 1]


CLUSTER = 0.03        # cusps closer than this fraction of the slice picture get a zoom panel
ZOOM_AGAIN = 0.12     # cusps closer than this fraction of a zoom panel get a panel of their own
_INSET_SLOTS = ((0.64, 0.03), (0.03, 0.64), (0.64, 0.64), (0.03, 0.03))
_INSET_SIZE = 0.33


def _free_slot(ax, points: np.ndarray, taken: list) -> tuple[float, float]:
    """The inset slot (axes fraction) covering the fewest drawn points, avoiding taken ones."""
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    fx, fy = (points[:, 0] - x0) / (x1 - x0), (points[:, 1] - y0) / (y1 - y0)

    def cost(slot):
        sx, sy = slot
        inside = np.sum((fx > sx) & (fx < sx + _INSET_SIZE) & (fy > sy) & (fy < sy + _INSET_SIZE))
        return inside + 1e9 * (slot in taken)
    return min(_INSET_SLOTS, key=cost)


def _draw_slice(ax, curve, xy, gid, marker_size):
    for i, line in enumerate(curve.joint):
        ax.plot(line[:, 0], line[:, 1], color=CURVE_COLOR, lw=1.1, gid="singular-curve",
                label="singular curve (traced in floats)" if i == 0 else None, zorder=2)
    ax.plot(xy[:, 0], xy[:, 1], linestyle="none", marker="o", ms=marker_size, mfc="none",
            mec=CUSP_COLOR, mew=1.6, gid=gid, label=f"cusp points (certified, {len(xy)})",
            zorder=3)


def _name(members: list[int]) -> str:
    ks = [k + 1 for k in members]
    return f"{ks[0]}-{ks[-1]}" if ks == list(range(ks[0], ks[-1] + 1)) else ",".join(map(str, ks))


def _zoom_plan(xy: np.ndarray, span: float, limit: int = 6) -> list[tuple[list[int], float, int]]:
    """The zoom panels, breadth first: (cusps shown, half-width of the window, index of the
    panel it zooms into or -1 for the slice itself).  A group of cusps closer than CLUSTER of
    the slice (or ZOOM_AGAIN of a panel) gets a panel of its own."""
    plan, queue = [], [(m, -1) for m in _clusters(xy, CLUSTER * span)]
    while queue and len(plan) < limit:
        members, parent = queue.pop(0)
        sub = xy[members]
        w = max(0.75 * max(math.dist(p, q) for p in sub for q in sub), 1e-9)
        plan.append((members, w, parent))
        # a group that does not split any further (cusps that coincide in floats, at a rho1
        # inside a DV point's isolating interval) gets one panel, not one per nesting level
        queue += [([members[i] for i in m], len(plan) - 1)
                  for m in _clusters(sub, ZOOM_AGAIN * 2 * w) if len(m) < len(members)]
    return plan


_DIRECTIONS = [(math.cos(a), math.sin(a)) for a in np.radians([45, 135, -45, -135, 0, 180, 90, -90])]


def _number(ax, xy, members, groups, curve_xy):
    """Numbers the cusps ``members`` on ``ax``; each of ``groups`` (label, cusps) gets one label
    naming its zoom panel instead.  Each label goes, of 8 positions around its point, where it
    covers the fewest labels already placed, markers and curve points, inside the axes."""
    ax.apply_aspect()
    T = ax.transData
    px = ax.figure.dpi / 72.0                           # pixels per point
    grouped = {k for _, m in groups for k in m}
    items = [(str(k + 1), xy[k]) for k in members if k not in grouped]
    items += [(f"{_name(m)} ({label})", xy[m].mean(axis=0)) for label, m in groups]
    markers = T.transform(xy[members])
    frame = ax.bbox.extents
    line = T.transform(curve_xy)
    inside = ((line[:, 0] > frame[0]) & (line[:, 0] < frame[2]) & (line[:, 1] > frame[1])
              & (line[:, 1] < frame[3]))
    line = line[inside]
    placed = []
    for text, p in items:
        P = T.transform(p)
        w, h, d = (5.8 * len(text) + 2) * px, 10 * px, 9 * px
        best = None
        for k, (cx, cy) in enumerate(_DIRECTIONS):
            x, y = P[0] + d * cx, P[1] + d * cy
            x0 = x if cx > 0.3 else x - w if cx < -0.3 else x - w / 2
            y0 = y if cy > 0.3 else y - h if cy < -0.3 else y - h / 2
            x1, y1 = x0 + w, y0 + h
            r = 5 * px                                   # a marker's radius
            cost = 0.01 * k
            cost += 1000 * sum(x0 < b[2] and b[0] < x1 and y0 < b[3] and b[1] < y1 for b in placed)
            cost += 100 * np.sum((markers[:, 0] > x0 - r) & (markers[:, 0] < x1 + r)
                                 & (markers[:, 1] > y0 - r) & (markers[:, 1] < y1 + r))
            cost += np.sum((line[:, 0] > x0) & (line[:, 0] < x1) & (line[:, 1] > y0)
                           & (line[:, 1] < y1)) / max(1.0, len(line) / 2000)
            cost += 1000 * (x0 < frame[0] or x1 > frame[2] or y0 < frame[1] or y1 > frame[3])
            if best is None or cost < best[0]:
                best = (cost, (cx, cy), (x0, y0, x1, y1))
        _, (cx, cy), box = best
        placed.append(box)
        ax.annotate(text, p, xytext=(9 * cx, 9 * cy), textcoords="offset points",
                    ha="left" if cx > 0.3 else "right" if cx < -0.3 else "center",
                    va="bottom" if cy > 0.3 else "top" if cy < -0.3 else "center", fontsize=9,
                    color=CUSP_COLOR, fontweight="bold", gid="cusp-number", zorder=4)


def zoom_ticks(panel, centre, half, names=("rho2", "rho3")):
    """Readable ticks on a zoom window around ``centre`` of half-widths ``half`` (one for both
    axes, or (x, y)): plain values while they need few digits, else round offsets from a short
    value near the window's centre, named by the axis label (``names``)."""
    from matplotlib.ticker import FixedLocator, FuncFormatter, MaxNLocator
    halves = (half, half) if np.isscalar(half) else half
    for axis, c, w, name in zip((panel.xaxis, panel.yaxis), centre, halves, names):
        if w >= 1e-3 * max(1.0, abs(c)):
            axis.set_major_locator(MaxNLocator(3))
            axis.set_major_formatter(FuncFormatter(lambda t, _: f"{t:.4g}"))
            continue
        places = int(np.ceil(-np.log10(w))) + 1
        c0 = round(float(c), places)
        offsets = [o for o in MaxNLocator(3).tick_values(c - w - c0, c + w - c0)
                   if abs(c0 + o - c) <= w]
        axis.set_major_locator(FixedLocator([c0 + o for o in offsets]))
        axis.set_major_formatter(FuncFormatter(
            lambda t, _, c0=c0, w=w: "0" if abs(t - c0) < 1e-6 * w else f"{t - c0:+.2g}"))
        axis.set_label_text(f"{name} - {c0:.{places}f}", fontsize=6.5)


def plot_slice(g, rho1, ax=None, points=None, *, grid: int = 360, numbers: bool = True,
               title: bool = True, zoom: bool = True, zoom_axes=None):
    """The singular curve of the slice rho1 in the (rho2, rho3) plane with its cusps.

    ``points``: the slice's cusps (default: ``cuspcore.cusps(g, rho1)``, certified); each one is
    marked (gid ``cusps``) and numbered in the order of ``cuspcore cusps``.  The curve (gid
    ``singular-curve``) is traced in floats from the exact model (``cuspcore.display.curves``) and
    refined to pass through every cusp: it is a picture; the markers are the certified cusps.

    Cusps too close to be told apart are shown again in zoom panels (``zoom``; markers with gid
    ``cusps-zoom``), nested while needed: on ``zoom_axes`` if given, else on a strip below the
    slice when this function creates the Figure, else as insets of ``ax``.  Returns the Axes."""
    v = parse_rho1(rho1)
    if points is None:
        points = certified_cusps(g, v)

    from .curves import singular_curve
    curve = singular_curve(g, v, points, grid=grid)
    xy = np.array([[p.rho2, p.rho3] for p in points]).reshape(-1, 2)
    allpts = np.concatenate([*curve.joint, xy]) if curve.joint else xy
    lo, hi = (allpts.min(axis=0), allpts.max(axis=0)) if len(allpts) else (np.zeros(2), np.ones(2))
    span = float(max(hi - lo)) or 1.0
    pad = 0.05 * span
    plan = _zoom_plan(xy, span) if zoom else []
    if ax is None:
        from matplotlib.figure import Figure
        fig = Figure(figsize=(6.8, 9.8 if plan else 7.4), layout="constrained")
        if plan and zoom_axes is None:
            gs = fig.add_gridspec(2, max(len(plan), 3), height_ratios=[3.0, 1.0])
            ax = fig.add_subplot(gs[0, :])
            zoom_axes = [fig.add_subplot(gs[1, i]) for i in range(len(plan))]
        else:
            ax = fig.add_subplot()
    _draw_slice(ax, curve, xy, "cusps", 9)
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("rho2")
    ax.set_ylabel("rho3")
    ax.grid(True, lw=0.4, color="0.88", zorder=0)
    labels = "ABCDEFGHIJKL"
    panels, taken = [], []
    for i, (members, w, parent) in enumerate(plan):
        if zoom_axes is not None and i >= len(zoom_axes):
            plan = plan[:i]
            break
        if zoom_axes is not None:
            panel = zoom_axes[i]
        else:
            slot = _free_slot(ax, allpts, taken)
            taken.append(slot)
            panel = ax.inset_axes([*slot, _INSET_SIZE, _INSET_SIZE])
        c = xy[members].mean(axis=0)
        _draw_slice(panel, curve, xy[members], "cusps-zoom", 7)
        panel.set_xlim(c[0] - w, c[0] + w)
        panel.set_ylim(c[1] - w, c[1] + w)
        panel.set_aspect("equal", adjustable="box")
        panel.tick_params(labelsize=6.5, length=2, pad=1)
        zoom_ticks(panel, c, w)
        panel.set_title(f"{labels[i]}: cusps {_name(members)}", fontsize=8, pad=3)
        panel.grid(True, lw=0.4, color="0.9", zorder=0)
        (ax if parent < 0 else panels[parent]).indicate_inset(
            [c[0] - w, c[1] - w, 2 * w, 2 * w], edgecolor="0.3", lw=0.8)
        panels.append(panel)
    if numbers:
        def children(j):
            return [(labels[i], m) for i, (m, _, parent) in enumerate(plan) if parent == j]
        curve_xy = np.concatenate(curve.joint) if curve.joint else np.empty((0, 2))
        _number(ax, xy, list(range(len(xy))), children(-1), curve_xy)
        for i, (members, _, _) in enumerate(plan):
            _number(panels[i], xy, members, children(i), curve_xy)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.08), ncol=2, fontsize=8,
              frameon=False)
    if title:
        ax.set_title(f"slice rho1 = {to_str(v)}: {len(points)} cusps\n{_geometry_line(g)}",
                     fontsize=9)
    return ax


# -- the count ladder ----------------------------------------------------------------------------

def _ladder(analysis):
    """(bounds, counts, geometry): bounds[i], bounds[i+1] enclose count i; the last bound is
    None (+infinity).  Accepts an ``Analysis`` or a study row's list of {lo, hi, cusps}."""
    ivs = getattr(analysis, "intervals", analysis)
    geometry = getattr(analysis, "geometry", None)
    bounds, counts = [0.0], []
    for iv in ivs:
        _, hi, n = ladder.ends(iv)
        bounds.append(None if math.isinf(hi) else hi)
        counts.append(n)
    return bounds, counts, geometry


def _truncate(v: float, d: int) -> str:
    return str(Decimal(repr(float(v))).quantize(Decimal(1).scaleb(-d), rounding=ROUND_DOWN))


def bound_labels(values) -> list[str]:
    """Each DV value truncated (as in the paper's Table 3) to as many decimals (3 to 12) as
    needed to tell it from its neighbours."""
    labels = []
    for i, v in enumerate(values):
        for d in range(3, 13):
            mine = _truncate(v, d)
            if all(_truncate(values[j], d) != mine for j in (i - 1, i + 1) if 0 <= j < len(values)):
                break
        labels.append(mine)
    return labels


def plot_counts(analysis, ax=None, *, scale: str = "rho1", rho1_max: float | None = None,
                title: bool = True):
    """The cusp count as a step function of rho1 (gid ``counts``: a StepPatch whose values are
    the counts and whose edges are 0, the DV points and the plot's right end) with the DV points
    (gid ``dv-points``).

    ``scale="rho1"``: true scale up to ``rho1_max`` (default 1.1 x the last DV point); intervals
    narrower than 0.4% of the range are flagged by a marker at their count.
    ``scale="equal"``: every interval at the same width, the DV points labelled with their values
    (decimals enough to tell neighbours apart), the count written in each interval and the width
    of the narrow ones: readable where intervals are 1e-8 wide.  ``analysis``: a
    ``cuspcore.Analysis`` or a study row's ``intervals``.  Returns the Axes."""
    if scale not in ("rho1", "equal"):
        raise ValueError(f"scale: expected 'rho1' or 'equal', got {scale!r}")
    bounds, counts, geometry = _ladder(analysis)
    dv = [b for b in bounds[1:] if b is not None]
    ax = _axes(ax, (10, 3.4))
    top = max(counts)
    if scale == "rho1":
        right = rho1_max or (1.1 * dv[-1] if dv else 1.0)
        edges = [0.0, *dv, max(right, dv[-1] if dv else right)]
        for a, b, c in zip(edges[:-1], edges[1:], counts):
            if c == top:
                ax.axvspan(a, b, color=MAX_COLOR, alpha=0.45, lw=0, zorder=0)
        ax.stairs(counts, edges, baseline=None, color=CURVE_COLOR, lw=1.6, gid="counts")
        ax.plot(dv, [0] * len(dv), linestyle="none", marker="|", ms=10, color="0.35",
                gid="dv-points", clip_on=False, label="DV points")
        for p in dv:
            ax.axvline(p, color="0.85", lw=0.6, zorder=0)
        # a narrow interval with more cusps than both neighbours is a spike one cannot see
        peaks = [((a + b) / 2, c) for i, (a, b, c) in enumerate(zip(edges[:-1], edges[1:], counts))
                 if b - a < 0.004 * edges[-1] and all(c > counts[j] for j in (i - 1, i + 1)
                                                        if 0 <= j < len(counts))]
        if peaks:
            ax.plot(*zip(*peaks), linestyle="none", marker="v", ms=5, color=CUSP_COLOR,
                    label="narrow interval with more cusps than its neighbours", gid="narrow")
        ax.set_xlim(0, edges[-1])
        ax.set_xlabel("rho1")
        # one row above the highest count: the legend never hides a step or a marker
        ax.legend(loc="upper left", fontsize=8, ncol=2, frameon=False, borderaxespad=0.2)
    else:
        n = len(counts)
        edges = np.arange(n + 1, dtype=float)
        for i, c in enumerate(counts):
            if c == top:
                ax.axvspan(i, i + 1, color=MAX_COLOR, alpha=0.45, lw=0, zorder=0)
        ax.stairs(counts, edges, baseline=None, color=CURVE_COLOR, lw=1.6, gid="counts")
        ax.plot(edges[1:len(dv) + 1], [0] * len(dv), linestyle="none", marker="|", ms=10,
                color="0.35", gid="dv-points", clip_on=False)
        for i, c in enumerate(counts):
            ax.text(i + 0.5, c + 0.25, str(c), ha="center", va="bottom", fontsize=8,
                    gid="count-label")
        for i, (a, b) in enumerate(zip(bounds[:-1], bounds[1:])):
            if b is not None and b - a < 1e-3:
                ax.text(i + 0.5, 0.35, f"width {b - a:.0e}", rotation=90, ha="center",
                        va="bottom", fontsize=6.5, color="0.3")
        ax.set_xticks(edges, ["0", *bound_labels(dv), ""][:n + 1], rotation=90, fontsize=7)
        if bounds[-1] is None:     # an unrotated infinity (rotated it reads as an 8)
            ax.annotate("\u221e", (n, 0), xycoords=("data", "axes fraction"), xytext=(0, -5),
                        textcoords="offset points", ha="center", va="top", fontsize=11,
                        gid="infinity")
        ax.set_xlim(0, n)
        ax.set_xlabel("rho1: every interval at the same width; ticks: the DV points, truncated "
                      "to the decimals that tell neighbours apart")
    ax.set_ylim(0, top + (2.6 if scale == "rho1" else 1.6))
    ax.set_yticks(range(0, top + 1, 2))
    ax.set_ylabel("number of cusps")
    ax.grid(True, axis="y", lw=0.4, color="0.88", zorder=0)
    if title and geometry is not None:
        ax.set_title(f"{_geometry_line(geometry)}: at most {top} cusps", fontsize=9)
    return ax


def counts_figure(analysis, *, rho1_max: float | None = None):
    """The 2-panel Figure: ``plot_counts`` at true scale above, at equal widths below."""
    from matplotlib.figure import Figure
    fig = Figure(figsize=(11, 7.2), layout="constrained")
    top, bottom = fig.subplots(2, 1, height_ratios=[1, 1.25])
    plot_counts(analysis, top, scale="rho1", rho1_max=rho1_max)
    plot_counts(analysis, bottom, scale="equal", title=False)
    return fig


# -- the cusp curve in joint space ------------------------------------------------------------

def plot_curve(g_or_analysis, ax=None, *, rho1_max: float | None = None, workers: int = 1,
               timeout: float | None = None, h_max: float = 0.02):
    """The cusp curve in joint space (rho1, rho2, rho3), 3-D (gid ``cusp-curve``).

    Traced numerically: a float continuation along C in pose space (``cuspcore.display.curves``),
    seeded by the certified cusps of one slice inside each DV interval (``cuspcore.cusps`` at
    the interval samples, marked: gid ``slice-cusps``) and refined near the DV points, which
    are marked where they lie on the curve (midpoints of their certified isolating boxes: gid
    ``dv-points``).  The title says whether the traced curve crosses every sample slice in
    exactly its certified number of cusps.  ``ax`` must be a 3-D Axes.  Returns the Axes."""
    from ..analysis.counting import samples
    from .curves import joint_coordinates, trace_cusp_curve
    from ..analysis.discriminant import dv_solutions
    g = getattr(g_or_analysis, "geometry", g_or_analysis)
    dv = dv_solutions(g, workers=workers, timeout=timeout)
    if hasattr(g_or_analysis, "intervals"):
        vs = [iv.sample for iv in g_or_analysis.intervals]
    else:
        vs = samples(dv.points)
    slices = [certified_cusps(g, v, timeout=timeout) for v in vs]
    dv_values = [p.value for p in dv.points]
    right = rho1_max or 1.1 * (dv_values[-1] if dv_values else float(max(vs)))
    poses = [[float((lo + hi) / 2) for lo, hi in (box.interval(i) for i in range(4))]
             for boxes in dv.boxes for box in boxes]
    curve = trace_cusp_curve(g, [p for pts in slices for p in pts], right, poses, h_max=h_max)
    ax = _axes(ax, (8.5, 7.5), projection="3d")
    for i, line in enumerate(curve.joint):
        ax.plot(line[:, 0], line[:, 1], line[:, 2], color=CURVE_COLOR, lw=1.2,
                gid="cusp-curve", label="cusp curve (traced in floats)" if i == 0 else None)
    floor = 0.0
    for i, line in enumerate(curve.joint):    # its shadow on the floor helps to read depth
        ax.plot(line[:, 0], line[:, 1], np.full(len(line), floor), color="0.7", lw=0.6,
                gid="cusp-curve-shadow", label="its projection on rho3 = 0" if i == 0 else None)
    seeds = np.array([[float(v), p.rho2, p.rho3] for v, pts in zip(vs, slices) for p in pts
                      if float(v) <= right]).reshape(-1, 3)
    ax.plot(seeds[:, 0], seeds[:, 1], seeds[:, 2], linestyle="none", marker="o", ms=3.5,
            color="0.15", gid="slice-cusps",
            label=f"certified cusps of {len(vs)} sample slices (one per interval)")
    mids = joint_coordinates(g, np.array(poses).reshape(-1, 4))
    ax.plot(mids[:, 0], mids[:, 1], mids[:, 2], linestyle="none", marker="D", ms=5.5,
            color=CUSP_COLOR, gid="dv-points", label=f"DV points ({len(dv_values)}, certified)")
    agree = all(len(curve.crossings(float(v))) == len(pts) for v, pts in zip(vs, slices)
                if float(v) < right)
    ax.set_xlim(0, right)
    ax.set_xlabel("rho1")
    ax.set_ylabel("rho2")
    ax.set_zlabel("rho3")
    ax.legend(loc="upper left", fontsize=8)
    check = ("it crosses every sample slice in exactly its certified number of cusps" if agree
             else "WARNING: it misses cusps of some sample slice (float tracing failed)")
    ax.set_title(f"cusp curve in joint space, traced numerically from certified slices\n"
                 f"{_geometry_line(g)}\n{check}", fontsize=9)
    return ax
