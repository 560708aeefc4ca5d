"""explore map: a plane of two design parameters, the certified max_cusps on a refined lattice,
the boundary points between certified designs of different counts, and the chart.

Most tests replace the analyses by a stand-in whose max_cusps is known in closed form (a disc
of 10 cusps in a plane of 8), run in the real sandbox and store, so that the refinement, the
boundaries, resume and the chart are checked against an exact reference in seconds; one test
compares the rows of a small real map with fresh ``cuspcore.analyze``.
"""
import functools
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

ROOT = Path(__file__).resolve().parents[1]

MAP = """
name = "disc"
decimals = 3
sigma = 1
timeout = 60
workers = 1
batch_size = 16
[params]
A2x = {{ range = [5, 8] }}
A3x = 1
A3y = {{ range = [4, 6] }}
d1 = 3.7
d2 = 3.3
d3 = 3.8
[map]
x = "A2x"
y = "A3y"
resolution = {resolution}
finest = {finest}
"""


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


def map_file(tmp_path: Path, resolution=4, finest=32, name="disc.toml") -> Path:
    path = tmp_path / name
    path.write_text(MAP.format(resolution=resolution, finest=finest))
    return path


def run(spec, results, degenerate=False, **kw):
    work = functools.partial(evaluate, work=functools.partial(fake_work, degenerate))
    return run_map(spec, results=results, progress=False, _evaluate=work,
                   echo=lambda line: None, **kw)


@pytest.fixture(scope="module")
def disc(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("map")
    spec = map_file(tmp)
    report = run(spec, tmp / "results")
    return spec, report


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
    code = ("import functools, sys; sys.path.insert(0, 'tests'); import test_map as t; "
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
    drawn = next(a for a in fig.axes[0].lines if a.get_gid() == "boundary-points")
    assert len(drawn.get_xdata()) == report.boundaries
    for ext in ("png", "svg"):
        fig.savefig(tmp_path / f"map.{ext}")
        assert (tmp_path / f"map.{ext}").stat().st_size > 5000


@pytest.mark.parametrize("table, key", [
    ('x = "A2x"\ny = "A2x"', "map.y"),
    ('x = "d1"\ny = "A3y"', "map.x"),
    ('x = "A2x"\ny = "A3y"\nresolution = 4\nfinest = 12', "map.finest"),
    ('x = "A2x"\ny = "A3y"\nfrobnicate = 1', "map.frobnicate"),
    ('x = "A2x"\ny = "A3y"\nresolution = 4\nfinest = 4096', "decimals"),
])
def test_a_bad_map_table_names_its_key(tmp_path, table, key):
    text = MAP.format(resolution=4, finest=32)
    text = text[:text.index("[map]")] + "[map]\n" + table + "\n"
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(StudySpecError, match=f"^{key}"):
        load_map(path)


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


def test_explore_map_refuses_a_bad_table_in_one_line(tmp_path, capsys):
    import explore.cli
    text = MAP.format(resolution=4, finest=12)
    path = tmp_path / "bad.toml"
    path.write_text(text)
    assert explore.cli.main(["map", str(path), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("explore: error: map.finest:")
    assert not (tmp_path / "results").exists()
