"""A map drawn from its boundaries (``[map] method = "boundaries"``, the default).

1. **Seed lines**: a family of designs (docs/design.md section 9) along each of the
   ``resolution + 1`` horizontal and vertical lines of the starting grid: its certified events
   are every change of max_cusps on that line, however thin the region (``families/``).
2. **Curves**: from every certified event that changes max_cusps, its swap or fold curve
   followed in the plane (``explore.map.curves``; floats), until the frame, a stall or its
   return; an event that lies on a curve traced already starts none.
3. **Vertices**: the curve's crossings of the lattice lines (at least one every 1/finest of the
   ranges), each certified as an event of its line (Krawczyk: an exact enclosure).
4. **Regions**: the plane cut by the curves (``explore.map.regions``, shapely), an exact
   analysis at a point inside each face (a row of the dataset), faces of one count merged; the
   seed lines' families checked against the regions (where they disagree is said).

A region that crosses no seed line and touches no traced curve can be missed: the seed lines are
1/resolution of the ranges apart.  Everything is stored as it arrives, so a killed map resumes.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from fractions import Fraction

from ..family.run import FamilyTask, run_segments
from ..study.design import Candidate, exact_str, geometry_id
from ..study.spec import FIELDS
from .curves import (LineTask, Plane, TraceTask, certify_work, covers, keep_vertices,
                     run_tasks, seed_starts, start_of, stored_curves, stored_lines, trace_work)
from .evaluate import evaluate_candidates
from .regions import (faces, merge_regions, region_row, sample_point, seed_disagreements,
                      side_counts, vertex_row, write_regions, write_vertices)

__all__ = ["DrawnReport", "draw_map", "seed_tasks"]


@dataclass
class DrawnReport:
    """What drawing a map found: seed lines (and those whose family failed), events that change
    max_cusps (and those no curve passes through), curves, vertices (and those certified),
    regions (and those that disagree with a seed line), and notes."""
    seed_lines: int = 0
    seed_failed: int = 0
    events: int = 0
    uncovered: int = 0
    curves: int = 0
    vertices: int = 0
    certified: int = 0
    regions: int = 0
    disagree: int = 0
    notes: list = field(default_factory=list)

    def line(self) -> str:
        return (f"{self.seed_lines} seed lines ({self.seed_failed} failed), {self.events} "
                f"events changing max_cusps ({self.uncovered} on no curve), {self.curves} "
                f"curves, {self.vertices} vertices ({self.certified} certified), "
                f"{self.regions} regions ({self.disagree} disagreeing with a seed line)")


def seed_tasks(m) -> list[tuple[tuple[str, int], FamilyTask]]:
    """The seed lines of a ``MapSpec``: ((axis, index), family) for the horizontal lines u_j
    (the family along x) and the vertical lines t_i (along y), every ``coarse`` lattice step,
    ends included."""
    out = []
    for axis in ("u", "t"):
        for k in range(0, m.finest + 1, m.coarse):
            a, b = ((m.design(0, k), m.design(m.finest, k)) if axis == "u"
                    else (m.design(k, 0), m.design(k, m.finest)))
            out.append(((axis, k), FamilyTask.between(a, b, m.sigma, m.study.name,
                                                      m.study.timeout, outside="none")))
    return out


def _rounds(pending: list[dict], slots: int) -> list[dict]:
    """The starts traced together: those of the seed line with the most pending starts (several
    events of one line are different crossings, so rarely the same curve), up to ``slots``."""
    by_line: dict = {}
    for s in pending:
        by_line.setdefault((s["axis"], s["index"]), []).append(s)
    best = max(by_line.values(), key=len)
    return best[:max(1, slots)]


def _distinct(curves: list[dict]) -> list[dict]:
    """The ok curves, in key order, without those that pass through the start of one kept
    before (the same curve traced twice)."""
    kept = []
    for c in sorted((c for c in curves if c["status"] == "ok"), key=lambda c: c["key"]):
        if not any(covers(k, start_of(c)) for k in kept):
            kept.append(c)
    return kept


def draw_map(m, path, store, pools, stored_rows: dict, bar, echo, progress: bool,
             evaluate_fn, *, edge_work, trace_fn=trace_work, certify_fn=certify_work):
    """Draw the map ``m`` (a ``MapSpec``) into ``path`` (see the module docstring); returns
    (DrawnReport, rows written).  ``edge_work``, ``trace_fn``, ``certify_fn`` and
    ``evaluate_fn`` are the four kinds of work (replaceable for tests); ``echo`` says what
    is left out, and, with ``progress``, each step."""
    report = DrawnReport()
    plane = Plane.of(m)
    seeds = seed_tasks(m)
    report.seed_lines = len(seeds)
    backend = pools.current
    say = echo if progress else (lambda line: None)
    rows = run_segments(path, [t for _, t in seeds], backend, echo=echo if progress else None,
                        work=edge_work)
    starts, seed_lines = [], []
    for (axis, index), task in seeds:
        row = rows[task.key]
        if row["status"] != "ok":
            report.seed_failed += 1
            report.notes.append(f"seed line {axis}={index}/{m.finest}: family {row['status']} "
                                f"({(row['error'] or '')[:120]})")
            continue
        starts += seed_starts(plane, axis, index, row)
        seed_lines.append((axis, float(plane.value(axis, index)), json.loads(row["segments"])))
    report.events = len(starts)
    unstartable = [s for s in starts if s["w0"] is None]
    for s in unstartable:
        report.notes.append(f"an uncertified event on seed line {s['axis']}={s['index']} at "
                            f"t={s['t']:.9g} starts no curve")

    # -- curves ---------------------------------------------------------------------------
    curves, damaged = stored_curves(path)
    for line in damaged:
        echo(f"{line}: left out (traced again)")

    def task_of(s) -> TraceTask:
        return TraceTask(plane, s["kind"], tuple(s["minors"]), tuple(s["w0"]),
                         (s["axis"], s["index"]), m.study.timeout)

    while True:
        pending = [s for s in starts if s["w0"] is not None and task_of(s).key not in curves
                   and not any(covers(c, s) for c in curves.values())]
        if not pending:
            break
        chosen = _rounds(pending, backend.slots)
        say(f"tracing {len(chosen)} curves ({len(pending)} events on no curve yet)")
        curves.update(run_tasks(path, [task_of(s) for s in chosen], trace_fn, backend,
                                kind="curve"))
    for c in curves.values():
        if c["status"] != "ok":
            report.notes.append(f"curve {c['key']}: trace {c['status']} ({c['error']})")
    kept = _distinct(list(curves.values()))
    report.curves = len(kept)
    report.uncovered = sum(1 for s in starts
                           if not any(covers(c, s) for c in kept))

    # -- vertices -------------------------------------------------------------------------
    seed_set = {a for a, _ in seeds}
    vertices = []            # (curve number, seq, vertex key, kind, minors, crossing)
    for n, c in enumerate(kept):
        cr = json.loads(c["crossings"])
        for seq, i in enumerate(keep_vertices(cr, 1 / m.finest, plane, seed_set, m.finest)):
            vertices.append((n, seq, f"{c['key']}:{i}", c["kind"], json.loads(c["minors"]),
                             cr[i]))
    certs, damaged = stored_lines(path)
    for line in damaged:
        echo(f"{line}: left out (certified again)")
    by_line: dict = {}
    for n, seq, vkey, kind, minors, cr in vertices:
        if vkey not in certs:
            by_line.setdefault((cr["axis"], cr["index"]), []).append(
                (vkey, kind, tuple(minors), tuple(cr["w"])))
    tasks = [LineTask(plane, axis, index, tuple(vs), m.study.timeout)
             for (axis, index), vs in sorted(by_line.items())]
    if tasks:
        say(f"certifying {sum(len(t.vertices) for t in tasks)} vertices on {len(tasks)} "
             "lattice lines")
    for result in run_tasks(path, tasks, certify_fn, backend, kind="line").values():
        certs.update({r["vertex"]: r for r in result})
    backend.close()

    # -- regions --------------------------------------------------------------------------
    polylines = []
    for n, c in enumerate(kept):
        pts = [_tu(v[5], certs.get(v[2])) for v in vertices if v[0] == n]
        path_ = json.loads(c["path"])
        ends = json.loads(c["ends"])
        if c["closed"]:
            pts = pts + pts[:1]
        else:
            # a curve that left the frame: its last steps, outside, so that it cuts the frame
            if ends[0] == "frame" and path_:
                pts = [tuple(path_[0])] + pts
            if ends[1] == "frame" and path_:
                pts = pts + [tuple(path_[-1])]
        polylines.append(pts)
    fs = faces(polylines)
    margin = 0.05 / m.finest
    samples = [sample_point(f, plane.point, m.study.decimals, margin) for f in fs]
    cands = []
    base_index = (m.finest + 1) ** 2
    for k, s in enumerate(samples):
        if s is None:
            continue
        values = {f: v for f, v in m.design(0, 0).items()}
        values[m.x], values[m.y] = s
        strings = {f: exact_str(values[f]) for f in FIELDS}
        cands.append(Candidate(base_index + k, geometry_id(values, m.sigma), strings, m.sigma))
    by_gid, written = evaluate_candidates(cands, stored_rows, store, pools.next(), m.study, bar,
                                          evaluate_fn)
    gid_of = {c.index - base_index: c.geometry_id for c in cands}
    face_rows = [by_gid.get(gid_of.get(k)) for k in range(len(fs))]
    counts = [r["max_cusps"] if r is not None and r["status"] == "ok" else None
              for r in face_rows]
    regions = merge_regions(fs, counts)
    wrong = seed_disagreements(regions, seed_lines)
    report.regions, report.disagree = len(regions), len(wrong)
    region_rows = []
    for n, r in enumerate(regions):
        first = r["faces"][0] if r["faces"] else None
        region_rows.append(region_row(
            n, r, None if first is None else samples[first],
            None if first is None else face_rows[first], plane.to_xy, 1 / m.finest,
            wrong.get(n, [])))
    vertex_rows = []
    delta = 1e-3 / m.finest
    for n, seq, vkey, kind, minors, cr in vertices:
        cert = certs.get(vkey)
        ok = cert is not None and cert["status"] == "ok" and cert["certified"]
        own = cr["w"][-2] if cr["axis"] == "u" else cr["w"][-1]
        lo, hi = ((Fraction(cert["lo"]), Fraction(cert["hi"])) if ok
                  else (Fraction(own), Fraction(own)))
        line_value = plane.value(cr["axis"], cr["index"])
        counts_ab = side_counts(regions, _tu(cr, cert), cr["axis"], delta)
        fixed, own_name = (m.y, m.x) if cr["axis"] == "u" else (m.x, m.y)
        if ok:
            why = (f"Krawczyk certificate (arb) of the {kind} system on the lattice line "
                   f"{fixed} = {exact_str(m.value(fixed, cr['index']))}: {own_name} in "
                   "[x_lo, x_hi] x [y_lo, y_hi]; counts: the regions on either side (each an "
                   "exact analysis at its sample point)")
        else:
            why = ("not certified ("
                   + ("no certificate found" if cert is not None and cert["status"] == "ok"
                      else f"{cert['status']}: {cert['error']}" if cert is not None
                      else "not computed") + "): the point is the float tracking's")
        vertex_rows.append(vertex_row(n, seq, kind, cr["axis"], line_value, lo, hi, ok,
                                      plane.point, counts_ab, why))
        report.vertices += 1
        report.certified += ok
    write_vertices(path, vertex_rows)
    write_regions(path, region_rows)
    return report, written


def _tu(crossing: dict, cert) -> tuple[float, float]:
    """The vertex's (t, u): its certified enclosure's midpoint on the line, else the float."""
    t, u = crossing["w"][-2], crossing["w"][-1]
    if cert is not None and cert.get("certified"):
        own = float((Fraction(cert["lo"]) + Fraction(cert["hi"])) / 2)
        t, u = (own, u) if crossing["axis"] == "u" else (t, own)
    return t, u

