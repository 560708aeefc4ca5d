"""Approach paths: from a leg-length point of a slice to the first vertex of a loop around a
cusp, planned in floats around the singular curve (steering only; what is claimed is the
motion ``follow_path`` certifies along them, docs/design.md section 10).

The (rho2, rho3) plane is cut by the singular curve into regions of constant real-mode count;
a path inside one region meets no singularity, whatever the mode, so every mode at its start
reaches its end.  The regions are read on a grid (the float count of the direct-kinematics
sextic, ``SliceRegions``); a thin cusp region is invisible there, so the path reaches the
loop's first vertex along the region's spine (the middle of the sector between the cusp's two
branches, traced by ``branches``), from as far out as the branches were traced.  Where no path
avoids the curve, the one with the fewest crossings is taken (those modes that fold on it are
refused by the certification, with the reason)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from ..kinematics import FloatDK
from .branches import CuspBranches
from .loops import _decimal

__all__ = ["SliceRegions", "slice_regions", "approach_path"]

CROSSING = 1e6        # the cost of crossing the singular curve (more than any walk on the grid)
SPINE = 12            # points of the spine from the loop's first vertex to the region's mouth


@dataclass(frozen=True)
class SliceRegions:
    """The float count of real assembly modes on a grid of the (rho2, rho3) plane: ``counts``
    [i, j] at (xs[j], ys[i]); ``clearance``: the distance in cells to the nearest cell of
    another count."""
    xs: np.ndarray
    ys: np.ndarray
    counts: np.ndarray
    clearance: np.ndarray

    @property
    def extent(self) -> float:
        """The grid's diagonal."""
        return float(np.hypot(self.xs[-1] - self.xs[0], self.ys[-1] - self.ys[0]))

    def cell(self, p) -> tuple[int, int]:
        j = int(np.clip(np.rint((p[0] - self.xs[0]) / (self.xs[1] - self.xs[0])), 0,
                        len(self.xs) - 1))
        i = int(np.clip(np.rint((p[1] - self.ys[0]) / (self.ys[1] - self.ys[0])), 0,
                        len(self.ys) - 1))
        return i, j


def slice_regions(dk: FloatDK, points, *, n: int = 200) -> SliceRegions:
    """The regions on an n x n grid over the bounding box of ``points`` ((rho2, rho3) pairs),
    enlarged by a fifth, in rho2, rho3 > 0."""
    pts = np.asarray(points, dtype=float)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = 0.2 * np.maximum(hi - lo, 1e-3 * (1 + np.abs(hi)))
    lo, hi = np.maximum(lo - pad, 1e-6), hi + pad
    xs, ys = np.linspace(lo[0], hi[0], n), np.linspace(lo[1], hi[1], n)
    X, Y = np.meshgrid(xs, ys)
    counts = dk.count(X.ravel(), Y.ravel()).reshape(X.shape)
    clearance = np.zeros(counts.shape)
    for c in np.unique(counts):
        mask = counts == c
        clearance[mask] = ndimage.distance_transform_edt(mask)[mask]
    return SliceRegions(xs, ys, counts, clearance)


def _grid_path(regions: SliceRegions, a, b) -> list[tuple[int, int]]:
    """Cells from a's to b's: the cheapest 8-connected walk, each step costing its length
    times 1 + 2 / clearance, and CROSSING for each change of count."""
    ny, nx = regions.counts.shape
    idx = np.arange(ny * nx).reshape(ny, nx)
    rows, cols, w = [], [], []
    for di, dj in ((0, 1), (1, 0), (1, 1), (1, -1)):
        i0, i1 = max(0, -di), ny - max(0, di)
        j0, j1 = max(0, -dj), nx - max(0, dj)
        src = idx[i0:i1, j0:j1]
        dst = idx[i0 + di:i1 + di, j0 + dj:j1 + dj]
        ca = regions.counts[i0:i1, j0:j1]
        cb = regions.counts[i0 + di:i1 + di, j0 + dj:j1 + dj]
        clear = np.minimum(regions.clearance[i0:i1, j0:j1],
                           regions.clearance[i0 + di:i1 + di, j0 + dj:j1 + dj])
        cost = math.hypot(di, dj) * (1 + 2 / np.maximum(clear, 0.5)) + CROSSING * (ca != cb)
        for s, d in ((src, dst), (dst, src)):
            rows.append(s.ravel())
            cols.append(d.ravel())
            w.append(cost.ravel())
    graph = coo_matrix((np.concatenate(w), (np.concatenate(rows), np.concatenate(cols))),
                       shape=(ny * nx, ny * nx)).tocsr()
    start, end = idx[regions.cell(a)], idx[regions.cell(b)]
    _, pred = dijkstra(graph, indices=start, return_predecessors=True)
    cells, k = [], end
    while k != start and k >= 0:
        cells.append(divmod(int(k), nx))
        k = pred[k]
    cells.append(divmod(int(start), nx))
    return cells[::-1]


