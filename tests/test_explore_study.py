"""Running studies: schema, one row per geometry, statuses, equality with cuspcore.analyze,
kill + resume, timeouts, crashes, the dask backend, and the analysis helpers and CLI."""
import functools
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq
import pytest

import explore
from cuspcore import Geometry, MsolveTimeout, analyze
from explore.engine.evaluate import evaluate, orientation_results
from explore.dataset.rows import SCHEMA
from explore.dataset.store import ResultStore, StoreBusy

ROOT = Path(__file__).resolve().parents[1]

# ~20 small designs (fast to analyse); d3 = 9 never closes a triangle: those rows are invalid
SMALL = """
name = "small"
sampler = "random"
seed = 5
n = 20
decimals = 1
sigma = "both"
timeout = 60
batch_size = 2
[params]
A2x = { range = [5, 8] }
A3x = { values = [0, 1] }
A3y = { values = [4, 5, 6] }
d1 = { values = [3, 4, 5] }
d2 = { values = [3, 4] }
d3 = { values = [3, 4, 9] }
[constraints]
platform_triangle = false
"""

RESULT_COLUMNS = [c for c in SCHEMA.names if c not in ("elapsed_s", "row_digest")]


def write_spec(tmp, text=SMALL, **changes) -> Path:
    lines = [ln for ln in text.strip().splitlines()
             if ln.split("=")[0].strip() not in changes]
    head = [f"{k} = {v!r}".replace("'", '"') for k, v in changes.items()]
    path = Path(tmp) / "study.toml"
    path.write_text("\n".join(head + lines) + "\n")
    return path


def comparable(df: pd.DataFrame) -> dict:
    """geometry_id -> the row's deterministic columns, as plain Python values."""
    out = {}
    for rec in df[RESULT_COLUMNS].to_dict(orient="records"):
        clean = {}
        for k, v in rec.items():
            if hasattr(v, "tolist"):
                v = v.tolist()
            if isinstance(v, float) and math.isnan(v) or v is pd.NA:
                v = None
            clean[k] = v
        out[clean["geometry_id"]] = clean
    return out


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """An uninterrupted run of the small study (joblib, 2 workers)."""
    tmp = tmp_path_factory.mktemp("ref")
    spec = write_spec(tmp)
    report = explore.run_study(spec, results=tmp / "results", progress=False)
    return spec, report, explore.load(report.path)


def test_schema_rows_and_statuses(reference):
    spec, report, df = reference
    cands = explore.candidates(explore.load_spec(spec))
    assert report.total == len(cands) == 20 and report.computed == 20
    # read directly with pandas + pyarrow: the explicit schema, one row per geometry
    direct = pd.read_parquet(report.path, engine="pyarrow")
    assert len(direct) == 20 and direct["geometry_id"].is_unique
    assert pq.ParquetDataset(report.path).schema.equals(SCHEMA, check_metadata=False)
    assert list(df.columns) == SCHEMA.names
    assert list(df["geometry_id"]) == [c.geometry_id for c in cands]
    assert set(df["status"]) <= {"ok", "invalid", "error", "timeout"}
    for c, row in zip(cands, df.itertuples()):
        assert row.study == "small" and row.sigma == c.sigma and row.version
        assert row.A2x == c.values["A2x"] and row.A2x_float == float(c.values["A2x"])
        if c.invalid:
            assert row.status == "invalid" and row.error == c.invalid and row.error
            assert row.intervals is None and pd.isna(row.max_cusps)
    assert (df["status"] == "invalid").sum() >= 1 and (df["status"] == "ok").sum() >= 8


