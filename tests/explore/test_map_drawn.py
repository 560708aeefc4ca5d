"""explore map drawn from its boundaries (method "boundaries"): seed lines, traced curves,
certified vertices, regions, queries, resume and damage.

The analyses, seed families, traces and certificates are stand-ins with known boundaries, in
the plane's unit coordinates (t, u) = ((A2x - 5) / 3, (A3y - 4) / 2): a disc (+2), a band
thinner than the seed spacing crossing the lines obliquely (+4), an island that crosses one
seed line (+2) and a smaller one that crosses none (+2, which the map cannot see: its
documented limit).  They run through the real engine, sandbox and stores, so what is checked
is the drawing: which curves are traced, the vertices, the regions and their counts, the
checks against the seed lines, and the files.  The real map is in the slow suite.
"""
import functools
import json
import math
import random
from dataclasses import replace
from fractions import Fraction
from pathlib import Path

import pytest

import explore
from explore.engine.evaluate import evaluate
from explore.map.curves import Plane
from explore.map.drawn import seed_tasks
from explore.map.query import MapNotDrawn, parse_point, query
from explore.map.run import run_map
from explore.map.spec import load_map
from map_standins import analysis, map_study, unit


# the stand-in's curves: circles (centre, radius) and lines u = a t + b
CIRCLES = {1: ((0.5, 0.5), 0.3), 3: ((0.15, 0.78), 0.04), 4: ((0.4, 0.1), 0.03)}
LINES = {2: (0.6, 0.1), 5: (0.6, 0.12)}           # the band between them


def count(t, u) -> int:
    disc = math.hypot(t - 0.5, u - 0.5) < 0.3
    band = 0.6 * t + 0.1 < u < 0.6 * t + 0.12
    islands = sum(math.hypot(t - c[0], u - c[1]) < r for k, (c, r) in CIRCLES.items() if k > 2)
    return 8 + 2 * disc + 4 * band + 2 * islands


def distance_to_curve(k, t, u) -> float:
    if k in CIRCLES:
        (a, b), r = CIRCLES[k]
        return abs(math.hypot(t - a, u - b) - r)
    a, b = LINES[k]
    return abs(u - a * t - b) / math.hypot(a, 1)


def crossings_of_segment(p, q):
    """(s, curve) where the segment p -> q (unit coordinates) crosses a curve, s in (0, 1)."""
    out = []
    d = (q[0] - p[0], q[1] - p[1])
    for k, ((a, b), r) in CIRCLES.items():
        fx, fy = p[0] - a, p[1] - b
        A, B, C = d[0] ** 2 + d[1] ** 2, 2 * (fx * d[0] + fy * d[1]), fx * fx + fy * fy - r * r
        disc = B * B - 4 * A * C
        if disc > 0:
            out += [((-B + sg * math.sqrt(disc)) / (2 * A), k) for sg in (-1, 1)]
    for k, (a, b) in LINES.items():
        den = d[1] - a * d[0]
        if den:
            out.append(((a * p[0] + b - p[1]) / den, k))
    return sorted((s, k) for s, k in out if 0 < s < 1)


def _w(k, t, u):
    return [float(k), 0, 0, 0, float(k), 0, 0, 0, 0, 0, t, u]


