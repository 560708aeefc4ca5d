"""explore families: segments of designs as a dataset (one row per family, resumable, Parquet),
issue 14.  The runner, sandbox, store and resume are checked with a stand-in family whose
result is known in closed form; the sandbox's timeout path and one real family run the real
``cuspcore.family.family``.
"""
import json
import warnings
from fractions import Fraction
from pathlib import Path

import pytest

import explore
from cuspcore import Geometry, analyze
from explore.dataset.meta import ResultsMismatch
from explore.dataset.store import DatasetWarning
from explore.engine.backends import make_backend
from explore.family.run import FamilyTask, evaluate_family, run_families, run_segments
from explore.family.spec import load_families_spec
from explore.study.spec import FIELDS, StudySpecError

START = {"A2x": "24.47", "A3x": "17.26", "A3y": "21.73", "d1": "10.63", "d2": "3.9",
         "d3": "8.02"}

SPEC = """
name = "fam"
decimals = 4
sigma = 1
timeout = 60
workers = 1
[params]
{params}
[families]
{table}
"""


def spec_file(tmp_path: Path, table="step = 0.01", params=None, name="fam.toml") -> Path:
    text = "\n".join(f'{k} = "{v}"' for k, v in (params or START).items())
    path = tmp_path / name
    path.write_text(SPEC.format(params=text, table=table))
    return path


def fake_family(task: FamilyTask) -> dict:
    """The stand-in: max_cusps 14 at the start, 12 wherever d1 moved (one certified event at
    t = 1/2), 14 elsewhere (no event)."""
    start, end = dict(task.start), dict(task.end)
    moved = start["d1"] != end["d1"]
    events = [{"kind": "swap", "t_lo": "1/2", "t_hi": "1/2", "certified": True,
               "max_cusps_before": 14, "max_cusps_after": 12}] if moved else []
    to = 12 if moved else 14
    segments = ([{"t_lo": "0", "t_hi": "1/2", "max_cusps": 14},
                 {"t_lo": "1/2", "t_hi": "1", "max_cusps": 12}] if moved
                else [{"t_lo": "0", "t_hi": "1", "max_cusps": 14}])
    return task.row("ok", None, {"events": events, "segments": segments,
                                 "n_events": len(events),
                                 "n_certified": len(events), "max_cusps_from": 14,
                                 "max_cusps_to": to, "max_cusps_min": to,
                                 "max_cusps_max": 14}, 0.0)


def failing(task):
    raise AssertionError(f"family {task.key} computed again")


def run(spec, results, work=fake_family, **kw):
    kw.setdefault("echo", lambda line: None)
    return run_families(spec, results=results, progress=False, _work=work, **kw)


# -- the [families] table ----------------------------------------------------------------------

def test_step_gives_the_twelve_axis_neighbours(tmp_path):
    s = load_families_spec(spec_file(tmp_path))
    assert len(s.ends) == 12
    for end in s.ends:
        moved = [f for f in FIELDS if end[f] != s.start[f]]
        assert len(moved) == 1
        f = moved[0]
        # +-1% of the value, rounded to the 4 decimals of the study
        assert abs(abs(end[f] - s.start[f]) - s.start[f] / 100) <= Fraction(1, 20000)
        assert (end[f] * 10 ** 4).denominator == 1


def test_explicit_ends_keep_the_other_parameters(tmp_path):
    s = load_families_spec(spec_file(tmp_path, 'to = [{ d1 = "10.4" }, { d1 = "10.4" }]'))
    assert len(s.ends) == 1                                 # a repeated end is kept once
    assert s.ends[0] == {**s.start, "d1": Fraction("10.4")}


@pytest.mark.parametrize("table, params, key", [
    ("frobnicate = 1", None, "families.frobnicate"),
    ("step = 2", None, "families.step"),
    ("step = true", None, "families.step"),
    ('to = [{ e1 = "3" }]', None, "families.to[0].e1"),
    ('to = "d1"', None, "families.to"),
    ('to = [{ d1 = "10.63" }]', None, "families"),           # the start itself
    ("", None, "families"),
    ('to = [{ d1 = "x" }]', None, "families.to[0].d1"),
    ("step = 0.01", {**START, "d1": "{ range = [10, 11] }"}, "params.d1"),
    ('step = 0.01\ntubes = "yes"', None, "families.tubes"),
])
def test_a_bad_families_table_names_its_key(tmp_path, table, params, key):
    path = spec_file(tmp_path, table, params=params)
    if params is not None:          # a range, not a string
        text = path.read_text().replace('"{ range = [10, 11] }"', "{ range = [10, 11] }")
        path.write_text(text)
    with pytest.raises(StudySpecError, match=f"^{key.replace('[', '.').replace(']', '.')}"):
        load_families_spec(path)


