"""Run a map: the certified max_cusps on a lattice of exact designs over a plane of two design
parameters, refined where neighbours differ, with the boundary points between them.

The starting grid has ``resolution`` x ``resolution`` cells.  A cell whose ok corners differ in
max_cusps is cut into four (a quadtree), level after level, down to cells of 1/``finest`` of
each range; a cell whose corners agree is not (so a region smaller than a starting cell that
touches none of its corners can be missed: the map says where it looked).  Every node is a
normal certified row of the map's dataset (one per node, with its status; ``sample_index`` is
the node's place in the lattice, so a resumed map writes the same rows as an uninterrupted
one), evaluated through the engine of studies (backends, sandbox, store).  Failed nodes
(invalid, error such as a degenerate design, timeout) are rows with their status and never
make a boundary.

A boundary point is a pair of adjacent nodes at the finest step, both ok, whose max_cusps
differ: the plane's boundary crosses the segment between them (``kind`` "bracket", certified
by the exact analyses of its two ends).  With ``[map] events = true`` the family of designs
along each such edge replaces its bracket by the certified events that make the change
(``kind`` "event", ``explore.map.events``).  They are written to ``results/NAME/boundaries/``.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from pathlib import Path

from ..dataset.meta import check_identity, study_meta
from ..dataset.rows import format_statuses, status_counts
from ..dataset.store import scan
from ..engine.evaluate import evaluate
from ..engine.loop import (Progress, echo_stderr, open_results,
                           with_overrides)
from ..study.design import Candidate, exact_str, geometry_id
from ..family.run import evaluate_family, run_segments, unordered_segments
from ..family.store import repair_families
from ..study.spec import FIELDS
from .boundaries import boundary_points, repair_boundaries, write_boundaries
from .curves import certify_work, trace_work
from .drawn import DrawnReport, draw_map
from .evaluate import evaluate_candidates
from .regions import repair_drawn
from .events import edge_tasks, event_points
from .spec import MapSpec, load_map, map_identity

__all__ = ["run_map", "MapReport", "Lattice"]


@dataclass
class MapReport:
    """What a map run did (``computed`` now; the rest over the whole map)."""
    study: str
    path: Path
    nodes: int = 0
    computed: int = 0
    levels: int = 0
    by_status: dict = field(default_factory=dict)
    boundaries: int = 0
    events: int = 0             # boundary points that are certified events ([map] events)
    edge_segments: int = 0              # ([map] tubes) the edge families' segments, and
    edges_ordered: int | None = None    # those with their DV points' order certified
    full_grid: int = 0          # nodes of the uniform grid at the finest resolution
    wall_s: float = 0.0
    drawn: DrawnReport | None = None     # a map drawn from its boundaries

    def line(self) -> str:
        st = format_statuses(self.by_status)
        if self.drawn is not None:
            return (f"{self.study}: drawn from its boundaries: {self.drawn.line()}; "
                    f"{self.nodes} designs analysed ({st}), {self.computed} now; "
                    f"{self.wall_s:.1f} s -> {self.path}")
        saved = f"{self.full_grid / max(self.nodes, 1):.1f}x fewer than the uniform grid"
        return (f"{self.study}: {self.nodes} designs ({st}) on {self.levels} levels, "
                f"{self.computed} computed now; {saved}; {self.boundaries} boundary points "
                f"({self.events} certified events"
                + ("" if self.edges_ordered is None else
                   f"; order certified on {self.edges_ordered} of the {self.edge_segments} "
                   "segments of their families")
                + "); "
                f"{self.wall_s:.1f} s -> {self.path}")


class Lattice:
    """The map's nodes (i, j), 0 <= i, j <= finest: their candidates, and the rows stored."""

    def __init__(self, spec: MapSpec):
        self.spec = spec
        self.rows: dict[tuple[int, int], dict] = {}

    def candidate(self, i: int, j: int) -> Candidate:
        values = self.spec.design(i, j)
        strings = {f: exact_str(values[f]) for f in FIELDS}
        index = j * (self.spec.finest + 1) + i          # the node's place: runs agree
        return Candidate(index, geometry_id(values, self.spec.sigma), strings, self.spec.sigma)

    def max_cusps(self, node) -> int | None:
        """The certified max_cusps of an ok node, else None (failed or not evaluated)."""
        row = self.rows.get(node)
        return row["max_cusps"] if row is not None and row["status"] == "ok" else None

    def splits(self, i: int, j: int, step: int) -> bool:
        """True when the ok corners of the cell (i, j, step) differ in max_cusps."""
        corners = {self.max_cusps(n) for n in ((i, j), (i + step, j), (i, j + step),
                                                (i + step, j + step))}
        corners.discard(None)
        return len(corners) > 1


def _grid(finest: int, step: int) -> list[tuple[int, int]]:
    return [(i, j) for j in range(0, finest + 1, step) for i in range(0, finest + 1, step)]