def test_rows_equal_cuspcore_analyze(reference):
    _, _, df = reference
    for row in df.itertuples():
        if row.status == "invalid":
            continue
        g = Geometry(row.A2x, row.A3x, row.A3y, row.d1, row.d2, row.d3, sigma=int(row.sigma))
        try:
            a = analyze(g, workers=1)
        except MsolveTimeout:
            pytest.fail("no timeouts expected for these small designs")
        except (ArithmeticError, RuntimeError) as exc:
            assert row.status == "error" and row.error.startswith(type(exc).__name__)
            continue
        assert row.status == "ok", row.error
        assert row.max_cusps == a.max_cusps and row.n_boundaries == len(a.boundaries)
        assert list(row.boundaries) == [p.value for p in a.boundaries]
        assert [dict(iv) for iv in row.intervals] == \
            [{"lo": iv.lo_float, "hi": iv.hi_float, "cusps": iv.cusps} for iv in a.intervals]


def test_resume_is_a_no_op_and_ids_never_duplicate(reference, tmp_path):
    spec, report, df = reference
    again = explore.run_study(spec, results=report.path.parent, progress=False)
    assert again.computed == 0 and again.skipped == 20
    assert comparable(explore.load(report.path)) == comparable(df)


def _session_processes(sid: int) -> list[int]:
    pids = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                fields = Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[3]) == sid and fields[0] != "Z":
                pids.append(int(entry))
    return pids