def fake_tubes(task: FamilyTask) -> dict:
    """The stand-in of a family with tubes: one segment, order_certified = task.tubes."""
    segments = [{"t_lo": "0", "t_hi": "1", "max_cusps": 14, "order_certified": task.tubes}]
    return task.row("ok", None, {"events": [], "segments": segments, "n_events": 0,
                                 "n_certified": 0, "max_cusps_from": 14, "max_cusps_to": 14,
                                 "max_cusps_min": 14, "max_cusps_max": 14}, 0.0)


def test_tubes_reach_every_family_and_make_another_dataset(tmp_path, monkeypatch):
    """``tubes = true``: every task asks its family for tubes, through the sandboxed child's
    call (stand-in families: plumbing only), its limit is TUBES_FACTOR longer, the echo says
    the order certified per family, and the rows do not join a dataset without tubes."""
    import cuspcore.family
    import explore.family.run as fr
    with_tubes = spec_file(tmp_path, 'to = [{ d1 = "10.6" }]\ntubes = true', name="t.toml")
    fs = load_families_spec(with_tubes)
    assert fs.tubes
    task = FamilyTask.between(fs.start, fs.ends[0], 1, "fam", 10, tubes=True)
    assert task.limit == 10 * fr.TIMEOUT_FACTOR * fr.TUBES_FACTOR
    seen = []

    class StandIn:
        def to_dict(self):
            return {"events": [], "segments": [{"max_cusps": 14}]}

    def stand_in(g0, g1, *, outside, tubes):
        seen.append(tubes)
        return StandIn()
    monkeypatch.setattr(cuspcore.family, "family", stand_in)
    monkeypatch.setattr(fr, "call_in_child",
                        lambda f, *a, timeout: type("Out", (), {"kind": "ok", "value": f(*a),
                                                                "elapsed": 0.0})())
    assert fr.evaluate_family(task)["status"] == "ok" and seen == [True]
    lines = []
    report = run_families(with_tubes, results=tmp_path / "r", echo=lines.append,
                          _work=fake_tubes)
    assert report.by_status == {"ok": 1}
    assert any("order certified on 1/1 segments" in line for line in lines)
    without = spec_file(tmp_path, 'to = [{ d1 = "10.6" }]', name="n.toml")
    with pytest.raises(ResultsMismatch, match="tubes"):
        run(without, tmp_path / "r")


def test_a_families_file_given_to_run_is_one_line(tmp_path):
    with pytest.raises(StudySpecError, match="run it with `explore families`"):
        explore.run_study(spec_file(tmp_path), progress=False)


# -- the dataset -------------------------------------------------------------------------------

def test_one_row_per_family_and_a_resumed_run_computes_none(tmp_path):
    path = spec_file(tmp_path)
    report = run(path, tmp_path / "r")
    assert report.families == report.computed == 12 and report.by_status == {"ok": 12}
    df = explore.load_families(report.path)
    assert len(df) == 12 and df["family_id"].is_unique
    spec = load_families_spec(path)
    for row in df.to_dict("records"):
        moved = [f for f in FIELDS if Fraction(row["to_" + f]) != spec.start[f]]
        assert row["max_cusps_to"] == (12 if moved == ["d1"] else 14)
        assert all(Fraction(row["from_" + f]) == spec.start[f] for f in FIELDS)
        events = json.loads(row["events"])
        assert len(events) == row["n_events"] == (1 if moved == ["d1"] else 0)
    again = run(path, tmp_path / "r", work=failing)
    assert again.computed == 0 and again.families == 12
    assert explore.load_families(again.path).equals(df)


def _edit_value(p: Path):
    import pyarrow as pa
    import pyarrow.parquet as pq
    t = pq.read_table(p)
    i = t.schema.get_field_index("max_cusps_to")
    pq.write_table(t.set_column(i, t.schema.field(i), pa.array([16], pa.int32())), p)


