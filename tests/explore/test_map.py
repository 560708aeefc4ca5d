"""explore map: a plane of two design parameters, the certified max_cusps on a refined lattice,
the boundary points between certified designs of different counts, and the chart.

Most tests replace the analyses by a stand-in whose max_cusps is known in closed form (a disc
of 10 cusps in a plane of 8), run in the real sandbox and store, so that the refinement, the
boundaries, resume and the chart are checked against an exact reference in seconds; one test
compares the rows of a small real map with fresh ``cuspcore.analyze``.
"""
import functools
import json
import os
import signal
import subprocess
import sys
import time
from fractions import Fraction
from pathlib import Path

import pyarrow.parquet as pq
import pytest

import explore
from cuspcore import Geometry, analyze
from explore.dataset.store import part_files
from explore.engine.evaluate import evaluate
from explore.map.run import run_map
from explore.map.spec import load_map
from explore.study.spec import StudySpecError
from map_standins import map_study

ROOT = Path(__file__).resolve().parents[2]

def disc_map(resolution: int, finest: int, extra: str = "", decimals: int = 3) -> str:
    """The disc's quadtree map of the stand-in plane (tests/map_standins.py)."""
    return map_study("disc", finest, resolution, decimals=decimals, batch_size=16,
                     extra='method = "quadtree"\n' + extra)


def disc_count(values) -> int:
    """The stand-in's max_cusps: 10 inside the disc of radius 0.7 around (6.5, 5), else 8; a
    degenerate line A2x = 5.75 (an error row, as a degenerate design gives)."""
    x, y = Fraction(values["A2x"]), Fraction(values["A3y"])
    return 10 if (x - Fraction(13, 2)) ** 2 + (y - 5) ** 2 < Fraction(49, 100) else 8


def fake_work(degenerate: bool, values, sigmas, timeout):
    for _ in sigmas:
        if degenerate and Fraction(values["A2x"]) == Fraction(23, 4):
            yield {"status": "error", "error": "DegenerateGeometry: stand-in", "max_cusps": None,
                   "n_boundaries": None, "boundaries": None, "boundaries_exact": None,
                   "intervals": None}
            continue
        m = disc_count(values)
        yield {"status": "ok", "error": None, "max_cusps": m, "n_boundaries": 1,
               "boundaries": [1.0], "boundaries_exact": [{"lo": "1", "hi": "1"}],
               "intervals": [{"lo": 0.0, "hi": 1.0, "cusps": 0},
                             {"lo": 1.0, "hi": None, "cusps": m}]}


def map_file(tmp_path: Path, resolution=4, finest=32, name="disc.toml", extra="") -> Path:
    path = tmp_path / name
    path.write_text(disc_map(resolution, finest, extra))
    return path


def _disc_g(x, y) -> Fraction:
    return (x - Fraction(13, 2)) ** 2 + (y - 5) ** 2 - Fraction(49, 100)


def fake_edge(uncertified_below, task):
    """The stand-in family of a bracket edge: the disc's boundary on the segment, bracketed by
    exact bisection to 2^-40 in t (certified unless the edge lies below ``uncertified_below``)."""
    a, b = dict(task.start), dict(task.end)
    pa_, pb_ = (Fraction(a["A2x"]), Fraction(a["A3y"])), (Fraction(b["A2x"]), Fraction(b["A3y"]))
    at = lambda t: (pa_[0] + t * (pb_[0] - pa_[0]), pa_[1] + t * (pb_[1] - pa_[1]))  # noqa: E731
    lo, hi = Fraction(0), Fraction(1)
    inside_lo = _disc_g(*at(lo)) < 0
    while hi - lo > Fraction(1, 2 ** 40):
        mid = (lo + hi) / 2
        if (_disc_g(*at(mid)) < 0) == inside_lo:
            lo = mid
        else:
            hi = mid
    before, after = disc_count(a), disc_count(b)
    certified = uncertified_below is None or pa_[1] >= uncertified_below
    event = {"kind": "swap", "t_lo": str(lo), "t_hi": str(hi), "certified": certified,
             "max_cusps_before": before, "max_cusps_after": after, "t_before": "0",
             "t_after": "1"}
    return task.row("ok", None, {"events": [event], "segments": [], "n_events": 1,
                                 "n_certified": int(certified), "max_cusps_from": before,
                                 "max_cusps_to": after, "max_cusps_min": min(before, after),
                                 "max_cusps_max": max(before, after)}, 0.0)


