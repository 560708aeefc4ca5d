"""A map drawn from its boundaries (``[map] method = "boundaries"``, the default).

1. **Seed lines**: a family of designs (docs/design.md section 9) along each of the
   ``resolution + 1`` horizontal and vertical lines of the starting grid: its certified events
   are every change of max_cusps on that line, however thin the region (``families/``).
2. **Curves**: from every certified event that changes max_cusps, its swap or fold curve
   followed in the plane (``explore.map.curves``; floats), until the frame, a stall or its
   return; an event that lies on a curve traced already starts none.  Where a swap curve
   touches a fold curve (a junction) that no trace followed, the fold curve is traced from
   there; the junction becomes a vertex of both curves.
3. **Vertices**: the curve's crossings of the lattice lines (at least one every 1/finest of the
   ranges), each certified as an event of its line (Krawczyk: an exact enclosure).
4. **Regions**: the plane cut by the curves (``explore.map.regions``, shapely), an exact
   analysis at a point inside each face (a row of the dataset), faces of one count merged; the
   seed lines' families checked against the regions (where they disagree is said).

With ``[map] tubes`` every family runs with certified tubes: the seed lines say on which of
their segments the order of the DV points is proven (no swap missed there).

A region that crosses no seed line and touches no traced curve can be missed: the seed lines are
1/resolution of the ranges apart.  Everything is stored as it arrives, so a killed map resumes.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from fractions import Fraction

from ..family.run import FamilyTask, run_segments, unordered_segments
from ..study.design import Candidate, exact_str, geometry_id
from ..study.spec import FIELDS
from .curves import (Plane, TraceTask, certify_work, covers, junction_starts, keep_vertices,
                     line_batches, nearest_segment, run_tasks, seed_starts, start_of,
                     stored_curves, stored_lines, trace_work, vertex_chain)
from .evaluate import evaluate_candidates
from .regions import (faces, merge_regions, region_row, sample_point, seed_disagreements,
                      side_counts, vertex_row, write_regions, write_vertices)

__all__ = ["DrawnReport", "draw_map", "seed_tasks"]


@dataclass
class DrawnReport:
    """What drawing a map found: seed lines (and those whose family failed), events that change
    max_cusps (and those no curve passes through), curves, vertices (and those certified),
    regions (and those that disagree with a seed line), and notes; with ``[map] tubes``, the seed
    lines' segments and those with their DV points' order certified."""
    seed_lines: int = 0
    seed_failed: int = 0
    seed_segments: int = 0
    seed_ordered: int | None = None
    events: int = 0
    uncovered: int = 0
    curves: int = 0
    vertices: int = 0
    certified: int = 0
    regions: int = 0
    disagree: int = 0
    checks: int = 0
    found: int = 0
    notes: list = field(default_factory=list)

    def line(self) -> str:
        ordered = ("" if self.seed_ordered is None else
                   f"; order certified on {self.seed_ordered} of their {self.seed_segments} "
                   "segments")
        return (f"{self.seed_lines} seed lines ({self.seed_failed} failed{ordered}), {self.events} "
                f"events changing max_cusps ({self.uncovered} on no curve), {self.curves} "
                f"curves, {self.vertices} vertices ({self.certified} certified), "
                f"{self.regions} regions ({self.disagree} disagreeing with a seed line)"
                + (f"; {self.checks} handover checks ({self.found} events on no curve found)"
                   if self.checks else ""))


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
                                                      m.study.timeout, outside="none",
                                                      tubes=m.tubes)))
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


CHECK_ROUNDS = 3       # rounds of handover checks (new curves found, drawn again), at most
BATCHES = 4            # line batches per worker slot (each builds the plane's polynomials)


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
    starts, lines = [], []          # lines: (axis, value, segments, span) of every family
    report.seed_ordered = 0 if m.tubes else None
    for (axis, index), task in seeds:
        row = rows[task.key]
        if row["status"] != "ok":
            report.seed_failed += 1
            report.notes.append(f"seed line {_line(m, axis, index)}: family {row['status']} "
                                f"({(row['error'] or '')[:120]})")
            continue
        if m.tubes:
            missing, n = _order_note(report.notes, f"seed line {_line(m, axis, index)}", row)
            report.seed_ordered += n - missing
            report.seed_segments += n
        starts += seed_starts(plane, axis, index, row)
        lines.append((axis, float(plane.value(axis, index)), json.loads(row["segments"]),
                      (0.0, 1.0)))
    report.events = len(starts)
    for s in starts:
        if s["w0"] is None:
            report.notes.append(f"an uncertified event on seed line "
                                f"{_line(m, s['axis'], s['index'])} "
                                f"at t={s['t']:.9g} starts no curve")
    curves, damaged = stored_curves(path)
    for line in damaged:
        echo(f"{line}: left out (traced again)")
    certs, damaged = stored_lines(path)
    for line in damaged:
        echo(f"{line}: left out (certified again)")
    checked: set = set()
    written = 0
    for round_ in range(CHECK_ROUNDS + 1):
        if round_:
            backend = pools.next()
        kept = _trace(m, plane, path, starts, curves, backend, trace_fn, say)
        chains = _certify(m, plane, path, kept, certs, backend, certify_fn, say)
        backend.close()
        drawn, n = _regions(m, plane, path, kept, chains, certs, lines, store, pools,
                            stored_rows, bar, evaluate_fn)
        written += n
        if round_ == CHECK_ROUNDS:
            break
        # -- handovers: where a curve starts or stops separating two counts ------------------
        tasks = [t for t in handover_tasks(m, plane, kept, chains, drawn["regions"])
                 if t[1].key not in checked]
        if not tasks:
            break
        checked.update(t[1].key for t in tasks)
        backend = pools.next()
        say(f"checking {len(tasks)} places where a curve starts or stops changing max_cusps")
        found = run_segments(path, [t for _, t in tasks], backend,
                             echo=echo if progress else None, work=edge_work)
        backend.close()
        new = []
        for (axis, index, span), task in tasks:
            row = found[task.key]
            report.checks += 1
            if row["status"] != "ok":
                report.notes.append(f"a handover check on {_line(m, axis, index)}: family "
                                    f"{row['status']} ({(row['error'] or '')[:120]})")
                continue
            if m.tubes:
                _order_note(report.notes, f"a handover check on {_line(m, axis, index)}", row)
            lines.append((axis, float(plane.value(axis, index)), json.loads(row["segments"]),
                          span))
            new += [s for s in seed_starts(plane, axis, index, row, span)
                    if s["w0"] is not None and not any(covers(c, s) for c in kept)]
        starts += new
        report.found += len(new)
        if not new:           # the checks' families only: the regions are checked again
            drawn["wrong"] = seed_disagreements(drawn["regions"], lines)
            break
    report.curves, report.notes = len(kept), report.notes + drawn["notes"]
    report.uncovered = sum(1 for s in starts if not any(covers(c, s) for c in kept))
    regions, wrong = drawn["regions"], drawn["wrong"]
    report.regions, report.disagree = len(regions), len(wrong)
    region_rows = []
    for n, r in enumerate(regions):
        first = r["faces"][0] if r["faces"] else None
        region_rows.append(region_row(
            n, r, None if first is None else drawn["samples"][first],
            None if first is None else drawn["face_rows"][first], plane.to_xy, 1 / m.finest,
            wrong.get(n, [])))
    vertex_rows = _vertex_rows(m, plane, kept, chains, certs, regions)
    report.vertices = len(vertex_rows)
    report.certified = sum(bool(r["certified"]) for r in vertex_rows)
    write_vertices(path, vertex_rows)
    write_regions(path, region_rows)
    return report, written


def _line(m, axis: str, index: int) -> str:
    """A lattice line as the notes name it: its index and the parameter's exact value."""
    name = m.y if axis == "u" else m.x
    return f"{axis}={index}/{m.finest} ({name} = {exact_str(m.value(name, index))})"


