"""A swap curve that touches a fold curve (a junction: one of the swap's DV points dies at the
fold, and the swap's curve turns back along the fold's instead of crossing it).

Stand-ins with known planes, in unit coordinates (t, u) = ((A2x - 5) / 3, (A3y - 4) / 2), each
curve given by an implicit equation f(t, u) = 0 (its crossings found by bisection, the
stand-in's "exact" values) and a dense polyline (the stand-in's trace):

* ``HAIRPIN``: the fold curve is the line u = A + C t, the swap curve the parabola
  u = A + C t + K (t - T0)^2 above it, tangent to it at t = T0.  Below the fold 8 cusps; inside
  the parabola 12; between the two, 10 left of the apex and 6 right of it: two faces that meet
  only at the apex.  The polylines of the two curves are chords through their lattice
  crossings, so unless both pass through the apex the two faces join there and one count is
  painted over both.
* ``ISLAND``: the fold curve is a small circle (8 inside) that crosses no seed line, touched from
  above by a swap parabola (12 inside it, 10 elsewhere): no seed family sees the circle, the
  swap's junction does.

The seed families, traces, certificates and analyses run through the real engine: what is
checked is the drawing.
"""
import functools
import json
import math
from fractions import Fraction

import explore
from explore.engine.evaluate import evaluate
from explore.map.query import parse_point, query
from explore.map.run import run_map
from explore.map.spec import load_map
from map_standins import analysis, map_study, unit

A, C, K, T0 = 0.33, 0.05, 3.0, 0.47
CENTRE, R = (0.4, 0.35), 0.05


class Scene:
    """Curves (id -> kind, implicit f, dense polyline from a start, closed), the count, and the
    junctions (the swap curve's apex: its id, and the point)."""

    def __init__(self, curves, count, apex):
        self.curves, self.count, self.apex = curves, count, apex

    def roots(self, k, axis, value, lo=-0.5, hi=1.5, n=4000):
        """The own coordinates where curve k crosses the line ``axis`` = ``value``."""
        f = self.curves[k][1]
        at = (lambda s: f(value, s)) if axis == "t" else (lambda s: f(s, value))
        xs = [lo + (hi - lo) * i / n for i in range(n + 1)]
        out = []
        for a, b in zip(xs, xs[1:]):
            fa, fb = at(a), at(b)
            if fa == 0:
                out.append(a)
            elif fa * fb < 0:
                for _ in range(60):
                    m = (a + b) / 2
                    if (at(m) < 0) == (fa < 0):
                        a = m
                    else:
                        b = m
                out.append((a + b) / 2)
        return out


def _line(t):
    return A + C * t


HAIRPIN = Scene(
    {1: ("fold", lambda t, u: u - _line(t), lambda start: [(-0.01 + 1.02 * i / 20000,
                                                            _line(-0.01 + 1.02 * i / 20000))
                                                           for i in range(20001)], False),
     2: ("swap", lambda t, u: u - _line(t) - K * (t - T0) ** 2,
         lambda start: [(x, _line(x) + K * (x - T0) ** 2)
                        for x in (-0.01 + 1.02 * i / 20000 for i in range(20001))], False)},
    lambda t, u: 8 if u < _line(t) else 12 if u > _line(t) + K * (t - T0) ** 2
    else 10 if t < T0 else 6,
    (2, (T0, _line(T0))))


def _circle(start):
    a, b = CENTRE
    th0 = math.atan2(start[1] - b, start[0] - a)
    return [(a + R * math.cos(th0 + 2 * math.pi * i / 20000),
             b + R * math.sin(th0 + 2 * math.pi * i / 20000)) for i in range(20001)]


TOP = (CENTRE[0], CENTRE[1] + R)
ISLAND = Scene(
    {1: ("fold", lambda t, u: (t - CENTRE[0]) ** 2 + (u - CENTRE[1]) ** 2 - R ** 2, _circle,
         True),
     2: ("swap", lambda t, u: u - TOP[1] - K * (t - TOP[0]) ** 2,
         lambda start: [(x, TOP[1] + K * (x - TOP[0]) ** 2)
                        for x in (-0.01 + 1.02 * i / 20000 for i in range(20001))], False)},
    lambda t, u: 8 if math.hypot(t - CENTRE[0], u - CENTRE[1]) < R
    else 12 if u > TOP[1] + K * (t - TOP[0]) ** 2 else 10,
    (2, TOP))


# the handover: a fold line F, a swap line S crossing it (above F: 12 left of S, 10 right of
# it; below F: 10), and a swap line X from just below F that meets S at u ~ 0.36: between F, X
# and S a wedge of 10.  On every seed line X changes no count, so no seed event starts it.
def _f(t):
    return 0.3 + 0.02 * t