def _simplify(regions: SliceRegions, pts: np.ndarray) -> list[np.ndarray]:
    """The polyline through ``pts`` with few vertices whose segments cross no more changes of
    count (on the grid) than the walk they replace, and keep a cell and a half from the other
    regions."""
    def changes(p, q):
        """Changes of count along the segment, or more than any walk when the segment
        grazes another region (a corner cut too close)."""
        m = max(2, int(4 * np.abs((q - p) / [regions.xs[1] - regions.xs[0],
                                             regions.ys[1] - regions.ys[0]]).max()))
        cells = [regions.cell(p + t * (q - p)) for t in np.linspace(0, 1, m)]
        if min(regions.clearance[c] for c in cells[4:-4] or cells[1:-1] or cells) < 1.5:
            return len(pts)
        c = [regions.counts[c] for c in cells]
        return sum(1 for u, v in zip(c, c[1:]) if u != v)
    counts = [regions.counts[regions.cell(p)] for p in pts]
    walk = np.cumsum([0] + [int(u != v) for u, v in zip(counts, counts[1:])])
    out, i = [pts[0]], 0
    while i < len(pts) - 1:
        j = len(pts) - 1
        while j > i + 1 and changes(pts[i], pts[j]) > walk[j] - walk[i]:
            j = (i + j) // 2 if j - i > 8 else j - 1
        out.append(pts[j])
        i = j
    return out


def approach_path(start, loop, branches: CuspBranches, regions: SliceRegions):
    """A polyline of rational vertices from ``start`` (exact (rho2, rho3)) to the first vertex
    of ``loop`` (a ``loops.Loop`` around the cusp whose ``branches`` are given): along the
    grid's cheapest walk to the mouth of the cusp region (where its branches are three cells
    apart, or as far as they were traced), then inward along the region's spine (the middle
    of the two branches at each distance from the cusp).  Floats only: a choice, not a
    claim."""
    cell = float(max(regions.xs[1] - regions.xs[0], regions.ys[1] - regions.ys[0]))
    reach = max(branches.reach, loop.radius)
    spine, s = [], loop.radius
    while s < reach:
        s = min(1.3 * s, reach)
        pair = branches.points(s)
        if pair is None:
            break
        spine.append((pair[0] + pair[1]) / 2)
        if float(np.hypot(*(pair[0] - pair[1]))) > 3 * cell:
            break
    if not spine:
        c = np.array(branches.centre)
        spine = [c + loop.radius * np.array([math.cos(loop.bisector), math.sin(loop.bisector)])]
    spine = spine[::-1]
    mouth = spine[0]
    p0 = np.array([float(start[0]), float(start[1])])
    cells = _grid_path(regions, p0, mouth)
    walk = [p0] + [np.array([regions.xs[j], regions.ys[i]]) for i, j in cells[1:-1]] + [mouth]
    pts = _simplify(regions, np.array(walk)) + spine[1:]
    places = max(6, int(math.ceil(-math.log10(max(loop.radius * loop.width, 1e-300)))) + 3)
    path = [tuple(start)]
    for p in pts[1:]:
        q = (_decimal(float(p[0]), places), _decimal(float(p[1]), places))
        if q != path[-1] and q[0] > 0 and q[1] > 0:
            path.append(q)
    if loop.path[0] != path[-1]:
        path.append(loop.path[0])
    return tuple(path)