def test_kill_and_resume_equals_uninterrupted(reference, tmp_path):
    _, _, ref = reference
    spec = write_spec(tmp_path)
    results = tmp_path / "results"
    proc = subprocess.Popen([sys.executable, "-m", "explore", "run", str(spec), "--results",
                             str(results), "--no-progress"], cwd=ROOT, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    out = results / "small"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if out.is_dir() and any(p.name.startswith("part-") for p in out.iterdir()):
            break
        assert proc.poll() is None, proc.stderr.read().decode()
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGKILL)            # midway: the first batch is stored
    proc.wait()
    stored = explore.load(out)
    assert 0 < len(stored) < 20, "the kill should come midway"
    assert stored["geometry_id"].is_unique
    # a design's two orientations are one task, written together: never one without the other
    per_design = stored.groupby(["A2x", "A3x", "A3y", "d1", "d2", "d3"])["sigma"].apply(set)
    assert all(s == {1, -1} for s in per_design)
    # every visible file is a complete part; no worker or analysis outlives the killed run
    visible = sorted(p.name for p in out.iterdir() if not p.name.startswith((".", "_")))
    assert visible and all(n.startswith("part-") and n.endswith(".parquet") for n in visible)
    for name in visible:
        pq.read_table(out / name)
    deadline = time.monotonic() + 30
    while _session_processes(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not _session_processes(proc.pid), "orphan processes after SIGKILL"
    report = explore.run_study(spec, results=results, progress=False)
    assert report.skipped == len(stored) and report.computed == 20 - len(stored)
    resumed = explore.load(out)
    assert len(resumed) == 20 and resumed["geometry_id"].is_unique
    assert list(resumed["geometry_id"]) == list(ref["geometry_id"])
    assert comparable(resumed) == comparable(ref)
    assert not [p for p in out.iterdir() if p.name.startswith(".tmp-")]
    assert not list((out / "_staging").iterdir())


def test_sigterm_stores_the_rows_computed_and_exits_130(tmp_path):
    spec = write_spec(tmp_path, batch_size=1000, n=400)  # nothing written before the signal
    results = tmp_path / "results"
    proc = subprocess.Popen([sys.executable, "-m", "explore", "run", str(spec), "--results",
                             str(results), "--no-progress"], cwd=ROOT, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    time.sleep(10)                                      # start-up, then a few analyses
    proc.send_signal(signal.SIGTERM)
    err = proc.communicate(timeout=60)[1]
    assert proc.returncode == 130 and "interrupted" in err, err
    df = explore.load(results / "small")
    assert 0 < len(df) < 400 and df["geometry_id"].is_unique
    deadline = time.monotonic() + 30
    while _session_processes(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not _session_processes(proc.pid)


def test_tiny_timeout_gives_timeout_rows(tmp_path):
    spec = write_spec(tmp_path, timeout=0.001, n=4)
    report = explore.run_study(spec, results=tmp_path, progress=False)
    df = explore.load(report.path)
    assert len(df) == 4
    for row in df.itertuples():
        if row.status != "invalid":
            assert row.status == "timeout" and "timeout" in row.error
            assert row.intervals is None and row.elapsed_s < 5


def sleepy(slow: str, values, sigmas, timeout):
    """Sandbox work for the tests: the design whose A2x is ``slow`` hangs."""
    if values["A2x"] == slow:
        time.sleep(3600)
    return orientation_results(values, sigmas, timeout)


def segfault(values, sigmas, timeout):
    os.kill(os.getpid(), signal.SIGSEGV)


def kill_worker(victim: str, task):
    """Worker-side evaluate for the tests: the worker running ``victim`` dies."""
    if victim in task.key:
        os._exit(3)
    return evaluate(task)


def test_one_timeout_and_invalid_rows_the_rest_completes(tmp_path):
    spec = write_spec(tmp_path, timeout=6)
    cands = explore.candidates(explore.load_spec(spec))
    slow = next(c for c in cands if c.invalid is None).values["A2x"]
    t0 = time.monotonic()
    report = explore.run_study(spec, results=tmp_path, progress=False,
                               _evaluate=functools.partial(evaluate,
                                                           work=functools.partial(sleepy, slow)))
    assert time.monotonic() - t0 < 60
    df = explore.load(report.path)
    assert len(df) == 20
    hung = df[df["A2x"] == slow]
    assert len(hung) >= 1
    for row in hung.itertuples():
        if row.status != "invalid":
            assert row.status == "timeout"
            # both orientations of the design are one task with twice the limit
            assert row.error == ("exceeded the per-geometry timeout of 6 s (killed; "
                                 "2 orientations analysed together)")
            assert 6 <= row.elapsed_s < 11
    rest = df[df["A2x"] != slow]
    assert set(rest["status"]) <= {"ok", "invalid", "error"} and (rest["status"] == "ok").any()
    assert (df["status"] == "invalid").any() and df.loc[df.status == "invalid", "error"].all()


def test_crashes_become_error_rows(tmp_path):
    spec = write_spec(tmp_path, n=6)
    report = explore.run_study(spec, results=tmp_path / "a", progress=False,
                               _evaluate=functools.partial(evaluate, work=segfault))
    df = explore.load(report.path)
    computed = df[df["status"] != "invalid"]
    assert len(df) == 6 and (computed["status"] == "error").all()
    assert computed["error"].str.contains("signal 11").all()
    cands = [c for c in explore.candidates(explore.load_spec(spec)) if c.invalid is None]
    victim = cands[0].geometry_id
    # both orientations of a design are one task: the worker dies for both
    design = [c.geometry_id for c in cands if c.values == cands[0].values]
    assert len(design) == 2
    report = explore.run_study(spec, results=tmp_path / "b", progress=False,
                               _evaluate=functools.partial(kill_worker, victim))
    df = explore.load(report.path).set_index("geometry_id")
    assert len(df) == 6
    for gid in design:
        assert df.loc[gid, "status"] == "error"
        assert "worker process died" in df.loc[gid, "error"]
    others = df.drop(index=design)
    assert set(others["status"]) <= {"ok", "invalid", "error"}
    assert not others["error"].fillna("").str.contains("worker process died").any()


def test_dask_backend_gives_identical_rows(reference, tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    spec, _, ref = reference
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        report = explore.run_study(spec, results=tmp_path, scheduler=cluster.scheduler_address,
                                   progress=False)
    df = explore.load(report.path)
    assert list(df["geometry_id"]) == list(ref["geometry_id"])
    assert comparable(df) == comparable(ref)


def test_changed_spec_and_busy_store_are_refused(reference, tmp_path):
    spec, report, _ = reference
    other = write_spec(tmp_path, seed=99)
    with pytest.raises(explore.ResultsMismatch, match="seed: 5 in the stored study, 99 now"):
        explore.run_study(other, results=report.path.parent, progress=False)
    with ResultStore(report.path):
        with pytest.raises(StoreBusy):
            explore.run_study(spec, results=report.path.parent, progress=False)


def test_analysis_helpers(reference):
    _, report, df = reference
    iv = explore.intervals(df)
    ok = df[df["status"] == "ok"]
    assert list(iv.columns) == ["geometry_id", "interval", "lo", "hi", "cusps"]
    assert len(iv) == sum(len(v) for v in ok["intervals"])
    assert set(iv["geometry_id"]) == set(ok["geometry_id"])
    last = iv.groupby("geometry_id").tail(1)
    assert (last["hi"] == math.inf).all() and (iv["lo"] < iv["hi"]).all()
    best = explore.top(df, 3)
    assert len(best) == 3 and best["max_cusps"].iloc[0] == ok["max_cusps"].max()
    assert list(best["max_cusps"]) == sorted(best["max_cusps"], reverse=True)
    s = explore.summary(df)
    assert s["geometries"] == 20 and sum(s["status"].values()) == 20
    assert sum(s["max_cusps"].values()) == len(ok)
    assert s["elapsed_s"]["p50"] <= s["elapsed_s"]["p90"] <= s["elapsed_s"]["max"]


def test_cli_top_summary_and_verify(reference, monkeypatch, capsys):
    _, report, df = reference
    from explore.cli import main
    assert main(["top", str(report.path), "-n", "4", "--format", "csv"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 5 and lines[0].startswith("geometry_id,")
    assert main(["summary", str(report.path)]) == 0
    out = capsys.readouterr().out
    assert "status:" in out and "max_cusps:" in out and "p90" in out
    assert main(["top", str(report.path / "nope")]) == 2
    assert capsys.readouterr().err.startswith("explore: error:")

    # a stand-in for cuspcore.verify.verify: the command reports what the verifier says
    class Result:
        def __init__(self, ok):
            self.ok = ok

        def table(self):
            return "all checks passed" if self.ok else "parity check FAILED"

    import cuspcore.verify
    monkeypatch.setattr(cuspcore.verify, "verify", lambda g, **kw: Result(True))
    assert main(["verify", str(report.path), "--sample", "2", "--workers", "1"]) == 0
    out = capsys.readouterr().out
    assert "verified 2 of" in out and "stored row equals a fresh analysis" in out
    monkeypatch.setattr(cuspcore.verify, "verify", lambda g, **kw: Result(False))
    assert main(["verify", str(report.path), "--sample", "1", "--workers", "1",
                 "--no-compare"]) == 1
    assert "FAILED" in capsys.readouterr().out


TABLE_3 = [0, 2, 4, 2, 4, 6, 8, 6, 8, 6, 8, 6, 8, 6, 8, 6, 8, 10, 8, 6, 8, 6, 4]


@pytest.mark.slow
def test_paper_study_reproduces_table_3(tmp_path):
    report = explore.run_study(ROOT / "studies" / "paper.toml", results=tmp_path, progress=False)
    df = explore.load(report.path)
    assert list(df["sigma"]) == [1, -1] and (df["status"] == "ok").all()
    iv = explore.intervals(df)
    assert list(iv[iv["geometry_id"] == df["geometry_id"][0]]["cusps"]) == TABLE_3
    assert df["n_boundaries"].tolist() == [22, 20]


@pytest.mark.slow
def test_quickstart_through_the_cli(tmp_path):
    p = subprocess.run([sys.executable, "-m", "explore", "run", "studies/quickstart.toml",
                        "--results", str(tmp_path), "--no-progress"], cwd=ROOT,
                       capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stderr
    assert p.stdout.startswith("quickstart: 40 geometries")
    df = explore.load(tmp_path / "quickstart")
    assert len(df) == 40 and df["geometry_id"].is_unique
    p = subprocess.run([sys.executable, "-m", "explore", "top", str(tmp_path / "quickstart"),
                        "-n", "10"], cwd=ROOT, capture_output=True, text=True)
    assert p.returncode == 0 and len(p.stdout.strip().splitlines()) == 11