def _s(u):                       # S: t = 0.55 + 0.3 (u - 0.3)
    return 0.55 + 0.3 * (u - 0.3)


X0, SLOPE = (0.52, _f(0.52) - 0.002), 1.033


def _x(t):                       # X: u = X0_u + SLOPE (t - X0_t), from X0 to the frame
    return X0[1] + SLOPE * (t - X0[0])


def _handover_count(t, u):
    if u < _f(t) or t > _s(u):
        return 10
    return 10 if u < _x(t) else 12


def _dense(fn, lo, hi, by="t"):
    xs = [lo + (hi - lo) * i / 20000 for i in range(20001)]
    return lambda start: [(x, fn(x)) if by == "t" else (fn(x), x) for x in xs]


HANDOVER = Scene(
    {1: ("fold", lambda t, u: u - _f(t), _dense(_f, -0.01, 1.01), False),
     2: ("swap", lambda t, u: t - _s(u), _dense(_s, -0.01, 1.01, by="u"), False),
     # X's dense polyline starts at X0 (below F): only the part from X0 on exists
     3: ("swap", lambda t, u: (u - _x(t)) if t >= X0[0] else 1.0,
         _dense(_x, X0[0], 1.01), False)},
    _handover_count, (None, None))


def _unknowns(k, kind, t, u):
    """A curve's floats as the real tracer stores them: (X_i, X_j, b, b3x, t, u) for a swap,
    (X, b, b3x, t, u) for a fold; the first of them the curve's id (the stand-in's label)."""
    return ([float(k), 0, 0, 0, float(k), 0, 0, 0, 0, 0, t, u] if kind == "swap"
            else [float(k), 0, 0, 0, 0, 0, t, u])


def fake_seed(scene, task):
    """A seed line's family: its crossings of the curves, certified, the counts between."""
    p, q = unit(dict(task.start)), unit(dict(task.end))
    axis, value, start, span = (("t", p[0], p[1], q[1] - p[1]) if p[0] == q[0]
                                else ("u", p[1], p[0], q[0] - p[0]))
    cuts = sorted(((r - start) / span, k) for k in scene.curves
                  for r in scene.roots(k, axis, value) if 0 < (r - start) / span < 1)
    ts = [0.0] + [s for s, _ in cuts] + [1.0]
    at = (lambda s: (value, start + s * span)) if axis == "t" else (
        lambda s: (start + s * span, value))
    counts = [scene.count(*at((a + b) / 2)) for a, b in zip(ts, ts[1:])]
    events = []
    for n, (s, k) in enumerate(cuts):
        kind = scene.curves[k][0]
        lo, hi = Fraction(s) - Fraction(1, 2 ** 50), Fraction(s) + Fraction(1, 2 ** 50)
        names = (("x", "y", "c", "s", "b", "b3x") if kind == "fold" else
                 ("x_i", "y_i", "c_i", "s_i", "x_j", "y_j", "c_j", "s_j", "b", "b3x"))
        box = {v: [str(x), str(x)] for v, x in zip(names, _unknowns(k, kind, 0, 0))}
        box["t"] = [str(lo), str(hi)]
        events.append({"kind": kind, "t": s, "t_lo": str(lo), "t_hi": str(hi),
                       "certified": True, "max_cusps_before": counts[n],
                       "max_cusps_after": counts[n + 1],
                       "certificate": {"kind": kind, "minors": [1] * (1 if kind == "fold"
                                                                      else 2), "box": box}})
    segments = [{"t_lo": str(Fraction(a)), "t_hi": str(Fraction(b)), "max_cusps": c,
                 "counts_by": "arithmetic"} for a, b, c in zip(ts, ts[1:], counts)]
    return task.row("ok", None, {"events": events, "segments": segments,
                                 "n_events": len(events), "n_certified": len(events),
                                 "max_cusps_from": counts[0], "max_cusps_to": counts[-1],
                                 "max_cusps_min": min(counts), "max_cusps_max": max(counts)},
                    0.0)


