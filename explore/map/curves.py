"""The boundary curves of a map drawn from its boundaries: traced from the events of the seed
lines, their crossings of the lattice lines certified line by line.

Three kinds of task, each run sandboxed through the study's backend and stored as it arrives
in ``results/NAME/traces/`` (sealed files: a killed map resumes without tracing or certifying
again what is stored):

* the seed lines: a family (``cuspcore.family.family``) along each of the ``resolution + 1``
  horizontal and vertical lines of the starting grid, rows in ``families/`` (``explore.family``);
* ``TraceTask``: from a certified event of a seed line that changes max_cusps, its curve in the
  plane (``cuspcore.family.plane.trace_curve``, floats) and its crossings of the lattice lines;
  one file ``traces/curve-<key>.parquet`` per curve;
* ``LineBatch``: the crossings of some lattice lines (``LineTask``), each certified as an event
  of its line (the Krawczyk test of ``certify_crossing``: an exact enclosure of the crossing on
  the line); one file ``traces/line-<hash>.parquet`` per batch.

A curve keeps a vertex at least every 1/finest of the ranges (the crossings of the lines the
curve is steepest across, plus those needed to keep the gaps below 1/finest), every crossing of
a seed line (where it meets the seed family's events) and of the frame.  Curves are matched to
the seed lines' events by the DV points that meet: a crossing on a seed line within 1e-7 (t)
and 1e-6 (pose) of an event of that line's family is that event (floats: steering).
"""
from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import pyarrow as pa

from ..dataset.sealed import Damaged, move_aside, read_sealed, write_sealed
from ..engine.backends import Lost, execute
from ..engine.sandbox import call_in_child
from ..study.design import exact_str
from ..study.spec import FIELDS

__all__ = ["Plane", "TraceTask", "LineTask", "LineBatch", "line_batches", "trace_work",
           "certify_work", "seed_starts", "keep_vertices", "vertex_chain", "nearest_segment",
           "junction_starts", "covers",
           "start_of", "CURVE_SCHEMA", "LINE_SCHEMA", "stored_curves", "stored_lines",
           "run_tasks"]

DIRECTORY = "traces"
TRACE_FACTOR = 4            # a trace may take this many times the study's timeout
CURVE_SCHEMA = pa.schema([
    ("key", pa.string()), ("status", pa.string()), ("error", pa.string()),
    ("kind", pa.string()), ("minors", pa.string()), ("start", pa.string()),
    ("closed", pa.bool_()), ("ends", pa.string()), ("crossings", pa.string()),
    ("junctions", pa.string()), ("path", pa.string()), ("elapsed_s", pa.float64()),
    ("row_digest", pa.string())],
    metadata={b"explore.curve_schema": b"2"})
LINE_SCHEMA = pa.schema([
    ("vertex", pa.string()), ("status", pa.string()), ("error", pa.string()),
    ("axis", pa.string()), ("index", pa.int32()), ("certified", pa.bool_()),
    ("lo", pa.string()), ("hi", pa.string()), ("certificate", pa.string()),
    ("row_digest", pa.string())], metadata={b"explore.line_schema": b"1"})


@dataclass(frozen=True)
class Plane:
    """What a worker needs to rebuild the map's plane (``cuspcore.family.plane.PlaneSystem``):
    the exact corner design (t = u = 0), the axes and their ranges, sigma, and the lattice
    values of both axes (exact strings, index 0 .. finest)."""
    corner: tuple           # ((field, exact string), ...)
    x: str
    x_range: tuple
    y: str
    y_range: tuple
    sigma: int
    t_values: tuple         # the lattice lines t_i (exact strings)
    u_values: tuple

    @classmethod
    def of(cls, m) -> "Plane":
        """The plane of a ``MapSpec``: t_i = (value(x, i) - lo) / (hi - lo), likewise u_j."""
        corner = m.design(0, 0)
        frac = []
        for axis in (m.x, m.y):
            lo, hi = m.study.params[axis].range
            frac.append(tuple(exact_str((m.value(axis, k) - lo) / (hi - lo))
                              for k in range(m.finest + 1)))
        return cls(tuple((f, exact_str(corner[f])) for f in FIELDS), m.x,
                   tuple(exact_str(v) for v in m.study.params[m.x].range), m.y,
                   tuple(exact_str(v) for v in m.study.params[m.y].range), m.sigma, *frac)

    def system(self):
        from cuspcore import Geometry
        from cuspcore.family.plane import PlaneSystem
        base = Geometry(*(Fraction(v) for _, v in self.corner), sigma=self.sigma)
        return PlaneSystem.frame(base, self.x, self.x_range, self.y, self.y_range)

    def lines(self, axis: str) -> list[tuple[int, float]]:
        values = self.t_values if axis == "t" else self.u_values
        return [(i, float(Fraction(v))) for i, v in enumerate(values)]

    def value(self, axis: str, index: int) -> Fraction:
        return Fraction((self.t_values if axis == "t" else self.u_values)[index])

    def point(self, t, u) -> tuple[Fraction, Fraction]:
        """The exact (x, y) of the plane's (t, u)."""
        (xlo, xhi), (ylo, yhi) = ((Fraction(a), Fraction(b)) for a, b in
                                  (self.x_range, self.y_range))
        return xlo + Fraction(t) * (xhi - xlo), ylo + Fraction(u) * (yhi - ylo)

    def to_xy(self, t: float, u: float) -> tuple[float, float]:
        (xlo, xhi), (ylo, yhi) = ((float(Fraction(a)), float(Fraction(b))) for a, b in
                                  (self.x_range, self.y_range))
        return xlo + t * (xhi - xlo), ylo + u * (yhi - ylo)