def failing_edge(task):
    raise AssertionError(f"edge {task.key} computed again")


def run(spec, results, degenerate=False, edges=None, **kw):
    work = functools.partial(evaluate, work=functools.partial(fake_work, degenerate))
    extra = {} if edges is None else {"_edge_work": edges}
    kw.setdefault("echo", lambda line: None)
    return run_map(spec, results=results, progress=False, _evaluate=work, **extra, **kw)


@pytest.fixture(scope="module")
def disc(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("map")
    spec = map_file(tmp)
    report = run(spec, tmp / "results")
    return spec, report


def disc_rows(disc, tmp_path) -> Path:
    """A results directory holding the disc map's rows (a copy, without its boundaries and
    families): a map of the same plane run there evaluates no node again."""
    import shutil
    target = tmp_path / "r"
    shutil.copytree(disc[1].path, target / disc[1].path.name,
                    ignore=shutil.ignore_patterns("_lock", "boundaries", "families"))
    return target


def test_every_boundary_point_lies_between_two_certified_designs(disc):
    spec, report = disc
    m = load_map(spec)
    df = explore.load(report.path)
    by_id = {r["geometry_id"]: r for r in df.to_dict("records")}
    b = explore.load_boundaries(report.path)
    assert len(b) == report.boundaries > 0 and set(b["kind"]) == {"bracket"}
    step = (Fraction(8) - 5) / m.finest, (Fraction(6) - 4) / m.finest
    for p in b.to_dict("records"):
        a, z = by_id[p["geometry_id_a"]], by_id[p["geometry_id_b"]]
        assert (a["max_cusps"], z["max_cusps"]) == (p["max_cusps_a"], p["max_cusps_b"])
        assert a["max_cusps"] != z["max_cusps"] and a["status"] == z["status"] == "ok"
        assert (Fraction(a["A2x"]), Fraction(a["A3y"])) == (Fraction(p["x_lo"]),
                                                            Fraction(p["y_lo"]))
        assert (Fraction(z["A2x"]), Fraction(z["A3y"])) == (Fraction(p["x_hi"]),
                                                            Fraction(p["y_hi"]))
        dx, dy = Fraction(p["x_hi"]) - Fraction(p["x_lo"]), Fraction(p["y_hi"]) - Fraction(p["y_lo"])
        assert (dx == 0) != (dy == 0)                          # one pair equal: a grid edge
        assert abs(dx - step[0]) < Fraction(1, 1000) or abs(dy - step[1]) < Fraction(1, 1000)


def test_the_boundary_is_found_where_the_reference_says(disc):
    """Every finest edge of the lattice that the disc's circle crosses, between two evaluated
    nodes, is a boundary point; and no other edge is."""
    spec, report = disc
    m = load_map(spec)
    df = explore.load(report.path)
    nodes = {(Fraction(r["A2x"]), Fraction(r["A3y"])) for r in df.to_dict("records")}
    found = {(Fraction(p["x_lo"]), Fraction(p["y_lo"]), Fraction(p["x_hi"]), Fraction(p["y_hi"]))
             for p in explore.load_boundaries(report.path).to_dict("records")}
    expected = set()
    for i in range(m.finest + 1):
        for j in range(m.finest + 1):
            a = m.design(i, j)
            for di, dj in ((1, 0), (0, 1)):
                if i + di > m.finest or j + dj > m.finest:
                    continue
                z = m.design(i + di, j + dj)
                if disc_count(a) != disc_count(z):
                    expected.add((a["A2x"], a["A3y"], z["A2x"], z["A3y"]))
    assert found == expected
    assert all((e[0], e[1]) in nodes and (e[2], e[3]) in nodes for e in expected)


def test_the_map_computes_far_fewer_designs_than_the_uniform_grid(disc):
    _, report = disc
    assert report.nodes < report.full_grid / 2.5
    assert report.levels == 4                                   # 4 -> 8 -> 16 -> 32


def test_a_killed_map_resumes_to_the_same_dataset(tmp_path, disc):
    spec, report = disc
    results = tmp_path / "results"
    code = ("import functools, sys; sys.path[:0] = ['tests/explore', 'tests']; import test_map as t; "
            "from explore.map.run import run_map; from explore.engine.evaluate import evaluate; "
            f"run_map({str(spec)!r}, results={str(results)!r}, progress=False, "
            "_evaluate=functools.partial(evaluate, work=functools.partial(t.fake_work, False)))")
    proc = subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    out = results / "disc"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if out.is_dir() and sum(pq.read_metadata(p).num_rows for p in part_files(out)) >= 40:
            break
        assert proc.poll() is None, proc.stderr.read()
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    again = run(spec, results)
    cols = lambda d: explore.load(d).drop(columns=["elapsed_s", "row_digest"]).sort_values(  # noqa: E731
        "sample_index").reset_index(drop=True)
    assert cols(out).equals(cols(report.path))
    assert explore.load_boundaries(out).equals(explore.load_boundaries(report.path))
    assert again.computed < report.computed


def test_a_map_on_a_dask_cluster_gives_the_same_dataset(tmp_path, disc):
    """A local dask cluster (a scheduler and 2 worker processes): the same rows (every column
    but the timing and the digest that covers it) and the same boundary points as the map run on
    the default backend, events included."""
    distributed = pytest.importorskip("dask.distributed")
    spec = map_file(tmp_path, extra="events = true\n")
    ref = run(spec, disc_rows(disc, tmp_path / "loky"), edges=functools.partial(fake_edge, None))
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        report = run(spec, tmp_path / "dask", edges=functools.partial(fake_edge, None),
                     scheduler=cluster.scheduler_address, workers=2)
    assert report.nodes == ref.nodes and report.boundaries == ref.boundaries == ref.events

    def rows(path):
        df = explore.load(path).sort_values("geometry_id")
        keep = [c for c in df.columns if c not in ("elapsed_s", "row_digest")]
        return df[keep].reset_index(drop=True)
    a, b = rows(ref.path), rows(report.path)
    assert list(a.columns) == list(b.columns)
    assert a.astype(str).equals(b.astype(str))
    assert explore.load_boundaries(report.path).equals(explore.load_boundaries(ref.path))


def test_a_degenerate_line_gives_failed_rows_and_no_invented_boundary(tmp_path):
    report = run(map_file(tmp_path), tmp_path / "results", degenerate=True)
    df = explore.load(report.path)
    failed = df[df["status"] == "error"]
    assert len(failed) > 0 and {Fraction(v) for v in failed["A2x"]} == {Fraction(23, 4)}
    ids = set(failed["geometry_id"])
    b = explore.load_boundaries(report.path)
    assert not set(b["geometry_id_a"]) & ids and not set(b["geometry_id_b"]) & ids
    # the disc's boundary away from the line is still found
    assert len(b) > 0


def label_regions(values) -> dict[int, int]:
    """count -> number of 4-connected regions of lattice nodes with that count (flood fill)."""
    import numpy as np
    seen = np.zeros(values.shape, dtype=bool)
    out: dict[int, int] = {}
    for start in zip(*np.nonzero(~np.isnan(values))):
        if seen[start]:
            continue
        v, stack = values[start], [start]
        seen[start] = True
        while stack:
            j, i = stack.pop()
            for q in ((j + 1, i), (j - 1, i), (j, i + 1), (j, i - 1)):
                if (0 <= q[0] < values.shape[0] and 0 <= q[1] < values.shape[1]
                        and not seen[q] and values[q] == v):
                    seen[q] = True
                    stack.append(q)
        out[int(v)] = out.get(int(v), 0) + 1
    return out


def test_the_chart_reads_back(disc, tmp_path):
    import numpy as np
    from explore.reports.map_chart import map_figure, node_values
    spec, report = disc
    m = load_map(spec)
    df = explore.load(report.path)
    values, failed = node_values(m, df)
    assert not failed.any()
    # one filled region per connected set of equal counts: the disc and the rest
    assert label_regions(values) == {8: 1, 10: 1}
    evaluated = {(Fraction(r["A2x"]), Fraction(r["A3y"])): r["max_cusps"]
                 for r in df.to_dict("records")}
    right = 0
    for (j, i), v in np.ndenumerate(values):
        d = m.design(i, j)
        if (d["A2x"], d["A3y"]) in evaluated:
            assert v == evaluated[(d["A2x"], d["A3y"])]     # a certified node: its own count
        right += v == disc_count(d)
    # the others take the count of the quadtree cell around them (corners that agree)
    assert right / values.size > 0.99
    fig = map_figure(m, df, explore.load_boundaries(report.path))
    drawn = [a for a in fig.axes[0].lines if a.get_gid() in ("boundary-points",
                                                              "boundary-events")]
    assert sum(len(a.get_xdata()) for a in drawn) == report.boundaries
    for ext in ("png", "svg"):
        fig.savefig(tmp_path / f"map.{ext}")
        assert (tmp_path / f"map.{ext}").stat().st_size > 5000


# -- certified events on the bracket edges ([map] events = true) --------------------------------

def test_tubes_on_the_bracket_edges_count_the_segments_with_their_order(tmp_path, disc):
    """A quadtree map with ``events`` and ``tubes``: every edge family runs with tubes, and the
    run says on how many of their segments the order is certified (the stand-in certifies the
    order on the edges above the disc's centre only)."""
    def edge_with_tubes(task):
        assert task.tubes
        row = fake_edge(None, task)
        above = Fraction(dict(task.start)["A3y"]) > 5
        row["segments"] = json.dumps([{"order_certified": above}, {"order_certified": True}])
        return row
    spec = map_file(tmp_path, extra="events = true\ntubes = true\n")
    report = run(spec, disc_rows(disc, tmp_path), edges=edge_with_tubes)
    above = sum(Fraction(r["y_lo"]) > 5 for r in
                explore.load_boundaries(report.path).to_dict("records"))
    assert report.edge_segments == 2 * report.boundaries > 0
    assert report.edges_ordered == report.boundaries + above < report.edge_segments
    assert (f"order certified on {report.edges_ordered} of the {report.edge_segments} segments"
            in report.line())


def test_events_replace_the_brackets_where_the_family_certifies_them(tmp_path, disc):
    spec = map_file(tmp_path, extra="events = true\n")
    report = run(spec, disc_rows(disc, tmp_path), edges=functools.partial(fake_edge, None))
    assert report.computed == 0                         # the nodes are the disc map's rows
    b = explore.load_boundaries(report.path)
    brackets = explore.load_boundaries(disc[1].path)
    assert len(b) == len(brackets) == report.boundaries == report.events
    assert (b["kind"] == "event").all()
    for row in b.to_dict("records"):
        lo = (Fraction(row["x_lo"]), Fraction(row["y_lo"]))
        hi = (Fraction(row["x_hi"]), Fraction(row["y_hi"]))
        # the disc's boundary lies in the enclosure (its function changes sign there), and the
        # enclosure is a 2^-40 part of a finest edge (<= 0.094 long at 3 decimals)
        assert (_disc_g(*lo) < 0) != (_disc_g(*hi) < 0)
        assert max(hi[0] - lo[0], hi[1] - lo[1]) <= Fraction(1, 10 * 2 ** 40)
        assert lo[0] == hi[0] or lo[1] == hi[1]                     # on a grid edge
        # the two sides' counts are the certified counts there
        assert row["max_cusps_a"] == disc_count({"A2x": lo[0], "A3y": lo[1]})
        assert row["max_cusps_b"] == disc_count({"A2x": hi[0], "A3y": hi[1]})
        assert "Krawczyk" in row["certified_by"]
    # each edge's family is a row, kept as it arrives: a second run recomputes none of them
    families = explore.load_families(report.path)
    assert len(families) == report.boundaries and (families["status"] == "ok").all()
    again = run(spec, tmp_path / "r", edges=failing_edge)
    assert again.computed == 0
    assert explore.load_boundaries(again.path).equals(b)


def test_an_edge_the_family_cannot_certify_stays_a_bracket(tmp_path, disc):
    spec = map_file(tmp_path, extra="events = true\n")
    report = run(spec, disc_rows(disc, tmp_path), edges=functools.partial(fake_edge, Fraction(5)))
    b = explore.load_boundaries(report.path)
    events, brackets = b[b["kind"] == "event"], b[b["kind"] == "bracket"]
    assert len(events) and len(brackets) and report.events == len(events)
    assert all(Fraction(y) >= 5 for y in events["y_lo"])
    assert all(Fraction(y) < 5 for y in brackets["y_lo"])
    assert all("uncertified event" in c for c in brackets["certified_by"])


@pytest.mark.parametrize("table, key", [
    ('x = "A2x"\ny = "A2x"', "map.y"),
    ('x = "d1"\ny = "A3y"', "map.x"),
    ('x = "A2x"\ny = "A3y"\nresolution = 4\nfinest = 12', "map.finest"),
    ('x = "A2x"\ny = "A3y"\nfrobnicate = 1', "map.frobnicate"),
    ('x = "A2x"\ny = "A3y"\nresolution = 4\nfinest = 4096', "decimals"),
    ('x = "A2x"\ny = "A3y"\nevents = 1', "map.events"),
])
def test_a_bad_map_table_names_its_key(tmp_path, table, key):
    text = disc_map(4, 32)
    text = text[:text.index("[map]")] + "[map]\n" + table + "\n"
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(StudySpecError, match=f"^{key}"):
        load_map(path)


def test_range_bounds_off_the_decimals_grid_are_refused(tmp_path):
    """decimals = 1 and a range [17.05, 17.45]: the nodes would round onto each other and out of
    the range (17.15 and 17.25 are both 17.2, a node 17.0): refused, naming the bound."""
    text = disc_map(4, 4, decimals=1)
    path = tmp_path / "bad.toml"
    path.write_text(text.replace("A2x = { range = [5, 8] }", "A2x = { range = [17.05, 17.45] }"))
    with pytest.raises(StudySpecError, match=r"^params\.A2x\.range: 17\.05 has more decimals "
                                             r"than decimals = 1"):
        load_map(path)
    path.write_text(text.replace("A2x = { range = [5, 8] }", "A2x = { range = [17.1, 17.45] }"))
    with pytest.raises(StudySpecError, match=r"^params\.A2x\.range: 17\.45 has"):
        load_map(path)


def test_map_nodes_are_distinct_designs_inside_the_range(disc):
    spec, report = disc
    m = load_map(spec)
    for axis in (m.x, m.y):
        lo, hi = m.study.params[axis].range
        values = [m.value(axis, k) for k in range(m.finest + 1)]
        assert values[0] == lo and values[-1] == hi
        assert all(a < b for a, b in zip(values, values[1:]))
    assert report.nodes == len(explore.load(report.path))        # the summary counts rows


@pytest.mark.parametrize("damage", ["truncate", "edit", "garbage"])
def test_a_damaged_boundaries_file_is_left_out_then_written_again(tmp_path, damage, disc):
    import pyarrow as pa
    from explore.dataset.store import DatasetWarning
    from explore.map.boundaries import BOUNDARY_SCHEMA
    spec = map_file(tmp_path)
    report = run(spec, disc_rows(disc, tmp_path))
    target = report.path / "boundaries" / "part-0.parquet"
    good = explore.load_boundaries(report.path)
    if damage == "truncate":
        target.write_bytes(target.read_bytes()[:200])
    elif damage == "garbage":
        target.write_bytes(b"not a parquet file at all" * 40)
    else:   # a forged file: every count 16, with the schema and the old digests
        t = pq.read_table(target)
        t = t.set_column(t.schema.get_field_index("max_cusps_a"), BOUNDARY_SCHEMA.field(
            "max_cusps_a"), pa.array([16] * len(t), pa.int32()))
        pq.write_table(t, target)
    with pytest.warns(DatasetWarning, match="boundaries/part-0.parquet: left out"):
        assert explore.load_boundaries(report.path).empty
    lines = []
    run(spec, tmp_path / "r", echo=lines.append)
    assert any("boundaries/part-0.parquet" in line and "moved to _damaged/" in line
               for line in lines), lines
    assert (report.path / "boundaries" / "_damaged" / "part-0.parquet").is_file()
    again = explore.load_boundaries(report.path)
    assert again.drop(columns="row_digest").equals(good.drop(columns="row_digest"))


def test_verify_checks_the_boundary_points_against_rows_and_families(tmp_path, disc):
    from explore.map.boundaries import write_boundaries
    from explore.reports.reverify import check_boundaries
    spec = map_file(tmp_path, extra="events = true")
    report = run(spec, disc_rows(disc, tmp_path), edges=functools.partial(fake_edge, Fraction(5)))
    rows, points = explore.load(report.path), explore.load_boundaries(report.path)
    fams = explore.load_families(report.path)
    assert set(points["kind"]) == {"bracket", "event"}
    assert check_boundaries(rows, points, fams, ("A2x", "A3y")) == []
    records = points.drop(columns="row_digest").to_dict("records")
    bracket = next(i for i, p in enumerate(records) if p["kind"] == "bracket")
    event = next(i for i, p in enumerate(records) if p["kind"] == "event")
    forged = [dict(p) for p in records]
    forged[bracket]["max_cusps_a"], forged[bracket]["max_cusps_b"] = 14, 16
    forged[event]["x_lo"] = forged[event]["x_hi"] = "7.99"       # off its edge
    write_boundaries(report.path, forged)                       # sealed again: digests agree
    wrong = check_boundaries(rows, explore.load_boundaries(report.path), fams, ("A2x", "A3y"))
    assert len(wrong) == 2
    assert f"boundary point {bracket + 1}: counts 14 / 16" in wrong[0 if bracket < event else 1]
    assert any(f"boundary point {event + 1}: its enclosure is not on the edge" in w
               for w in wrong)


def test_explore_report_on_a_damaged_boundaries_file_is_one_warning(tmp_path, cli, disc):
    spec = map_file(tmp_path)
    report = run(spec, disc_rows(disc, tmp_path))
    target = report.path / "boundaries" / "part-0.parquet"
    target.write_bytes(target.read_bytes()[:200])
    done = cli("explore", "report", report.path, "--figures", "0")
    assert done.returncode == 0, done.stderr
    warn = [line for line in done.stderr.splitlines() if "boundaries" in line]
    assert len(warn) == 1 and warn[0].startswith("explore: warning: ") and "left out" in warn[0]
    assert "Traceback" not in done.stderr


def test_a_map_file_given_to_run_is_one_line(tmp_path):
    with pytest.raises(StudySpecError, match="run it with `explore map`"):
        explore.run_study(map_file(tmp_path), progress=False)


@pytest.mark.slow
def test_map_rows_are_certified_analyses(tmp_path):
    """A real 2 x 2 map (9 designs): every row equals a fresh cuspcore.analyze."""
    report = run_map(map_file(tmp_path, resolution=2, finest=2), results=tmp_path / "r",
                     progress=False, echo=lambda line: None)
    df = explore.load(report.path)
    assert len(df) == 9 and (df["status"] == "ok").all()
    for row in df.itertuples():
        a = analyze(Geometry(row.A2x, row.A3x, row.A3y, row.d1, row.d2, row.d3), workers=1)
        assert row.max_cusps == a.max_cusps
        assert [dict(iv) for iv in row.intervals] == \
            [{"lo": iv.lo_float, "hi": iv.hi_float, "cusps": iv.cusps} for iv in a.intervals]


REAL_EDGE = """
name = "edge"
decimals = 4
sigma = 1
timeout = 300
workers = 2
[params]
A2x = "24.47"
A3x = "17.26"
A3y = "21.73"
d1 = { range = [10.4, 10.425] }
d2 = { range = [3.6562, 3.6563] }
d3 = "8.02"
[map]
x = "d1"
y = "d2"
resolution = 1
finest = 1
events = true
"""


@pytest.mark.slow
def test_real_events_on_the_edges_of_a_map(tmp_path):
    """A real 1 x 1 map next to the 14-cusp design, where the 12 region ends (12 -> 10 across
    d1 ~ 10.402): its bracket edges become certified events, and exact analyses just outside
    each event's enclosure give the counts it states."""
    path = tmp_path / "edge.toml"
    path.write_text(REAL_EDGE)
    report = run_map(path, results=tmp_path / "r", progress=False, echo=lambda line: None)
    b = explore.load_boundaries(report.path)
    events = b[b["kind"] == "event"]
    assert len(events) >= 1 and report.events == len(events)
    import math
    unit = Fraction(1, 10 ** 7)       # short decimals just outside the enclosure (fast to analyse)
    for row in events.to_dict("records"):
        x_lo, x_hi = Fraction(row["x_lo"]), Fraction(row["x_hi"])
        assert row["y_lo"] == row["y_hi"] and Fraction(10.4) < x_lo <= x_hi < Fraction(10.425)
        assert x_hi - x_lo < Fraction(1, 10 ** 20)
        d2 = row["y_lo"]
        below = math.floor(x_lo / unit) * unit - unit
        above = math.ceil(x_hi / unit) * unit + unit
        for x, want in ((below, row["max_cusps_a"]), (above, row["max_cusps_b"])):
            g = Geometry("24.47", "17.26", "21.73", x, d2, "8.02")
            assert analyze(g, workers=1).max_cusps == want
        assert {row["max_cusps_a"], row["max_cusps_b"]} == {12, 10}


def test_explore_map_refuses_a_bad_table_in_one_line(tmp_path, capsys):
    import explore.cli
    text = disc_map(4, 12)
    path = tmp_path / "bad.toml"
    path.write_text(text)
    assert explore.cli.main(["map", str(path), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("explore: error: map.finest:")
    assert not (tmp_path / "results").exists()


def test_the_map_progress_counts_designs_without_a_percentage(capsys):
    from explore.engine.loop import Progress
    bar = Progress(None, 0, None, True, "disc (map)", unit="design")
    bar.update([{"max_cusps": 8}] * 3)
    bar.close()
    err = capsys.readouterr().err
    assert "disc (map): 3 designs done" in err and "0/?" not in err and "%" not in err