def _order_note(notes: list, what: str, row: dict) -> tuple[int, int]:
    """(segments without their order certified, segments) of the family ``row``; a note when
    some are."""
    missing, n = unordered_segments(row)
    if missing:
        notes.append(f"{what}: the order of the DV points not certified on "
                     f"{missing} of its {n} segments (a swap there can be missed)")
    return missing, n


def _trace(m, plane, path, starts, curves: dict, backend, trace_fn, say) -> list[dict]:
    """Every start's curve traced (those on no curve yet, a seed line's together), then the
    fold curves of junctions no traced fold passes; ``curves`` updated; the distinct ok
    curves."""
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
    # a fold curve that changes max_cusps on no seed line, met by a swap curve's junction:
    # traced from the junction (one at a time: two junctions on one fold trace it once)
    while True:
        tasks = [TraceTask(plane, "fold", j["minors"], j["w0"], None, m.study.timeout)
                 for j in junction_starts(_distinct(list(curves.values())), 1 / m.finest)]
        tasks = [t for t in tasks if t.key not in curves]
        if not tasks:
            break
        say(f"tracing the fold curve of a junction ({len(tasks)} junctions on no fold curve)")
        curves.update(run_tasks(path, tasks[:1], trace_fn, backend, kind="curve"))
    return _distinct(list(curves.values()))