def _key(*parts) -> str:
    return hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()[:16]


# -- tracing ----------------------------------------------------------------------------------

@dataclass(frozen=True)
class TraceTask:
    """Trace the ``kind`` curve (0-based ``minors``) through ``w0`` (floats, on the seed line
    ``start`` = (axis, index), or None: a junction's fold, on no lattice line); steps of at
    most 1/finest; ``timeout`` the study's."""
    plane: Plane
    kind: str
    minors: tuple
    w0: tuple
    start: tuple
    timeout: float | None

    @property
    def key(self) -> str:
        return _key(self.kind, list(self.minors), [round(v, 9) for v in self.w0],
                    None if self.start is None else list(self.start), self.plane.t_values[1],
                    self.plane.u_values[1])

    @property
    def limit(self) -> float | None:
        return None if self.timeout is None else self.timeout * TRACE_FACTOR


def _trace(task: TraceTask) -> dict:
    from cuspcore.family.plane import Crossing, certify_junction, trace_curve
    plane = task.plane.system()
    start = None
    if task.start is not None:
        axis, index = task.start
        start = Crossing(axis, index, float(task.plane.value(axis, index)), tuple(task.w0))
    finest = len(task.plane.t_values) - 1
    cv = trace_curve(plane, task.kind, task.minors, task.w0, start, task.plane.lines("t"),
                     task.plane.lines("u"), h=1 / finest, timeout=task.limit)
    certs = [certify_junction(plane, j.minors or task.minors, j.point, j.w)
             for j in cv.junctions]
    # minors only where the curve went on in others than its own (``trace_curve``)
    mark = lambda x: {} if x.minors is None else {"minors": list(x.minors)}  # noqa: E731
    return {"closed": cv.closed, "ends": list(cv.ends),
            "crossings": [{"axis": c.axis, "index": c.index, "w": list(c.w)} | mark(c)
                          for c in cv.crossings],
            "junctions": [{"after": j.after, "point": j.point, "w": list(j.w),
                           "certificate": None if c is None else c.to_dict()} | mark(j)
                          for j, c in zip(cv.junctions, certs)],
            "path": [list(p) for p in cv.path]}


def _start_json(task: TraceTask) -> str:
    axis, index = task.start if task.start is not None else (None, None)
    return json.dumps({"axis": axis, "index": index, "w0": list(task.w0)})


def trace_work(task: TraceTask) -> dict:
    """The stored row of a trace (computed in a sandboxed child): status ok with the curve's
    crossings and path, or error / timeout with why."""
    out = call_in_child(_trace, task, timeout=task.limit)
    row = {"key": task.key, "kind": task.kind, "minors": json.dumps(list(task.minors)),
           "start": _start_json(task), "elapsed_s": out.elapsed, "status": "ok", "error": None,
           "closed": None, "ends": None, "crossings": None, "junctions": None, "path": None}
    if out.kind == "ok":
        v = out.value
        row.update(closed=v["closed"], ends=json.dumps(v["ends"]),
                   crossings=json.dumps(v["crossings"]), junctions=json.dumps(v["junctions"]),
                   path=json.dumps(v["path"]))
    else:
        row.update(status="timeout" if out.kind == "timeout" else "error",
                   error=f"the trace exceeded {task.limit:g} s (killed)"
                   if out.kind == "timeout" else str(out.value)[:500])
    return row