def fake_trace(scene, task, junctions=True, certified=True):
    """A curve as its dense polyline from the start (past the frame at both ends for an open
    one, as a real trace's last steps), its lattice crossings in order and, for the swap, the
    apex as a junction after the crossings before it (with a stand-in certificate: a box of
    2^-60 around it, or none)."""
    k = round(task.w0[0])
    if task.start is None:          # a fold started at a junction: w0 holds the swap's label
        k = next(i for i, c in scene.curves.items() if c[0] == task.kind)
    kind, _, dense, closed = scene.curves[k]
    pts = dense(task.w0[-2:])
    lines = {"t": task.plane.lines("t"), "u": task.plane.lines("u")}
    cross, joins = [], []
    for p, q in zip(pts, pts[1:]):
        met = []
        for axis, col in (("t", 0), ("u", 1)):
            for i, v in lines[axis]:
                if (p[col] < v <= q[col]) or (q[col] <= v < p[col]):
                    f = (v - p[col]) / (q[col] - p[col])
                    tu = (p[0] + f * (q[0] - p[0]), p[1] + f * (q[1] - p[1]))
                    tu = (v, tu[1]) if axis == "t" else (tu[0], v)
                    if 0 <= tu[0] <= 1 and 0 <= tu[1] <= 1:
                        met.append((f, {"axis": axis, "index": i,
                                        "w": _unknowns(k, kind, *tu)}))
        cross += [c for _, c in sorted(met, key=lambda fc: fc[0])]
        apex_k, apex = scene.apex
        if k == apex_k and junctions and p[0] < apex[0] <= q[0]:
            r = Fraction(1, 2 ** 60)
            box = {"t": [str(Fraction(apex[0]) - r), str(Fraction(apex[0]) + r)],
                   "u": [str(Fraction(apex[1]) - r), str(Fraction(apex[1]) + r)]}
            joins.append({"after": len(cross), "point": 0, "w": _unknowns(k, kind, *apex),
                          "certificate": {"kind": "junction", "box": box, "stand-in": True}
                          if certified else None})
    inside = [p for p in pts if -0.02 <= p[0] <= 1.02 and -0.02 <= p[1] <= 1.02]
    return {"key": task.key, "status": "ok", "error": None, "kind": task.kind,
            "minors": json.dumps(list(task.minors)),
            "start": json.dumps({"axis": None if task.start is None else task.start[0],
                                 "index": None if task.start is None else task.start[1],
                                 "w0": list(task.w0)}),
            "closed": closed, "ends": json.dumps(["closed"] * 2 if closed else ["frame"] * 2),
            "crossings": json.dumps(cross), "junctions": json.dumps(joins),
            "path": json.dumps(inside[::50] + inside[-1:]), "elapsed_s": 0.0}


def fake_certify(scene, batch):
    """The crossing of the vertex's curve with its line, in a tiny enclosure."""
    return [r for task in batch.lines for r in _fake_line(scene, task)]


def _fake_line(scene, task):
    value = float(task.plane.value(task.axis, task.index))
    out = []
    for vkey, kind, minors, w in task.vertices:
        own = w[-2] if task.axis == "u" else w[-1]
        exact = Fraction(min(scene.roots(round(w[0]), task.axis, value),
                             key=lambda r: abs(r - own)))
        out.append({"vertex": vkey, "axis": task.axis, "index": task.index, "status": "ok",
                    "error": None, "certified": True, "lo": str(exact - Fraction(1, 2 ** 60)),
                    "hi": str(exact + Fraction(1, 2 ** 60)),
                    "certificate": json.dumps({"stand-in": True})})
    return out


def draw(tmp_path, scene, junctions=True, certified=True):
    tmp_path.mkdir(parents=True, exist_ok=True)
    spec = tmp_path / "junction.toml"
    spec.write_text(map_study("junction", 16))
    p = functools.partial
    report = run_map(spec, results=tmp_path / "results", progress=False,
                     echo=lambda line: None,
                     _evaluate=p(evaluate, work=analysis(scene.count)),
                     _edge_work=p(fake_seed, scene),
                     _trace_work=p(fake_trace, scene, junctions=junctions,
                                   certified=certified),
                     _certify_work=p(fake_certify, scene))
    return load_map(spec), report


def at(report, m, t, u):
    point = parse_point(f"A2x={5 + 3 * t:.6f},A3y={4 + 2 * u:.6f}", m)
    return query(report.path, m, point)["max_cusps"]


def junction_rows(report):
    v = explore.load_boundaries(report.path)
    assert (v["certified"] | v["certified_by"].str.startswith("junction")).all()
    return v[v["certified_by"].str.startswith("junction")]


