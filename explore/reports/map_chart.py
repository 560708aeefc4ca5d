"""The chart of a map: the plane of two design parameters cut into regions of constant
certified max_cusps, the boundary points between them, the failed nodes, and the known record
designs that lie in the plane.  Display only: every colour is the count of a certified row (or
of the corners of the quadtree cell it lies in, when they agree), never an interpolation.
"""
from __future__ import annotations

from fractions import Fraction

import numpy as np
import pandas as pd

from ..map.spec import MapSpec
from ..study.design import exact_str
from ..study.spec import FIELDS

__all__ = ["node_values", "map_figure", "KNOWN_DESIGNS"]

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
    fixed = {f: spec.study.params[f].value for f in FIELDS if f not in (spec.x, spec.y)}
    for label, design, sigma in KNOWN_DESIGNS:
        if sigma != spec.sigma or any(Fraction(design[f]) != v for f, v in fixed.items()):
            continue
        x, y = Fraction(design[spec.x]), Fraction(design[spec.y])
        lo_x, hi_x = spec.study.params[spec.x].range
        lo_y, hi_y = spec.study.params[spec.y].range
        if lo_x <= x <= hi_x and lo_y <= y <= hi_y:
            ax.plot([float(x)], [float(y)], marker="*", ms=12, color="gold", mec="black",
                    linestyle="none", gid="known-design", label=f"known design ({label})")
            handles.append(ax.lines[-1])
    ax.set_xlabel(spec.x)
    ax.set_ylabel(spec.y)
    ax.set_xlim(xs[0], xs[-1])
    ax.set_ylim(ys[0], ys[-1])
    text = ", ".join(f"{f}={exact_str(v)}" for f, v in fixed.items())
    ax.set_title(f"max_cusps over ({spec.x}, {spec.y}); sigma={spec.sigma:+d}\n{text}",
                 fontsize=9)
    if handles:
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1), fontsize=8,
                  frameon=False)
    return fig