# -- certifying ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class LineTask:
    """Certify the crossings ``vertices`` ((vertex key, kind, minors, w), ...) of the lattice
    line ``axis`` = ``index`` as events of that line."""
    plane: Plane
    axis: str
    index: int
    vertices: tuple

    @property
    def key(self) -> str:
        return f"{self.axis}{self.index}-" + _key(sorted(v[0] for v in self.vertices))


@dataclass(frozen=True)
class LineBatch:
    """Certify the crossings of several lattice lines (``lines``: ``LineTask``, ...) in one
    task: the lines of a plane share its polynomials (``PlaneSystem.line``), built once per
    task."""
    plane: Plane
    lines: tuple
    timeout: float | None

    @property
    def key(self) -> str:
        return _key(sorted(line.key for line in self.lines))

    @property
    def limit(self) -> float | None:
        return None if self.timeout is None else self.timeout * TRACE_FACTOR


def line_batches(plane: Plane, by_line: dict, timeout, parts: int) -> list[LineBatch]:
    """The lines of ``by_line`` ((axis, index) -> vertices) in at most ``parts`` batches of
    consecutive lines with about as many vertices each."""
    lines = [LineTask(plane, axis, index, tuple(vs)) for (axis, index), vs in
             sorted(by_line.items())]
    total = sum(len(t.vertices) for t in lines)
    share = max(1, math.ceil(total / max(1, parts)))
    out, chunk, size = [], [], 0
    for t in lines:
        chunk.append(t)
        size += len(t.vertices)
        if size >= share:
            out.append(LineBatch(plane, tuple(chunk), timeout))
            chunk, size = [], 0
    if chunk:
        out.append(LineBatch(plane, tuple(chunk), timeout))
    return out


def _certify(batch: LineBatch) -> list[dict]:
    from cuspcore.family.plane import Crossing, certify_crossing
    plane = batch.plane.system()
    out = []
    for task in batch.lines:
        value = task.plane.value(task.axis, task.index)
        line = plane.line(task.axis, value)
        for vkey, kind, minors, w in task.vertices:
            cert = certify_crossing(line, kind, tuple(minors),
                                    Crossing(task.axis, task.index, float(value), tuple(w)))
            out.append({"vertex": vkey, "axis": task.axis, "index": task.index,
                        "certified": cert is not None,
                        "lo": None if cert is None else exact_str(cert.t[0]),
                        "hi": None if cert is None else exact_str(cert.t[1]),
                        "certificate": None if cert is None else json.dumps(cert.to_dict())})
    return out


def certify_work(batch: LineBatch) -> list[dict]:
    """The stored rows of the crossings of a batch of lines (computed in a sandboxed child):
    each certified (its exact enclosure lo..hi of the line's parameter, the certificate) or
    not (no certificate found), or the task's error / timeout on every row."""
    out = call_in_child(_certify, batch, timeout=batch.limit)
    if out.kind == "ok":
        return [{**r, "status": "ok", "error": None} for r in out.value]
    why = (f"the certification exceeded {batch.limit:g} s (killed)" if out.kind == "timeout"
           else str(out.value)[:500])
    return lost_lines(batch, "timeout" if out.kind == "timeout" else "error", why)


def lost_lines(batch: LineBatch, status: str, why: str) -> list[dict]:
    """The rows of a batch none of whose crossings was certified (``status``, ``why``)."""
    return [{"vertex": v[0], "axis": t.axis, "index": t.index, "status": status, "error": why,
             "certified": False, "lo": None, "hi": None, "certificate": None}
            for t in batch.lines for v in t.vertices]


# -- storage ----------------------------------------------------------------------------------

def _scan(path: Path, prefix: str, schema) -> tuple[list[dict], list[tuple[Path, str]]]:
    folder = Path(path) / DIRECTORY
    rows, damaged = [], []
    for f in sorted(folder.glob(f"{prefix}-*.parquet")) if folder.is_dir() else []:
        try:
            rows += read_sealed(f, schema)
        except Damaged as exc:
            damaged.append((f, str(exc)))
    return rows, damaged


def stored_curves(path) -> tuple[dict, list[str]]:
    """key -> curve row of the traces stored, and one line per file left out (damaged; traced
    again under the same name)."""
    rows, damaged = _scan(path, "curve", CURVE_SCHEMA)
    return {r["key"]: r for r in rows}, [f"{f}: {why}" for f, why in damaged]