def _certify(m, plane, path, kept, certs: dict, backend, certify_fn, say) -> list[list]:
    """The vertex chains of the curves ``kept``, their crossings certified on their lattice
    lines (``certs`` updated with what is computed now)."""
    seed_set = {(axis, k) for axis in ("u", "t") for k in range(0, m.finest + 1, m.coarse)}
    chains = []
    for c in kept:
        crossings, joins = json.loads(c["crossings"]), json.loads(c.get("junctions") or "[]")
        chains.append(vertex_chain(c["key"], crossings, keep_vertices(
            crossings, 1 / m.finest, seed_set, m.finest, joins), joins))
    by_line: dict = {}
    for n, chain in enumerate(chains):
        for v in chain:
            cr = v.get("crossing")
            if cr is not None and v["key"] not in certs:
                by_line.setdefault((cr["axis"], cr["index"]), []).append(
                    (v["key"], kept[n]["kind"],
                     tuple(cr.get("minors") or json.loads(kept[n]["minors"])),
                     tuple(cr["w"])))
    tasks = line_batches(plane, by_line, m.study.timeout, BATCHES * backend.slots)
    if tasks:
        say(f"certifying {sum(len(v) for v in by_line.values())} vertices on {len(by_line)} "
            "lattice lines")
    for result in run_tasks(path, tasks, certify_fn, backend, kind="line").values():
        certs.update({r["vertex"]: r for r in result})
    for v in (v for chain in chains for v in chain):
        v["tu"] = _tu(v["crossing"], certs.get(v["key"])) if "crossing" in v else \
            tuple(v["junction"]["w"][-2:])
    return chains


def _regions(m, plane, path, kept, chains, certs, lines, store, pools, stored_rows: dict, bar,
             evaluate_fn) -> tuple[dict, int]:
    """The faces cut by the curves, an exact analysis at a sample inside each (rows written
    through the engine, ``stored_rows`` updated), the regions and where a line's family
    disagrees with them; (what was drawn, rows written)."""
    notes = _attach_junctions(kept, chains, 1 / m.finest, plane.to_xy)
    fs = faces([_polyline(c, chain)[0] for c, chain in zip(kept, chains)])
    margin = 0.05 / m.finest
    samples = [sample_point(f, plane.point, m.study.decimals, margin, m.finest) for f in fs]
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
    stored_rows.update(by_gid)
    gid_of = {c.index - base_index: c.geometry_id for c in cands}
    face_rows = [by_gid.get(gid_of.get(k)) for k in range(len(fs))]
    counts = [r["max_cusps"] if r is not None and r["status"] == "ok" else None
              for r in face_rows]
    regions = merge_regions(fs, counts)
    return {"regions": regions, "wrong": seed_disagreements(regions, lines), "notes": notes,
            "samples": samples, "face_rows": face_rows}, written


