"""The chart of a map: the plane of two design parameters cut into regions of constant
certified max_cusps, with the known record designs that lie in the plane.

``regions_figure`` draws a map drawn from its boundaries: its regions as polygons, the traced
curves and their certified vertices.  ``map_figure`` draws a quadtree map: each node coloured by
the count of its certified row (or of the corners of the quadtree cell it lies in, when they
agree, never an interpolation), the boundary points and the failed nodes.
"""
from __future__ import annotations

from fractions import Fraction

import numpy as np
import pandas as pd
import shapely

from ..map.spec import MapSpec
from ..study.design import exact_str
from ..study.spec import FIELDS

__all__ = ["node_values", "map_figure", "regions_figure", "KNOWN_DESIGNS"]

# the designs of docs/design.md section 8 (certified; marked when they lie in the plane)
KNOWN_DESIGNS = (
    ("12 cusps", {"A2x": "24.5", "A3x": "17.4", "A3y": "21.7", "d1": "10.4", "d2": "4",
                  "d3": "8"}, 1),
    ("12 cusps", {"A2x": "19.8", "A3x": "8.2", "A3y": "23", "d1": "17.6", "d2": "10.5",
                  "d3": "9"}, 1),
    ("14 cusps", {"A2x": "24.47", "A3x": "17.26", "A3y": "21.73", "d1": "10.63", "d2": "3.9",
                  "d3": "8.02"}, 1),
    ("14 cusps", {"A2x": "9.414", "A3x": "14.77", "A3y": "15.182", "d1": "10.478",
                  "d2": "10.133", "d3": "18.829"}, -1),
    ("16 cusps", {"A2x": "10", "A3x": "32.57", "A3y": "42.929", "d1": "12.175", "d2": "31.951",
                  "d3": "42.472"}, -1),
    ("18 cusps", {"A2x": "10", "A3x": "31.8687", "A3y": "43.3534", "d1": "11.9577",
                  "d2": "32.4115", "d3": "42.638"}, -1),
    ("paper", {"A2x": "15.91", "A3x": "0", "A3y": "10", "d1": "17.04", "d2": "16.54",
               "d3": "20.84"}, 1),
)


# one colour per count (0, 2, 4, ...): greys and blues up to 8, then green, orange, red and
# purple for the rare high counts, so that neighbouring regions always read apart
PALETTE = ["#f0f0f0", "#d9d9d9", "#c6dbef", "#9ecae1", "#4292c6", "#74c476", "#fd8d3c",
           "#e6550d", "#a50f15", "#6a51a3", "#3f007d", "#000000", "#000000"]