def stored_lines(path) -> tuple[dict, list[str]]:
    """vertex key -> certification row of the lines stored, and one line per file left out
    (moved into ``traces/_damaged/``: its vertices are certified again, maybe in other
    batches)."""
    rows, damaged = _scan(path, "line", LINE_SCHEMA)
    return ({r["vertex"]: r for r in rows},
            [f"{f}: {why}; moved to {move_aside(f).parent.name}/" for f, why in damaged])


def run_tasks(path: Path, tasks, work, backend, *, kind: str) -> dict:
    """Every task of ``tasks`` (curves: ``kind`` "curve", lines: "line") computed on
    ``backend`` through ``work`` (replaceable for tests) and written as it arrives; returns the
    rows by task key (a lost task becomes rows with status error / timeout)."""
    folder = Path(path) / DIRECTORY
    out = {}
    for task, result in execute(list(tasks), work, backend):
        if isinstance(result, Lost):
            result = (_lost_curve(task, result) if kind == "curve"
                      else lost_lines(task, result.status, result.message))
        rows = [result] if kind == "curve" else result
        write_sealed(folder / f"{kind}-{task.key}.parquet", rows,
                     CURVE_SCHEMA if kind == "curve" else LINE_SCHEMA)
        out[task.key] = result
    return out


def _lost_curve(task: TraceTask, lost: Lost) -> dict:
    return {"key": task.key, "kind": task.kind, "minors": json.dumps(list(task.minors)),
            "start": _start_json(task), "status": lost.status, "error": lost.message,
            "closed": None, "ends": None, "crossings": None, "junctions": None, "path": None,
            "elapsed_s": lost.elapsed}


# -- from the seed lines to the curves --------------------------------------------------------

def seed_starts(plane: Plane, axis: str, index: int, row: dict, span=(0.0, 1.0)) -> list[dict]:
    """The events of the seed family ``row`` (the line ``axis`` = ``index``, from its own
    coordinate ``span[0]`` to ``span[1]``: the whole line by default) that change max_cusps,
    each as a start: kind, 0-based minors, w0 (floats: the certificate's centre, with the
    line's fixed coordinate), its t on the family, its counts; uncertified ones with ``w0``
    None (they cannot start a trace: said)."""
    out = []
    fixed = float(plane.value(axis, index))
    for e in json.loads(row["events"]):
        if e["max_cusps_before"] == e["max_cusps_after"]:
            continue
        start = {"kind": e["kind"], "axis": axis, "index": index, "t": e["t"],
                 "t_lo": e["t_lo"], "t_hi": e["t_hi"], "certified": e["certified"],
                 "max_cusps_before": e["max_cusps_before"],
                 "max_cusps_after": e["max_cusps_after"], "w0": None, "minors": None}
        cert = e.get("certificate")
        if e["certified"] and cert is not None:
            box = [(Fraction(lo) + Fraction(hi)) / 2 for lo, hi in cert["box"].values()]
            own = span[0] + float(box[-1]) * (span[1] - span[0])
            t, u = (own, fixed) if axis == "u" else (fixed, own)
            start["w0"] = [float(v) for v in box[:-1]] + [t, u]
            start["minors"] = [k - 1 for k in cert["minors"]]
        out.append(start)
    return out


def start_of(curve: dict) -> dict:
    """The start of a stored curve, as ``seed_starts`` gives one (for ``covers``)."""
    return json.loads(curve["start"]) | {"kind": curve["kind"]}


def covers(curve: dict, start: dict, tol_t: float = 1e-7, tol_x: float = 1e-6) -> bool:
    """Whether the traced ``curve`` (a stored row, status ok) passes through the seed event
    ``start``: a crossing of the same line, within ``tol_t`` on the line and ``tol_x`` in the
    DV points' (x, y) (floats: the matching of curves to events)."""
    if curve["status"] != "ok" or curve["kind"] != start["kind"] or start["w0"] is None:
        return False
    col = -2 if start["axis"] == "u" else -1
    for c in json.loads(curve["crossings"]):
        if c["axis"] != start["axis"] or c["index"] != start["index"]:
            continue
        w = c["w"]
        if abs(w[col] - start["w0"][col]) < tol_t and _same_points(w, start["w0"], start["kind"],
                                                                   tol_x):
            return True
    return False