def _children(cells: list[tuple[int, int]], step: int) -> tuple[list, list]:
    """The nodes a level adds inside the cells it cuts, and the cells of the next level."""
    half = step // 2
    nodes, nxt = set(), []
    for i, j in cells:
        nodes.update((i + a, j + b) for a in (0, half, step) for b in (0, half, step))
        nxt += [(i + a, j + b) for a in (0, half) for b in (0, half)]
    return sorted(nodes, key=lambda n: (n[1], n[0])), nxt


def run_map(spec, *, results: str | Path = "results", workers: int | None = None,
            backend: str | None = None, scheduler: str | None = None, progress: bool = True,
            echo=echo_stderr, dask_options: dict | None = None, _evaluate=evaluate,
            _edge_work=evaluate_family, _trace_work=trace_work,
            _certify_work=certify_work) -> MapReport:
    """Run (or resume) the map of ``spec`` (a study file with a ``[map]`` table, its
    ``StudySpec`` or a ``MapSpec``): drawn from its boundaries (``explore.map.drawn``) or, with
    ``method = "quadtree"``, refined on its lattice.  Rows go to ``results/<name>/``, the
    boundaries to ``results/<name>/boundaries/`` (and the regions to ``regions/``).  Raises
    like ``run_study``."""
    t0 = time.monotonic()
    m = load_map(spec)
    study = with_overrides(m.study, workers, backend, scheduler)
    m = replace(m, study=study)
    path = Path(results) / study.name
    report = MapReport(study.name, path, full_grid=(m.finest + 1) ** 2)
    lattice = Lattice(m)
    with open_results(path, study, echo, dask_options) as (store, pools):
        check_identity(store, map_identity(m), study_meta(study), echo)
        for line in repair_boundaries(path) + repair_families(path) + repair_drawn(path):
            echo(line)
        stored = {r["geometry_id"]: r for r in scan(path).rows}
        if m.method == "boundaries":
            bar = Progress(None, 0, store.best_max_cusps(), progress, f"{study.name} (map)",
                           unit="design")
            try:
                report.drawn, report.computed = draw_map(
                    m, path, store, pools, stored, bar, echo, progress, _evaluate,
                    edge_work=_edge_work, trace_fn=_trace_work, certify_fn=_certify_work)
            finally:
                bar.close()
            rows = {r["geometry_id"]: r for r in scan(path).rows}
            report.nodes = len(rows)
            report.by_status = status_counts(rows.values())
            report.wall_s = time.monotonic() - t0
            return report
        step, cells = m.coarse, None
        wanted = _grid(m.finest, step)
        bar = Progress(None, 0, store.best_max_cusps(), progress, f"{study.name} (map)",
                       unit="design")
        try:
            while True:
                report.levels += 1
                report.computed += _evaluate_nodes(lattice, wanted, stored, store,
                                                   pools.current, study, bar, _evaluate)
                if cells is None:
                    cells = [(i, j) for j in range(0, m.finest, step)
                             for i in range(0, m.finest, step)]
                split = [(i, j) for i, j in cells if lattice.splits(i, j, step)]
                if step == 1 or not split:
                    break
                wanted, cells = _children(split, step)
                step //= 2
                pools.next()        # evaluate_tasks closed the last one (and its dask client)
        finally:
            bar.close()
        points = boundary_points(lattice)
        if m.events and points:
            tasks = edge_tasks(m, lattice, points)
            rows = run_segments(path, tasks, pools.next(), echo=echo if progress else None,
                                work=_edge_work)
            pools.current.close()
            points = event_points(points, tasks, rows)
            if m.tubes:
                counts = [unordered_segments(r) for r in rows.values() if r["status"] == "ok"]
                report.edge_segments = sum(n for _, n in counts)
                report.edges_ordered = report.edge_segments - sum(x for x, _ in counts)
        write_boundaries(path, points)
    # what is stored: distinct designs (the spec keeps nodes distinct; this counts rows anyway)
    report.nodes = len({row["geometry_id"] for row in lattice.rows.values()})
    report.boundaries = len(points)
    report.events = sum(p["kind"] == "event" for p in points)
    report.by_status = status_counts({r["geometry_id"]: r for r in lattice.rows.values()}
                                     .values())
    report.wall_s = time.monotonic() - t0
    return report


def _evaluate_nodes(lattice: Lattice, nodes, stored: dict, store, pool, study, bar,
                    work) -> int:
    """Evaluate the nodes not stored yet (each once), record every node's row; returns the
    number of rows written."""
    todo = {}
    for node in nodes:
        if node not in lattice.rows:
            c = lattice.candidate(*node)
            todo.setdefault(c.geometry_id, (node, c))
    rows, written = evaluate_candidates([c for _, c in todo.values()], stored, store, pool,
                                        study, bar, work)
    for gid, (node, _) in todo.items():
        lattice.rows[node] = rows[gid]
    return written