@pytest.mark.parametrize("damage", ["truncate", "edit", "garbage"])
def test_a_damaged_row_is_said_moved_aside_and_computed_again(tmp_path, damage):
    path = spec_file(tmp_path)
    report = run(path, tmp_path / "r")
    folder = report.path / "families"
    files = sorted(folder.glob("family-*.parquet"))
    if damage == "truncate":
        files[3].write_bytes(files[3].read_bytes()[:100])
        bad, redo = files[3], 1
    elif damage == "edit":
        _edit_value(files[3])
        bad, redo = files[3], 1
    else:      # a file no family of the spec writes
        bad, redo = folder / "family-0000000000000000.parquet", 0
        bad.write_bytes(b"garbage" * 50)
    with pytest.warns(DatasetWarning, match=bad.name):
        assert len(explore.load_families(report.path)) == 12 - redo
    lines = []
    again = run(path, tmp_path / "r", echo=lines.append)
    assert again.computed == redo
    said = [line for line in lines if bad.name in line]
    assert len(said) == 1 and "moved to _damaged/" in said[0], lines
    assert (folder / "_damaged" / bad.name).is_file()
    assert bad.exists() == bool(redo)                     # recomputed, or gone for good
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        df = explore.load_families(again.path)
    assert len(df) == 12 and set(df["max_cusps_to"]) == {12, 14}


def test_explore_report_of_a_families_dataset(tmp_path, capsys):
    import explore.cli
    report = run(spec_file(tmp_path), tmp_path / "r")
    assert explore.cli.main(["report", str(report.path)]) == 0
    html = (report.path / "fam-report.html").read_text()
    assert "<h1>Families fam</h1>" in html and "<h2>Families</h2>" in html
    assert html.count("<tr>") == 1 + 12                       # the header and one per family
    assert html.count("14 -&gt; 12") == 2 and "data:image/png;base64," in html


def test_another_study_in_the_directory_is_refused(tmp_path):
    run(spec_file(tmp_path), tmp_path / "r")
    other = spec_file(tmp_path, params={**START, "d3": "8.1"}, name="other.toml")
    with pytest.raises(ResultsMismatch, match="params.d3"):
        run(other, tmp_path / "r")


def test_a_family_past_its_limit_is_a_timeout_row(tmp_path):
    """The real family in the sandbox, killed at its limit: a row with status timeout."""
    start = {f: Fraction(v) for f, v in START.items()}
    task = FamilyTask.between(start, {**start, "d1": Fraction("10.64")}, 1, "fam", 0.01)
    backend = make_backend("joblib", 1)
    try:
        rows = run_segments(tmp_path, [task], backend)
    finally:
        backend.close()
    row = rows[task.key]
    assert row["status"] == "timeout" and "0.08 s" in row["error"]
    assert explore.load_families(tmp_path)["status"].tolist() == ["timeout"]


def test_explore_families_prints_one_line_per_family(tmp_path, capsys, monkeypatch):
    import explore.cli
    import explore.family.run as fr
    monkeypatch.setattr(fr, "evaluate_family", fake_family)
    path = spec_file(tmp_path)
    assert explore.cli.main(["families", str(path), "--results", str(tmp_path / "r"),
                             "--no-progress"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert len(out) == 1 + 12 + 1 and out[-1].startswith("fam: 12 families (12 ok)")
    assert sum("14 -> 12" in line for line in out) == 2              # d1 up and down
    assert explore.cli.main(["families", str(path), "--results", str(tmp_path / "r"),
                             "--no-progress", "--format", "json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert len(rows) == 12 and all(isinstance(r["events"], list) for r in rows)


@pytest.mark.slow
def test_a_real_family_row(tmp_path):
    """One real family next to the 14-cusp design (where the 12 region ends along d1): its
    row against exact analyses of its two ends, and its events in the contract's form."""
    start = {**{f: Fraction(v) for f, v in START.items()}, "d1": Fraction("10.4"),
             "d2": Fraction("3.6562")}
    end = {**start, "d1": Fraction("10.425")}
    task = FamilyTask.between(start, end, 1, "fam", 300)
    row = evaluate_family(task)
    assert row["status"] == "ok"
    for values, key in ((start, "max_cusps_from"), (end, "max_cusps_to")):
        g = Geometry(*(values[f] for f in FIELDS))
        assert analyze(g, workers=1).max_cusps == row[key]
    assert (row["max_cusps_from"], row["max_cusps_to"]) == (12, 10)
    events = json.loads(row["events"])
    assert row["n_certified"] == sum(e["certified"] for e in events) >= 1
    changing = [e for e in events if e["max_cusps_before"] != e["max_cusps_after"]]
    assert [(e["max_cusps_before"], e["max_cusps_after"]) for e in changing] == [(12, 10)]
    for e in events:
        assert {"kind", "t_lo", "t_hi", "max_cusps_before", "max_cusps_after",
                "certified"} <= set(e)
        assert 0 <= Fraction(e["t_lo"]) <= Fraction(e["t_hi"]) <= 1