def fake_seed(task):
    """The stand-in family of a seed line: its crossings of the curves, certified, the counts
    between them."""
    p, q = unit(dict(task.start)), unit(dict(task.end))
    at = lambda s: (p[0] + s * (q[0] - p[0]), p[1] + s * (q[1] - p[1]))  # noqa: E731
    cuts = crossings_of_segment(p, q)
    ts = [0.0] + [s for s, _ in cuts] + [1.0]
    counts = [count(*at((a + b) / 2)) for a, b in zip(ts, ts[1:])]
    events = []
    for n, (s, k) in enumerate(cuts):
        lo, hi = Fraction(s) - Fraction(1, 2 ** 50), Fraction(s) + Fraction(1, 2 ** 50)
        names = ("x_i", "y_i", "c_i", "s_i", "x_j", "y_j", "c_j", "s_j", "b", "b3x")
        box = {v: [str(x), str(x)] for v, x in zip(names, _w(k, 0, 0)[:10])}
        box["t"] = [str(lo), str(hi)]
        events.append({"kind": "swap", "t": s, "t_lo": str(lo), "t_hi": str(hi),
                       "certified": True, "max_cusps_before": counts[n],
                       "max_cusps_after": counts[n + 1],
                       "certificate": {"kind": "swap", "minors": [1, 1], "box": box}})
    segments = [{"t_lo": str(Fraction(a)), "t_hi": str(Fraction(b)), "max_cusps": c,
                 "counts_by": "arithmetic"} for a, b, c in zip(ts, ts[1:], counts)]
    return task.row("ok", None, {"events": events, "segments": segments,
                                 "n_events": len(events), "n_certified": len(events),
                                 "max_cusps_from": counts[0], "max_cusps_to": counts[-1],
                                 "max_cusps_min": min(counts), "max_cusps_max": max(counts)},
                    0.0)


def _polyline(k, start):
    """The curve k as a dense polyline through ``start``, in order, a little past the frame at
    both ends (as a real trace's last steps); closed circles return to their start."""
    if k in CIRCLES:
        (a, b), r = CIRCLES[k]
        th0 = math.atan2(start[1] - b, start[0] - a)
        pts = [(a + r * math.cos(th0 + 2 * math.pi * i / 20000),
                b + r * math.sin(th0 + 2 * math.pi * i / 20000)) for i in range(20001)]
        return pts, True
    a, b = LINES[k]
    return [(t, a * t + b) for t in (-0.01 + 1.02 * i / 20000 for i in range(20001))], False


def crossed(lines, a, b):
    """The lattice lines (index, value) met going from a to b (a excluded, b included)."""
    return [(i, v) for i, v in lines if (a < v <= b) or (b <= v < a)]


def fake_trace(task):
    """The stand-in trace: the curve of the start's id, its crossings of the lattice lines."""
    k = round(task.w0[0])
    pts, closed = _polyline(k, task.w0[-2:])
    cross = [{"axis": task.start[0], "index": task.start[1],
              "w": _w(k, *task.w0[-2:])}] if closed else []
    lines = {"t": task.plane.lines("t"), "u": task.plane.lines("u")}
    for p, q in zip(pts, pts[1:]):
        met = []
        for axis, col in (("t", 0), ("u", 1)):
            for i, v in crossed(lines[axis], p[col], q[col]):
                f = (v - p[col]) / (q[col] - p[col])
                tu = (p[0] + f * (q[0] - p[0]), p[1] + f * (q[1] - p[1]))
                tu = (v, tu[1]) if axis == "t" else (tu[0], v)
                if 0 <= tu[0] <= 1 and 0 <= tu[1] <= 1:
                    met.append((f, {"axis": axis, "index": i, "w": _w(k, *tu)}))
        cross += [c for _, c in sorted(met, key=lambda fc: fc[0])]
    if closed:
        cross = cross[:-1] if cross[-1]["index"] == task.start[1] else cross
    inside = [p for p in pts if -0.02 <= p[0] <= 1.02]
    return {"key": task.key, "status": "ok", "error": None, "kind": task.kind,
            "minors": json.dumps(list(task.minors)),
            "start": json.dumps({"axis": task.start[0], "index": task.start[1],
                                 "w0": list(task.w0)}),
            "closed": closed, "ends": json.dumps(["closed"] * 2 if closed else ["frame"] * 2),
            "crossings": json.dumps(cross), "path": json.dumps(inside[::50] + inside[-1:]),
            "elapsed_s": 0.0}


def fake_certify(batch):
    """The stand-in certificate: the exact crossing of the vertex's curve with its line."""
    return [r for task in batch.lines for r in _fake_line(task)]