def handover_tasks(m, plane, kept, chains, regions) -> list[tuple[tuple, FamilyTask]]:
    """Families on the lattice lines where a curve starts or stops separating two counts:
    between two consecutive crossings of a curve, one with the same count on both sides and
    the other not.  Another traced curve crossing it there may explain it, or another curve,
    traced from no seed line, may take the change over (a meeting of curves that is not a
    junction: docs/design.md section 18, found next to a fold crossing on the 14-cusp plane);
    a family along each of the two crossings' lattice lines, over the three lattice cells
    around the crossing, sees such a curve where it crosses there.  ((axis, index, span in unit
    coordinates), family) each."""
    delta = 1e-3 / m.finest
    out, seen = [], set()
    for n, chain in enumerate(chains):
        marks = [(v, side_counts(regions, v["tu"], v["crossing"]["axis"], delta))
                 for v in chain if "crossing" in v]
        for (va, ca), (vb, cb) in zip(marks, marks[1:]):
            if None in ca + cb or (ca[0] == ca[1]) == (cb[0] == cb[1]):
                continue
            for v in (va, vb):
                axis, index = v["crossing"]["axis"], v["crossing"]["index"]
                own = v["tu"][0] if axis == "u" else v["tu"][1]
                cell = min(int(own * m.finest), m.finest - 1)
                i0, i1 = max(cell - 1, 0), min(cell + 2, m.finest)
                if (axis, index, i0, i1) in seen:
                    continue
                seen.add((axis, index, i0, i1))
                a, b = ((m.design(i0, index), m.design(i1, index)) if axis == "u"
                        else (m.design(index, i0), m.design(index, i1)))
                span = (float(plane.value("t" if axis == "u" else "u", i0)),
                        float(plane.value("t" if axis == "u" else "u", i1)))
                out.append(((axis, index, span), FamilyTask.between(
                    a, b, m.sigma, m.study.name, m.study.timeout, outside="none",
                    tubes=m.tubes)))
    return out


def _vertex_rows(m, plane, kept, chains, certs, regions) -> list[dict]:
    """The rows of every curve's vertices (``VERTEX_SCHEMA``), in order along each curve."""
    out = []
    delta = 1e-3 / m.finest
    for n, chain in enumerate(chains):
        kind = kept[n]["kind"]
        for seq, v in enumerate(chain):
            if "crossing" not in v:
                out.append(_junction_row(n, seq, kind, chain, plane, regions, delta))
                continue
            cr, cert = v["crossing"], certs.get(v["key"])
            ok = cert is not None and cert["status"] == "ok" and cert["certified"]
            own = cr["w"][-2] if cr["axis"] == "u" else cr["w"][-1]
            lo, hi = ((Fraction(cert["lo"]), Fraction(cert["hi"])) if ok
                      else (Fraction(own), Fraction(own)))
            line_value = plane.value(cr["axis"], cr["index"])
            counts_ab = side_counts(regions, v["tu"], cr["axis"], delta)
            fixed, own_name = (m.y, m.x) if cr["axis"] == "u" else (m.x, m.y)
            if ok:
                singular = json.loads(cert["certificate"] or "{}").get("singular", False)
                why = (f"Krawczyk certificate (arb) of the {kind} system on the lattice line "
                       f"{fixed} = {exact_str(m.value(fixed, cr['index']))}: {own_name} in "
                       "[x_lo, x_hi] x [y_lo, y_hi]"
                       + (" (the tangent of the cusp curve not proven non-zero there: a "
                          "singular point of it)" if singular else "")
                       + "; counts: the regions on either side (each an exact analysis at its "
                       "sample point)")
            else:
                why = ("not certified ("
                       + ("no certificate found" if cert is not None and cert["status"] == "ok"
                          else f"{cert['status']}: {cert['error']}" if cert is not None
                          else "not computed") + "): the point is the float tracking's")
            line = (line_value, line_value)
            out.append(vertex_row(n, seq, kind, *(((lo, hi), line) if cr["axis"] == "u"
                                                  else (line, (lo, hi))), ok, plane.point,
                                  counts_ab, why))
    return out