def test_the_faces_either_side_of_a_junction_stay_apart(tmp_path):
    m, report = draw(tmp_path, HAIRPIN)
    d = report.drawn
    assert d.seed_failed == 0 and d.uncovered == 0 and d.curves == 2
    assert d.disagree == 0
    regions = explore.load_regions(report.path)
    assert sorted(regions["max_cusps"]) == [6, 8, 10, 12] and regions["agrees"].all()
    # just above the fold, either side of the apex, and near it where the faces would join
    for t, above in ((T0 - 0.08, 0.004), (T0 + 0.08, 0.004), (T0 - 0.02, 0.0005),
                     (T0 + 0.02, 0.0005)):
        u = _line(t) + above
        assert at(report, m, t, u) == HAIRPIN.count(t, u) == (10 if t < T0 else 6)
    # the junction is a vertex of both curves, at the apex, certified by its box there
    joins = junction_rows(report)
    assert sorted(joins["kind"]) == ["fold", "swap"] and joins["certified"].all()
    for r in joins.to_dict("records"):
        x, y = Fraction(5) + 3 * Fraction(T0), Fraction(4) + 2 * Fraction(_line(T0))
        assert Fraction(r["x_lo"]) < x < Fraction(r["x_hi"]) and Fraction(r["x_hi"]) - \
            Fraction(r["x_lo"]) == Fraction(6, 2 ** 60)
        assert Fraction(r["y_lo"]) < y < Fraction(r["y_hi"])
        assert "Krawczyk certificate" in r["certified_by"]
    # ``explore verify``'s check steps across every certified lattice vertex, never across a
    # junction (a point of two curves); the scene's floats cannot decide its 1e-12 steps, so
    # only where it looks is checked here
    from explore.reports.reverify import check_drawn
    vertices = explore.load_boundaries(report.path)
    lattice = int((vertices["certified"] & ~vertices["certified_by"].str.startswith(
        "junction") & vertices["max_cusps_a"].notna() & vertices["max_cusps_b"].notna()).sum())
    looked = []
    _, n = check_drawn(m, explore.load(report.path), regions, vertices, sample=10 ** 6,
                       analyse=lambda g: looked.append(unit({"A2x": g.A2x, "A3y": g.A3y})) or 0)
    assert n == len(looked) == len(regions) + 2 * lattice
    assert min(math.dist(p, (T0, _line(T0))) for p in looked) > 1e-3


def test_without_the_junction_the_faces_join(tmp_path):
    """The same plane traced without junctions (as before they were found): the 10 and the 6
    faces join through the gap between the chords at the apex, and the map says it disagrees
    with a seed line."""
    m, report = draw(tmp_path, HAIRPIN, junctions=False)
    assert report.drawn.disagree >= 1
    assert sorted(explore.load_regions(report.path)["max_cusps"]) != [6, 8, 10, 12]


def test_a_fold_curve_no_seed_line_crosses_is_traced_from_a_junction(tmp_path):
    """The island: no seed family has an event on the circle, the swap's junction starts its
    trace; the island is a region of its own with its count, and the junction a vertex of
    both curves (here without a certificate: its rows say so)."""
    m, report = draw(tmp_path, ISLAND, certified=False)
    assert report.drawn.curves == 2 and report.drawn.disagree == 0
    assert at(report, m, *CENTRE) == 8
    assert at(report, m, CENTRE[0], CENTRE[1] - R - 0.02) == 10
    assert at(report, m, CENTRE[0], TOP[1] + 0.02) == 12
    assert sorted(explore.load_regions(report.path)["max_cusps"]) == [8, 10, 12]
    # junctions without a certificate: said, their enclosure the float point itself
    joins = junction_rows(report)
    assert sorted(joins["kind"]) == ["fold", "swap"] and not joins["certified"].any()
    assert joins["certified_by"].str.contains("not certified").all()
    assert (joins["x_lo"] == joins["x_hi"]).all() and (joins["y_lo"] == joins["y_hi"]).all()
    # without the junction, the island is not seen (a region that crosses no seed line)
    m, report = draw(tmp_path / "without", ISLAND, junctions=False)
    assert report.drawn.curves == 1 and at(report, m, *CENTRE) == 10


def test_a_curve_that_takes_the_change_over_off_the_seed_lines_is_found(tmp_path, monkeypatch):
    """The handover: S changes the count above F but not below, and X takes the change over
    between F and their meeting, changing no count on any seed line.  The map checks the places
    where a traced curve starts or stops changing the count with families on the lattice lines
    there: the check on the line just above F finds X's event, X is traced, and the wedge is a
    region of its own.  Without the checks the wedge is painted 12."""
    m, report = draw(tmp_path, HANDOVER)
    d = report.drawn
    assert d.checks > 0 and d.found >= 1 and d.curves == 3 and d.disagree == 0
    t, u = 0.55, 0.325
    assert HANDOVER.count(t, u) == 10 and at(report, m, t, u) == 10
    assert at(report, m, 0.45, 0.33) == 12 and at(report, m, 0.7, 0.4) == 10
    monkeypatch.setattr("explore.map.drawn.CHECK_ROUNDS", 0)
    m, report = draw(tmp_path / "unchecked", HANDOVER)
    assert report.drawn.checks == 0 and report.drawn.curves == 2
    assert at(report, m, t, u) == 12