def _fake_line(task):
    value = float(task.plane.value(task.axis, task.index))
    out = []
    for vkey, kind, minors, w in task.vertices:
        k = round(w[0])
        own = w[-2] if task.axis == "u" else w[-1]
        big = 10.0
        p, q = ((-big, value), (big, value)) if task.axis == "u" else ((value, -big), (value, big))
        hits = [p[0] + s * (q[0] - p[0]) if task.axis == "u" else p[1] + s * (q[1] - p[1])
                for s, c in crossings_of_segment(p, q) if c == k]
        exact = Fraction(min(hits, key=lambda h: abs(h - own)))
        out.append({"vertex": vkey, "axis": task.axis, "index": task.index, "status": "ok",
                    "error": None, "certified": True,
                    "lo": str(exact - Fraction(1, 2 ** 60)), "hi": str(exact + Fraction(1, 2 ** 60)),
                    "certificate": json.dumps({"stand-in": True})})
    return out


def failing(task):
    raise AssertionError(f"{task} computed again")


def run(spec, results, **kw):
    work = functools.partial(evaluate, work=analysis(count))
    kw = {"_edge_work": fake_seed, "_trace_work": fake_trace, "_certify_work": fake_certify,
          "echo": lambda line: None, **kw}
    return run_map(spec, results=results, progress=False, _evaluate=work, **kw)