def _polyline(curve: dict, chain: list) -> tuple[list, int]:
    """A curve's polyline through its vertices (unit coordinates), and how many points precede
    its first vertex."""
    pts = [v["tu"] for v in chain]
    path, ends = json.loads(curve["path"]), json.loads(curve["ends"])
    if curve["closed"]:
        return pts + pts[:1], 0
    # a curve that left the frame: its last steps, outside, so that it cuts the frame
    head = [tuple(path[0])] if ends[0] == "frame" and path else []
    tail = [tuple(path[-1])] if ends[1] == "frame" and path else []
    return head + pts + tail, len(head)


def _attach_junctions(kept: list, chains: list, tol: float, to_xy) -> list[str]:
    """Each junction of a swap curve inserted into the fold curve that passes nearest to it
    (within ``tol``, unit coordinates), so that both polygons share the point; the swap's entry
    names its partner.  Returns a note per junction no traced fold curve passes near."""
    notes = []
    folds = [n for n, c in enumerate(kept) if c["kind"] == "fold"]
    for n, chain in enumerate(chains):
        if kept[n]["kind"] != "swap":
            continue
        for v in (v for v in chain if "junction" in v):
            near = []
            for f in folds:
                pts, head = _polyline(kept[f], chains[f])
                (d, segment) = nearest_segment(pts, v["tu"])
                if d <= tol:
                    near.append((d, f, min(max(segment + 1 - head, 0), len(chains[f]))))
            v["partner"] = min(near)[1] if near else None
            if not near:
                x, y = to_xy(*v["tu"])
                notes.append(f"swap curve {n} touches a fold at ({x:.6g}, {y:.6g}), but no "
                             "traced fold curve passes within 1/finest: the regions on either "
                             "side of that point may join")
                continue
            _, f, at = min(near)
            chains[f].insert(at, {"junction": v["junction"], "tu": v["tu"], "of": n})
    return notes


def _junction_row(n: int, seq: int, kind: str, chain: list, plane, regions, delta) -> dict:
    """The row of a junction (a swap curve touching a fold curve), on curve ``n`` at ``seq``:
    certified by its Krawczyk box in (t, u) (``certify_junction``) or located in floats; its
    counts across the curves there (moved along the lattice direction most across them)."""
    v = chain[seq]
    t, u = v["tu"]
    before, after = chain[max(seq - 1, 0)]["tu"], chain[min(seq + 1, len(chain) - 1)]["tu"]
    # the direction across: the lattice axis the curve's chord is least along
    axis = "u" if abs(after[1] - before[1]) > abs(after[0] - before[0]) else "t"
    j = v["junction"]
    cert = j.get("certificate")
    if kind == "swap":
        meets = ("the fold curve " + str(v["partner"]) if v.get("partner") is not None
                 else "a fold curve that was not traced")
        what = (f"the swap curve touches {meets} here (DV point {j['point'] + 1} of the swap "
                "at its fold, det F_X = 0)")
    else:
        what = f"the swap curve {v['of']} touches this fold curve here"
    if cert is not None:
        box = cert["box"]
        t_box, u_box = (tuple(Fraction(b) for b in box[name]) for name in ("t", "u"))
        why = (f"junction, Krawczyk certificate (arb) of the swap system with the fold's det "
               f"F_X in the plane (12 unknowns): {what}; the box's (t, u) in [x_lo, x_hi] x "
               "[y_lo, y_hi], one such point in it")
    else:
        t_box, u_box = (Fraction(t), Fraction(t)), (Fraction(u), Fraction(u))
        why = (f"junction, not certified (no certificate found): {what}, located in floats "
               "along the traced swap curve" + (f"; bracketed along it by the vertices seq "
                                               f"{seq - 1} and {seq + 1}" if kind == "swap"
                                               else "; inserted so that both polygons pass "
                                               "through it"))
    return vertex_row(n, seq, kind, t_box, u_box, cert is not None, plane.point,
                      side_counts(regions, (t, u), axis, delta), why)


def _tu(crossing: dict, cert) -> tuple[float, float]:
    """The vertex's (t, u): its certified enclosure's midpoint on the line, else the float."""
    t, u = crossing["w"][-2], crossing["w"][-1]
    if cert is not None and cert.get("certified"):
        own = float((Fraction(cert["lo"]) + Fraction(cert["hi"])) / 2)
        t, u = (own, u) if crossing["axis"] == "u" else (t, own)
    return t, u