def node_values(spec: MapSpec, rows: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """(values, failed): arrays over the lattice nodes [j, i] (y first).  ``values`` holds the
    certified max_cusps of each ok node, and of each node not evaluated whose smallest
    enclosing evaluated quadtree cell has ok corners that agree (NaN otherwise); ``failed`` is
    True at the nodes whose row is not ok."""
    n = spec.finest + 1
    index = {axis: {spec.value(axis, k): k for k in range(n)} for axis in (spec.x, spec.y)}
    known = np.full((n, n), np.nan)
    seen = np.zeros((n, n), dtype=bool)
    failed = np.zeros((n, n), dtype=bool)
    for r in rows.to_dict("records"):
        i = index[spec.x].get(Fraction(r[spec.x]))
        j = index[spec.y].get(Fraction(r[spec.y]))
        if i is None or j is None:
            continue
        seen[j, i] = True
        if r["status"] == "ok":
            known[j, i] = r["max_cusps"]
        else:
            failed[j, i] = True
    values = known.copy()
    step = 1
    levels = []
    while step <= spec.coarse:
        levels.append(step)
        step *= 2
    for j in range(n):
        for i in range(n):
            if seen[j, i]:
                continue
            for s in levels:
                i0, j0 = (i // s) * s, (j // s) * s
                corners = [(j0, i0), (j0, min(i0 + s, n - 1)), (min(j0 + s, n - 1), i0),
                           (min(j0 + s, n - 1), min(i0 + s, n - 1))]
                if all(seen[c] for c in corners):
                    vals = {known[c] for c in corners}
                    if len(vals) == 1 and not np.isnan(next(iter(vals))):
                        values[j, i] = next(iter(vals))
                    break
    return values, failed


def map_figure(spec: MapSpec, rows: pd.DataFrame, boundaries: pd.DataFrame):
    """The chart (a matplotlib Figure, no pyplot): regions filled by max_cusps with a discrete
    legend, boundary points, failed nodes, known designs of the plane; the fixed parameters in
    the title."""
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    values, failed = node_values(spec, rows)
    xs = np.array([float(spec.value(spec.x, k)) for k in range(spec.finest + 1)])
    ys = np.array([float(spec.value(spec.y, k)) for k in range(spec.finest + 1)])
    counts = sorted({int(v) for v in values[~np.isnan(values)]})
    fig = Figure(figsize=(6.4, 5.2), layout="constrained")
    ax = fig.add_subplot()
    if counts:
        colours = [PALETTE[min(c // 2, len(PALETTE) - 1)] for c in counts]
        edges = [c - 1 for c in counts] + [counts[-1] + 1]
        mesh = ax.pcolormesh(xs, ys, np.ma.masked_invalid(values), shading="nearest",
                             cmap=ListedColormap(colours), norm=BoundaryNorm(edges, len(counts)),
                             rasterized=True)
        mesh.set_gid("regions")
        handles = [Patch(facecolor=col, edgecolor="0.5", label=f"{c} cusps")
                   for c, col in zip(counts, colours)]
    else:
        handles = []
    kinds = boundaries["kind"] if len(boundaries) else pd.Series([], dtype=str)
    for kind, gid, style, label in (
            ("bracket", "boundary-points", dict(marker=".", ms=1.6, color="black"),
             "boundary point (certified bracket)"),
            ("event", "boundary-events", dict(marker="D", ms=2.2, color="crimson", mec="none"),
             "boundary point (certified event)")):
        part = boundaries[kinds == kind] if len(boundaries) else boundaries
        if len(part):
            ax.plot(part["x"], part["y"], linestyle="none", gid=gid, label=label, **style)
            handles.append(ax.lines[-1])
    fj, fi = np.nonzero(failed)
    if len(fi):
        ax.plot(xs[fi], ys[fj], linestyle="none", marker="x", ms=3, color="0.35",
                gid="failed-nodes", label="failed design (degenerate, timeout, invalid)")
        handles.append(ax.lines[-1])
    handles += _leg_designs(ax, spec)
    handles += _known_designs(ax, spec)
    _frame(ax, spec, handles, "")
    return fig


def _known_designs(ax, spec: MapSpec, **style) -> list:
    """The known designs of section 8 that lie in the plane, drawn as stars; their handles."""
    fixed = {f: spec.study.params[f].value for f in FIELDS if f not in (spec.x, spec.y)}
    out = []
    for label, design, sigma in KNOWN_DESIGNS:
        if sigma != spec.sigma or any(Fraction(design[f]) != v for f, v in fixed.items()):
            continue
        x, y = Fraction(design[spec.x]), Fraction(design[spec.y])
        lo_x, hi_x = spec.study.params[spec.x].range
        lo_y, hi_y = spec.study.params[spec.y].range
        if lo_x <= x <= hi_x and lo_y <= y <= hi_y:
            ax.plot([float(x)], [float(y)], marker="*", ms=style.get("ms", 12), color="gold",
                    mec="black", linestyle="none", gid="known-design",
                    label=f"known design ({label})")
            out.append(ax.lines[-1])
    return out


def _leg_designs(ax, spec: MapSpec, grid: int = 401) -> list:
    """The plane's designs where legs of length 0 give cusp configurations (section 9 of
    docs/design.md, where a family's DV points can crowd): vertex designs
    (``cuspcore.family.system.vertex_designs``: the platform's angle at B_i equals the base's
    at A_i modulo pi, the zero set of N_p 2 A2x A3y - sigma N_b sqrt(H)) dotted, edge designs
    (``edge_designs``: |B_i B_j| = |A_i A_j|) dash-dotted, in grey: the terms of
    ``leg_terms`` on a grid (floats: display only); their handles."""
    from matplotlib.lines import Line2D

    from cuspcore.family.system import leg_terms

    (x0, x1), (y0, y1) = ((float(a), float(b)) for a, b in
                          (spec.study.params[spec.x].range, spec.study.params[spec.y].range))
    X, Y = np.meshgrid(np.linspace(x0, x1, grid), np.linspace(y0, y1, grid))
    p = {f: float(spec.study.params[f].value) + 0 * X for f in FIELDS
         if f not in (spec.x, spec.y)}
    p[spec.x], p[spec.y] = X, Y
    heron, cross, vertex, edge = leg_terms(*(p[f] for f in FIELDS))
    root = np.sqrt(np.where(heron > 0, heron, np.nan))
    curves = [(f"vertex-design-{i + 1}", ":", f"vertex design: angle at B{i + 1} = at A{i + 1}",
               n_p * 2 * cross - spec.sigma * n_b * root)
              for i, (n_p, n_b) in enumerate(vertex)]
    curves += [(f"edge-design-{i}{j}", "-.", f"edge design: |B{i}B{j}| = |A{i}A{j}|", f)
               for (i, j), f in edge]
    out = []
    for gid, style, label, f in curves:
        if not (np.nanmin(f) < 0 < np.nanmax(f)):
            continue
        ax.contour(X, Y, f, levels=[0], colors="0.35", linewidths=0.8,
                   linestyles=style).set_gid(gid)
        out.append(Line2D([], [], color="0.35", lw=0.8, linestyle=style, label=label))
    return out


def _frame(ax, spec: MapSpec, handles: list, caption: str):
    """Axes labels, the frame's limits, the title (the fixed parameters) and the legend."""
    fixed = {f: spec.study.params[f].value for f in FIELDS if f not in (spec.x, spec.y)}
    ax.set_xlabel(spec.x)
    ax.set_ylabel(spec.y)
    ax.set_xlim(*(float(v) for v in spec.study.params[spec.x].range))
    ax.set_ylim(*(float(v) for v in spec.study.params[spec.y].range))
    text = ", ".join(f"{f}={exact_str(v)}" for f, v in fixed.items())
    ax.set_title(f"max_cusps over ({spec.x}, {spec.y}); sigma={spec.sigma:+d}\n{text}",
                 fontsize=9)
    if handles:
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1), fontsize=8,
                  frameon=False)
    if caption:
        ax.figure.supxlabel(caption, fontsize=6.5, wrap=True).set_gid("caption")


def _colour(count) -> str:
    return PALETTE[min(int(count) // 2, len(PALETTE) - 1)]


def _junctions(vertices: pd.DataFrame) -> pd.Series:
    """The vertices that are junctions (a swap curve touching a fold curve: results/README.md)."""
    return vertices["certified_by"].str.startswith("junction")


def regions_figure(spec: MapSpec, regions: pd.DataFrame, vertices: pd.DataFrame):
    """The chart of a map drawn from its boundaries (a matplotlib Figure, no pyplot): its
    regions filled by count (discrete legend; hatched where the count is unknown or the region
    disagrees with a seed line), the traced curves through their vertices (swap solid, fold
    dashed), certified vertices as dots, junctions as rings and others as crosses, the known
    designs; an inset zoom on the thinnest region when it is narrower than 2% of the frame.
    The caption says what can be missed: a region that crosses no seed line."""
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch
    from matplotlib.patches import Polygon as PolygonPatch

    from cuspcore.display.plots import zoom_ticks

    fig = Figure(figsize=(7.2, 5.6), layout="constrained")
    ax = fig.add_subplot()
    (x0, x1), (y0, y1) = ((float(a), float(b)) for a, b in
                          (spec.study.params[spec.x].range, spec.study.params[spec.y].range))
    geoms = [shapely.from_wkt(w) for w in regions["polygon"]] if len(regions) else []

    def draw(axes, lw=0.4, ms=1.5):
        for (_, r), g in zip(regions.iterrows(), geoms):
            known = r["max_cusps"] is not None and not pd.isna(r["max_cusps"])
            for part in getattr(g, "geoms", [g]):
                axes.add_patch(PolygonPatch(
                    list(part.exterior.coords), closed=True, gid=f"region-{r['region']}",
                    facecolor=_colour(r["max_cusps"]) if known else "white",
                    # a region that disagrees with a seed line: its count is not claimed
                    # across it (explore map --query gives none), so its colour is pale
                    alpha=1.0 if known and r["agrees"] else 0.35,
                    edgecolor="none", hatch=None if known and r["agrees"] else "////"))
                for hole in part.interiors:
                    axes.add_patch(PolygonPatch(list(hole.coords), closed=True,
                                                facecolor="none", edgecolor="none"))
        for (curve, kind), part in (vertices.groupby(["curve", "kind"]) if len(vertices)
                                    else []):
            part = part.sort_values("seq")
            axes.plot(part["x_float"], part["y_float"], color="black", lw=lw,
                      linestyle="-" if kind == "swap" else "--", gid=f"curve-{curve}")
        if len(vertices):
            good = vertices[vertices["certified"]]
            joins = vertices[_junctions(vertices)]
            bad = vertices[~vertices["certified"] & ~_junctions(vertices)]
            axes.plot(good["x_float"], good["y_float"], linestyle="none", marker=".", ms=ms,
                      color="crimson", mec="none", gid="certified-vertices")
            if len(bad):
                axes.plot(bad["x_float"], bad["y_float"], linestyle="none", marker="x",
                          ms=2 * ms, color="black", gid="uncertified-vertices")
            if len(joins):
                axes.plot(joins["x_float"], joins["y_float"], linestyle="none", marker="o",
                          ms=5, mfc="none", color="black", gid="junctions")

    # thousands of vertices (finest 256) as full-size dots hide the curves and their dashes
    draw(ax, ms=max(0.6, 2.5 * min(1.0, (300 / max(len(vertices), 1)) ** 0.5)))
    counts = sorted({int(c) for c in regions["max_cusps"].dropna()}) if len(regions) else []
    handles = [Patch(facecolor=_colour(c), edgecolor="0.5", label=f"{c} cusps") for c in counts]
    handles += [Line2D([], [], color="black", lw=0.8, label="swap curve"),
                Line2D([], [], color="black", lw=0.8, linestyle="--", label="fold curve"),
                Line2D([], [], color="crimson", marker=".", linestyle="none",
                       label="certified vertex (Krawczyk)")]
    if len(vertices) and (~vertices["certified"] & ~_junctions(vertices)).any():
        handles.append(Line2D([], [], color="black", marker="x", linestyle="none",
                              label="vertex not certified"))
    if len(vertices) and _junctions(vertices).any():
        floats = not vertices[_junctions(vertices)]["certified"].all()
        handles.append(Line2D([], [], color="black", marker="o", mfc="none", linestyle="none",
                              label="junction, swap meets fold"
                              + (" (some floats)" if floats else " (Krawczyk)")))
    if len(regions) and ((regions["max_cusps"].isna()) | (~regions["agrees"])).any():
        handles.append(Patch(facecolor="white", edgecolor="0.5", hatch="////",
                             label="count unknown or disagreeing"))
    handles += _leg_designs(ax, spec)
    handles += _known_designs(ax, spec)
    thin = _thinnest(geoms, (x1 - x0, y1 - y0))
    if thin is not None:
        g = geoms[thin]
        cx, cy = g.representative_point().coords[0]
        unit = shapely.affinity.scale(g, 1 / (x1 - x0), 1 / (y1 - y0), origin=(0, 0))
        # as close as the region needs: a band of 1e-6 (two swap curves next to each other,
        # the paper's plane) is seen only at ~1e5 times
        w = min(max(12 * unit.area / unit.length, 1e-9), 1.0) * (x1 - x0)
        h = w * (y1 - y0) / (x1 - x0)
        # beside the map, under the legend: the zoom must not hide part of the plane
        inset = ax.inset_axes([1.06, 0.0, 0.32, 0.42])
        inset.set_gid("zoom")
        draw(inset, lw=0.6, ms=3)
        _known_designs(inset, spec, ms=8)
        inset.set_xlim(cx - w / 2, cx + w / 2)
        inset.set_ylim(cy - h / 2, cy + h / 2)
        inset.tick_params(labelsize=6.5)
        inset.yaxis.tick_right()       # on the left they ran into the map's frame
        inset.yaxis.set_label_position("right")
        zoom_ticks(inset, (cx, cy), (w / 2, h / 2), (spec.x, spec.y))
        inset.set_title(f"zoom: the {int(regions.iloc[thin]['max_cusps'])} region "
                        f"(x{(x1 - x0) / w:.0f})", fontsize=7.5)
        ax.indicate_inset_zoom(inset, edgecolor="0.3")
    caption = (f"Regions bounded by curves traced from the events of {spec.resolution + 1} + "
               f"{spec.resolution + 1} seed lines 1/{spec.resolution} of each range apart, "
               f"vertices certified every 1/{spec.finest}; a region that crosses no seed line "
               "can be missed. Each region's count is an exact analysis at a point inside it; "
               "a hatched region disagrees with a seed line (a boundary is missing in it): "
               "its count is not claimed across it.")
    _frame(ax, spec, handles, caption)
    return fig


def _thinnest(geoms, size) -> int | None:
    """The thinnest region narrower than 2% of the frame (its mean width 2 area / perimeter,
    in units of the frame), or None."""
    best = None
    for n, g in enumerate(geoms):
        unit = shapely.affinity.scale(g, 1 / size[0], 1 / size[1], origin=(0, 0))
        width = 2 * unit.area / max(unit.length, 1e-300)
        if width < 0.02 and (best is None or width < best[0]):
            best = (width, n)
    return None if best is None else best[1]