@pytest.fixture(scope="module")
def drawn(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("drawn")
    spec = tmp / "drawn.toml"
    spec.write_text(map_study("drawn", 32))
    return spec, run(spec, tmp / "results")


def test_the_curves_are_the_true_ones_and_every_vertex_is_certified(drawn):
    spec, report = drawn
    assert report.drawn.seed_failed == 0 and report.drawn.uncovered == 0
    v = explore.load_boundaries(report.path)
    assert len(v) == report.drawn.vertices == report.drawn.certified > 0
    m = load_map(spec)
    plane = Plane.of(m)
    for r in v.to_dict("records"):
        t, u = ((Fraction(r["x"]) - 5) / 3, (Fraction(r["y"]) - 4) / 2)
        assert min(distance_to_curve(k, float(t), float(u)) for k in (1, 2, 3, 5)) < 1e-12
        # the enclosure is on a lattice line: one of its coordinates is a lattice value
        assert r["x_lo"] == r["x_hi"] or r["y_lo"] == r["y_hi"]
    # the disc, the band's two lines and the island that crosses a seed line: 4 curves (the
    # smaller island crosses none and is not traced)
    assert report.drawn.curves == 4
    # consecutive vertices of a curve at most 1/finest apart in each unit coordinate
    for _, part in v.groupby("curve"):
        tu = [((Fraction(a) - 5) / 3, (Fraction(b) - 4) / 2)
              for a, b in part.sort_values("seq")[["x", "y"]].itertuples(index=False)]
        gaps = [max(abs(p[0] - q[0]), abs(p[1] - q[1])) for p, q in zip(tu, tu[1:])]
        assert max(gaps) <= Fraction(1, 32) * Fraction(1001, 1000)
    del plane


def test_the_regions_have_the_right_counts_away_from_the_curves(drawn):
    spec, report = drawn
    m = load_map(spec)
    regions = explore.load_regions(report.path)
    assert len(regions) == report.drawn.regions and regions["agrees"].all()
    assert set(regions["status"]) == {"ok"}
    rng = random.Random(7)
    checked = 0
    for _ in range(300):
        t, u = rng.random(), rng.random()
        # the polylines are chords of the circles: within their sagitta of a curve, skip
        if min(distance_to_curve(k, t, u) for k in (1, 2, 3, 5)) < 2e-3 or \
                distance_to_curve(4, t, u) < 2e-3:
            continue
        point = {"A2x": Fraction(5) + 3 * Fraction(t), "A3y": Fraction(4) + 2 * Fraction(u)}
        answer = query(report.path, m, point)
        truth = count(t, u)
        if math.hypot(t - 0.4, u - 0.1) < 0.03:
            truth -= 2        # the island that crosses no seed line: missed, as documented
        if answer["max_cusps"] is None:
            # no count only near a curve: within the polyline's stated tolerance there, and a
            # true curve that close (the polylines are chords of the circles)
            assert answer["how"].startswith("near a boundary"), answer
            assert answer["distance_to_curve"] <= answer["curve_tolerance"]
            assert min(distance_to_curve(k, t, u) for k in (1, 2, 3, 5)) <= \
                2 * answer["curve_tolerance"]
            continue
        assert answer["max_cusps"] == truth, (t, u, answer)
        checked += 1
    assert checked > 200
    # the thin band (+4) and the island on one seed line (+2) are regions of their own
    band = query(report.path, m, parse_point("A2x=6.5,A3y=4.82", m))   # t 0.5, u 0.41
    assert band["max_cusps"] == 14 and band["thin"]
    island = query(report.path, m, parse_point("A2x=5.45,A3y=5.56", m))
    assert island["max_cusps"] == 10
    # the island that crosses no seed line is not seen (the documented limit)
    assert query(report.path, m, parse_point("A2x=6.2,A3y=4.2", m))["max_cusps"] == 8


def test_a_resumed_map_computes_nothing_again(drawn, tmp_path):
    spec, report = drawn
    before = explore.load_regions(report.path)
    again = run(spec, report.path.parent, _edge_work=failing, _trace_work=failing,
                _certify_work=failing)
    assert again.computed == 0
    assert explore.load_regions(report.path).equals(before)


def test_tubes_run_every_seed_family_again_and_say_which_lines_lack_the_order(drawn, tmp_path):
    """The same map with ``[map] tubes = true``, in a copy of its directory: every seed family
    runs again, with tubes (a family's row with tubes is another row: its family_id differs),
    and nothing else does (the analyses, traces and certificates are the same).  The stand-in
    family proves the order on every segment except on the line t = 1/2; the run counts the
    other lines and names that one."""
    import shutil
    spec, report = drawn
    copy = tmp_path / "r"
    shutil.copytree(report.path, copy / report.path.name, ignore=shutil.ignore_patterns("_lock"))
    tubes_spec = tmp_path / "drawn.toml"
    tubes_spec.write_text(map_study("drawn", 32, extra="tubes = true"))
    m = load_map(tubes_spec)
    assert m.tubes and not load_map(spec).tubes

    def seed_with_tubes(task):
        assert task.tubes
        row = fake_seed(task)
        middle = unit(dict(task.start))[0] == unit(dict(task.end))[0] == 0.5
        row["segments"] = json.dumps([{**s, "order_certified": not middle}
                                      for s in json.loads(row["segments"])])
        return row

    work = functools.partial(evaluate, work=analysis(count))
    again = run_map(tubes_spec, results=copy, progress=False, echo=lambda line: None,
                    _evaluate=work, _edge_work=seed_with_tubes, _trace_work=failing,
                    _certify_work=failing)
    assert again.computed == 0
    lines = report.drawn.seed_lines
    segments = {k: len(json.loads(r["segments"])) for k, r in
                ((k, fake_seed(t)) for k, t in seed_tasks(m))}
    middle = sum(n for (axis, k), n in segments.items() if axis == "t" and k == 16)
    assert again.drawn.seed_segments == sum(segments.values()) > middle > 0
    assert again.drawn.seed_ordered == again.drawn.seed_segments - middle
    assert again.drawn.regions == report.drawn.regions
    assert (f"order certified on {again.drawn.seed_ordered} of their "
            f"{again.drawn.seed_segments} segments") in again.drawn.line()
    (note,) = [n for n in again.drawn.notes if "order" in n]
    assert note.startswith(f"seed line t=16/32 (A2x = 6.5): the order of the DV points not "
                           f"certified on "
                           f"{middle} of its {middle} segments")
    families = list((copy / report.path.name / "families").glob("family-*.parquet"))
    assert len(families) == 2 * lines
    assert "order certified" not in report.drawn.line()


def test_tubes_are_true_or_false_and_need_families(tmp_path):
    spec = tmp_path / "m.toml"
    spec.write_text(map_study("m", 32, extra='tubes = "yes"'))
    with pytest.raises(explore.StudySpecError, match=r"^map.tubes: true or false, got 'yes'"):
        load_map(spec)
    spec.write_text(map_study("m", 32, extra='method = "quadtree"\ntubes = true'))
    with pytest.raises(explore.StudySpecError, match=r"^map.tubes: a quadtree map runs "
                                                     r"families only with events = true"):
        load_map(spec)
    spec.write_text(map_study("m", 32, extra='method = "quadtree"\nevents = true\ntubes = true'))
    assert load_map(spec).tubes


def test_a_damaged_regions_file_is_said_and_written_again(drawn, tmp_path):
    import shutil
    spec, report = drawn
    copy = tmp_path / "r"
    shutil.copytree(report.path, copy / report.path.name, ignore=shutil.ignore_patterns("_lock"))
    target = copy / report.path.name / "regions" / "part-0.parquet"
    target.write_bytes(target.read_bytes()[:200])
    with pytest.warns(explore.dataset.store.DatasetWarning, match="left out"):
        assert explore.load_regions(copy / report.path.name).empty
    lines = []
    run(spec, copy, _edge_work=failing, _trace_work=failing, _certify_work=failing,
        echo=lines.append)
    assert any("regions" in line and "moved to _damaged" in line for line in lines)
    assert explore.load_regions(copy / report.path.name).equals(
        explore.load_regions(report.path))


def test_damaged_traces_are_said_and_computed_again(drawn, tmp_path):
    """Hostile files in traces/: a truncated curve, a curve with an edited value (its digest
    no longer matches) and garbage under a line file's name are each said in one line, left
    out and computed again; the regions and vertices come out as before."""
    import shutil
    spec, report = drawn
    copy = tmp_path / "r"
    shutil.copytree(report.path, copy / report.path.name, ignore=shutil.ignore_patterns("_lock"))
    traces = copy / report.path.name / "traces"
    curve_a, curve_b = sorted(traces.glob("curve-*.parquet"))[:2]
    line = sorted(traces.glob("line-*.parquet"))[0]
    curve_a.write_bytes(curve_a.read_bytes()[:300])
    import pyarrow as pa
    import pyarrow.parquet as pq
    table = pq.read_table(curve_b)
    edited = table.set_column(table.schema.get_field_index("closed"), "closed",
                              pa.array([not v for v in table.column("closed").to_pylist()]))
    pq.write_table(edited, curve_b)
    line.write_bytes(b"not a parquet file")
    lines = []
    run(spec, copy, _edge_work=failing, echo=lines.append)
    said = [x for x in lines if "left out" in x]
    assert len(said) == 3, lines
    assert any(curve_a.name in x for x in said) and any(curve_b.name in x for x in said)
    assert any(line.name in x for x in said)
    # computed again (in the sandbox's children) and written whole: the files read sealed
    from explore.map.curves import CURVE_SCHEMA
    from explore.dataset.sealed import read_sealed
    for f, schema in ((curve_a, CURVE_SCHEMA), (curve_b, CURVE_SCHEMA)):
        assert read_sealed(f, schema)
    # the garbage is moved aside (not said again), the vertices certified in new batches
    assert (traces / "_damaged" / line.name).read_bytes() == b"not a parquet file"
    assert not line.exists()
    again = []
    run(spec, copy, _edge_work=failing, _trace_work=failing, _certify_work=failing,
        echo=again.append)
    assert not [x for x in again if "left out" in x], again
    assert explore.load_regions(copy / report.path.name).drop(columns="elapsed_s",
                                                             errors="ignore").equals(
        explore.load_regions(report.path).drop(columns="elapsed_s", errors="ignore"))
    assert explore.load_boundaries(copy / report.path.name).equals(
        explore.load_boundaries(report.path))


def test_a_drawn_map_on_a_dask_cluster_is_the_same_map(drawn, tmp_path):
    """A local dask cluster (a scheduler and 2 worker processes) runs the seed families, the
    traces and the certificates: the same vertices and regions as the default backend."""
    distributed = pytest.importorskip("dask.distributed")
    spec, report = drawn
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        again = run(spec, tmp_path / "dask", scheduler=cluster.scheduler_address, workers=2)
    assert again.drawn.regions == report.drawn.regions
    assert explore.load_boundaries(again.path).equals(explore.load_boundaries(report.path))
    cols = lambda p: explore.load_regions(p).drop(columns=["row_digest"])  # noqa: E731
    assert cols(again.path).equals(cols(report.path))


def test_a_malformed_query_is_bad_input(drawn, capsys):
    """`explore map FILE --query ...` with a malformed point: one line naming the field, exit 2
    (the exit status of bad input)."""
    import explore.cli
    spec, report = drawn
    for text, why in (("A2x=abc,A3y=5", "A2x: not a number"), ("A2x=6", "A3y is missing"),
                      ("A2x=99,A3y=5", "outside the map's range")):
        argv = ["map", str(spec), "--results", str(report.path.parent), "--query", text]
        assert explore.cli.main(argv) == 2
        err = capsys.readouterr().err
        assert why in err and err.count("\n") == 1, err


def test_a_query_without_a_map_says_so(tmp_path, drawn):
    spec, _ = drawn
    with pytest.raises(MapNotDrawn, match="no map drawn"):
        query(tmp_path / "drawn", load_map(spec), parse_point("A2x=6,A3y=5", load_map(spec)))
    with pytest.raises(ValueError, match="outside the map's range"):
        parse_point("A2x=9,A3y=5", load_map(spec))
    with pytest.raises(ValueError, match="A3y is missing"):
        parse_point("A2x=6", load_map(spec))


def test_the_chart_draws_regions_curves_vertices_and_a_zoom(drawn, tmp_path):
    from explore.reports.map_chart import regions_figure
    spec, report = drawn
    fig = regions_figure(load_map(spec), explore.load_regions(report.path),
                         explore.load_boundaries(report.path))
    out = tmp_path / "map.svg"
    fig.savefig(out)
    svg = out.read_text()
    assert 'id="region-0"' in svg and 'id="certified-vertices"' in svg
    assert 'id="zoom"' in svg               # the band is thinner than 2% of the frame
    assert "can be missed" in svg


def test_the_chart_draws_the_vertex_and_edge_designs_of_the_plane():
    """The plane of the paper's robot (``studies/map_paper.toml``, no map drawn: empty regions
    and vertices) is crossed by the vertex designs of B3 and the edge designs of B1B2: the
    chart's dotted curve meets the line d2 = 14.5 where the platform's angle at B3 (law of
    cosines) equals the base's at A3, computed here, d1 = 17.9707; the dash-dotted one is the
    line d1 = |A1A2| = 15.91; no other such curve crosses that plane."""
    import pandas as pd

    from explore.reports.map_chart import regions_figure
    spec = load_map(Path(__file__).parents[2] / "studies" / "map_paper.toml")
    regions = pd.DataFrame({c: [] for c in ("region", "polygon", "max_cusps", "agrees")})
    vertices = pd.DataFrame({c: [] for c in ("curve", "kind", "seq", "x_float", "y_float",
                                             "certified", "certified_by")})
    fig = regions_figure(spec, regions, vertices)
    curves = [c for c in fig.axes[0].collections if "-design-" in str(c.get_gid())]
    assert [c.get_gid() for c in curves] == ["vertex-design-3", "edge-design-12"]
    edge = [xy for path in curves[1].get_paths() for xy in path.vertices]
    assert all(abs(x - 15.91) < 1e-9 for x, _ in edge)
    cos_a3 = 100 / (10 * math.hypot(15.91, 10))        # A3A1 . A3A2 / (|A3A1| |A3A2|)
    d1 = math.sqrt(14.5 ** 2 + 20.84 ** 2 - 2 * 14.5 * 20.84 * cos_a3)
    points = [xy for path in curves[0].get_paths() for xy in path.vertices]
    low = min(points, key=lambda xy: abs(xy[1] - 14.5))
    assert abs(low[1] - 14.5) < 1e-9 and abs(low[0] - d1) < 1e-3
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert "vertex design: angle at B3 = at A3" in labels
    assert "edge design: |B1B2| = |A1A2|" in labels


REAL = """
name = "record14_plane"
decimals = 4
sigma = 1
timeout = 300
workers = 2
batch_size = 4
[params]
A2x = "24.47"
A3x = "17.26"
A3y = "21.73"
d1 = {{ range = [10.2, 11.0] }}
d2 = {{ range = [3.6, 4.2] }}
d3 = "8.02"
[map]
x = "d1"
y = "d2"
resolution = 4
finest = 16
method = "{method}"
"""


@pytest.mark.slow
def test_the_plane_of_the_14_cusp_design_drawn_from_its_boundaries(tmp_path):
    """The plane of studies/map_record14.toml at resolution 4: a region of 14 holds the design
    (10.63, 3.9), the query there says 14 (and a fresh analysis agrees), and at every node of a
    quadtree map of the same plane (its rows, in the same dataset: exact analyses) the query
    gives the node's count or no count (a boundary, nearer to a curve than its polyline's
    tolerance, or a region that disagrees with its seed lines: docs/design.md section 18),
    never another count; most nodes get one."""
    spec = tmp_path / "drawn.toml"
    spec.write_text(REAL.format(method="boundaries"))
    report = run_map(spec, results=tmp_path / "results", progress=False,
                     echo=lambda line: None)
    assert report.drawn.seed_failed == 0
    m = load_map(spec)
    answer = query(report.path, m, parse_point("d1=10.63,d2=3.9", m), verify=True)
    assert answer["max_cusps"] == 14 and answer["verified"]
    quad = tmp_path / "quad.toml"
    quad.write_text(REAL.format(method="quadtree"))
    run_map(quad, results=tmp_path / "results", progress=False, echo=lambda line: None)
    rows = explore.load(report.path)
    lattice = {(Fraction(r["d1"]), Fraction(r["d2"])): r["max_cusps"]
               for r in rows.to_dict("records") if r["status"] == "ok"}
    wrong, counted = [], 0
    for (x, y), c in lattice.items():
        got = query(report.path, m, {"d1": x, "d2": y})["max_cusps"]
        counted += got is not None
        if got is not None and got != c:
            wrong.append((float(x), float(y), c, got))
    assert not wrong, wrong
    assert counted > 0.9 * len(lattice)


@pytest.mark.slow
def test_the_plane_of_the_14_cusp_design_with_tubes(tmp_path):
    """The same plane drawn again with ``tubes = true`` in the same directory: its seed families
    run again with tubes, with the same events and ladders as without them, and the same curves,
    vertices and regions; the segments whose order is not certified are each next to a fold of
    their line (an arc through it not proven: docs/design.md section 9), and they are few."""
    spec = tmp_path / "drawn.toml"
    spec.write_text(REAL.format(method="boundaries"))
    plain = run_map(spec, results=tmp_path / "results", progress=False, echo=lambda line: None)
    spec.write_text(REAL.format(method="boundaries") + "tubes = true\n")
    tubes = run_map(spec, results=tmp_path / "results", progress=False, echo=lambda line: None)
    assert tubes.computed == 0
    for field in ("seed_lines", "events", "curves", "vertices", "certified", "regions",
                  "disagree"):
        assert getattr(tubes.drawn, field) == getattr(plain.drawn, field), field
    m = load_map(spec)
    rows = {r["family_id"]: r for r in explore.load_families(plain.path).to_dict("records")}
    unordered = 0
    for _, task in seed_tasks(m):
        with_tubes = rows[task.key]
        without = rows[replace(task, tubes=False).key]
        events = json.loads(with_tubes["events"])
        segments = json.loads(with_tubes["segments"])
        assert [(e["kind"], e["t_lo"], e["t_hi"]) for e in events] == \
            [(e["kind"], e["t_lo"], e["t_hi"]) for e in json.loads(without["events"])]
        assert [s["counts"] for s in segments] == \
            [s["counts"] for s in json.loads(without["segments"])]
        folds = {x for e in events if e["kind"] == "fold" for x in (e["t_lo"], e["t_hi"])}
        for s in segments:
            if not s["order_certified"]:
                unordered += 1
                assert s["t_lo"] in folds or s["t_hi"] in folds, s
    assert tubes.drawn.seed_ordered == tubes.drawn.seed_segments - unordered
    assert unordered < 0.05 * tubes.drawn.seed_segments


BANDS = """
name = "paper_bands"
decimals = 3
sigma = 1
timeout = 300
workers = 2
batch_size = 16
[params]
A2x = "15.91"
A3x = "0"
A3y = "10"
d1 = { range = [17.5, 18.5] }
d2 = { range = [15, 16] }
d3 = "20.84"
[map]
x = "d1"
y = "d2"
resolution = 2
finest = 8
"""


@pytest.mark.slow
def test_the_thin_bands_of_the_paper_plane_are_regions_of_their_own(tmp_path):
    """A window of the paper's plane (about 3 minutes) crossed by two thin bands of 10 (each
    two swap curves ~1e-5 apart) and by the vertex design of B3: every curve is traced from
    frame to frame (one goes on in other minors where its own degenerate), no region disagrees
    with a seed line, and on every seed line a point inside each band's segments (an exact
    analysis here says 10) lies in a thin region of 10, where the query gives no count (a
    boundary is nearer than a chord's tolerance) but names that region."""
    spec = tmp_path / "bands.toml"
    spec.write_text(BANDS)
    report = run_map(spec, results=tmp_path / "results", progress=False,
                     echo=lambda line: None)
    assert report.drawn.seed_failed == 0 and report.drawn.disagree == 0
    import pandas as pd

    from cuspcore import Geometry, analyze
    from cuspcore.arith.exact import simplest_between
    traces = [pd.read_parquet(p).iloc[0] for p in (report.path / "traces").glob("curve-*")]
    assert traces and all(json.loads(c["ends"]) == ["frame", "frame"] for c in traces)
    assert any("minors" in x for c in traces for x in json.loads(c["crossings"]))
    m = load_map(spec)
    seen = 0
    for row in explore.load_families(report.path).to_dict("records"):
        for s in json.loads(row["segments"]):
            lo, hi = Fraction(s["t_lo"]), Fraction(s["t_hi"])
            if s["max_cusps"] != 10 or not 0 < hi - lo < Fraction(1, 1000):
                continue
            t = simplest_between(lo + (hi - lo) / 4, hi - (hi - lo) / 4)
            point = {k: Fraction(row["from_" + k]) * (1 - t) + Fraction(row["to_" + k]) * t
                     for k in ("d1", "d2")}
            g = Geometry("15.91", "0", "10", point["d1"], point["d2"], "20.84", 1)
            assert analyze(g).max_cusps == 10
            answer = query(report.path, m, point)
            assert answer["region_max_cusps"] == 10 and answer["thin"], answer
            seen += 1
    assert seen >= 12


def test_a_thin_band_is_sampled_between_certified_vertices_on_a_lattice_line():
    """Two parabolas 1e-5 apart (a thin band of another count, as on the paper's plane), drawn
    as chords through vertices on the lattice lines t = k/16: a chord's sagitta (5e-4) is 50
    times the band's width, so a point inside the drawn face can lie outside the band.  Its
    sample lies on a lattice line, between the two curves' vertices there: inside the band."""
    from shapely.geometry import Polygon

    from explore.map.regions import sample_point

    width, finest = 1e-5, 16

    def curve(t, i):
        return 0.3 + 0.5 * (t - 0.5) ** 2 + i * width

    ts = [k / finest for k in range(finest + 1)]
    face = Polygon([(t, curve(t, 0)) for t in ts] + [(t, curve(t, 1)) for t in ts[::-1]])
    to_xy = lambda t, u: (15 + 4 * Fraction(t), Fraction(29, 2) + 4 * Fraction(u))  # noqa: E731
    x, y = sample_point(face, to_xy, 3, 0.05 / finest, finest)
    t, u = float((x - 15) / 4), float((y - Fraction(29, 2)) / 4)
    assert abs(t * finest - round(t * finest)) < 1e-6
    assert curve(t, 0) < u < curve(t, 1)
    # without the lattice: a point of the face, outside the band
    p = face.representative_point()
    assert not curve(p.x, 0) < p.y < curve(p.x, 1)