def _same_points(w, v, kind: str, tol: float) -> bool:
    if kind == "fold":
        return max(abs(w[0] - v[0]), abs(w[1] - v[1])) < tol
    a = max(abs(w[i] - v[i]) for i in (0, 1, 4, 5))
    b = max(abs(w[i] - v[j]) for i, j in ((0, 4), (1, 5), (4, 0), (5, 1)))
    return min(a, b) < tol


def keep_vertices(crossings: list[dict], spacing: float, seeds: set, finest: int,
                  junctions: list[dict] = ()) -> list[int]:
    """The indices of the crossings a curve keeps as vertices: every crossing of a seed line
    (``seeds``: (axis, index)) or of the frame, and enough others that consecutive vertices are
    at most ``spacing`` apart in each of t and u (the curve's own tracked crossings between
    them being closer).  ``junctions`` (``Junction`` dicts: after, w) are vertices too, kept
    with the crossings on either side of them: at a hairpin the two arms' crossings can be
    close while the curve between them runs down to the apex and back."""
    def far(a, b):
        (t0, u0), (t1, u1) = a[-2:], b[-2:]
        return max(abs(t1 - t0), abs(u1 - u0)) > spacing * (1 + 1e-9)

    # the curve's points in order: ("c", index, w) for crossings, ("j", None, w) for junctions
    seq, pending = [], sorted(junctions, key=lambda j: j["after"])
    for i, c in enumerate(crossings):
        while pending and pending[0]["after"] <= i:
            seq.append(("j", None, pending.pop(0)["w"]))
        seq.append(("c", i, c["w"]))
    seq += [("j", None, j["w"]) for j in pending]
    n = len(crossings)
    kept: list[int] = []
    last = None                 # the last point kept (a crossing or a junction)
    for pos, (what, i, w) in enumerate(seq):
        if what == "j":
            last = w
            continue
        c = crossings[i]
        beside = any(seq[q][0] == "j" for q in (pos - 1, pos + 1) if 0 <= q < len(seq))
        must = (c["axis"], c["index"]) in seeds or c["index"] in (0, finest) or \
            i in (0, n - 1) or beside
        if must or last is None or (pos + 1 < len(seq) and far(last, seq[pos + 1][2])):
            kept.append(i)
            last = w
    return kept


def vertex_chain(key: str, crossings: list[dict], kept: list[int], junctions: list[dict]
                 ) -> list[dict]:
    """A curve's vertices in order along it: the kept crossings (``{"key", "crossing"}``, the
    key ``<curve key>:<index>``) and its junctions (``{"junction"}``: a junction placed after
    ``after`` crossings)."""
    out, pending = [], sorted(junctions, key=lambda j: j["after"])
    for i in kept:
        while pending and pending[0]["after"] <= i:
            out.append({"junction": pending.pop(0)})
        out.append({"key": f"{key}:{i}", "crossing": crossings[i]})
    return out + [{"junction": j} for j in pending]


def nearest_segment(points: list, p) -> tuple[float, int]:
    """(distance, k) of the segment points[k] -> points[k + 1] of a polyline nearest to p
    (inf, -1 for fewer than two points)."""
    best = (math.inf, -1)
    p = (float(p[0]), float(p[1]))
    for k, (a, b) in enumerate(zip(points, points[1:])):
        dx, dy = b[0] - a[0], b[1] - a[1]
        norm = dx * dx + dy * dy
        f = 0.0 if norm == 0 else min(max(((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / norm, 0),
                                      1)
        d = math.hypot(a[0] + f * dx - p[0], a[1] + f * dy - p[1])
        best = min(best, (d, k))
    return best


def junction_starts(curves: list[dict], tol: float) -> list[dict]:
    """The junctions of the swap curves ``curves`` (stored rows, status ok) that no fold curve
    among them passes within ``tol`` of (its path, unit coordinates), each as the start of its
    fold curve: minors (the minor of the DV point at its fold) and w0 = (X, b, b3x, t, u)."""
    folds = [json.loads(c["path"]) for c in curves if c["kind"] == "fold"]
    out = []
    for c in curves:
        if c["kind"] != "swap":
            continue
        own = json.loads(c["minors"])
        for j in json.loads(c.get("junctions") or "[]"):
            w = j["w"]
            if any(nearest_segment(p, w[-2:])[0] <= tol for p in folds):
                continue
            a = 4 * j["point"]
            out.append({"minors": (j.get("minors", own)[j["point"]],),
                        "w0": tuple(w[a:a + 4]) + tuple(w[8:12])})
    return out
