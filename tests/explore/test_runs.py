"""Running studies: the schema, one row per geometry, statuses, equality with cuspcore.analyze,
kill + resume, SIGTERM, timeouts, crashes, retrying failed rows, a changed spec or a lost
_study.json on resume, backends (joblib, dask: identical rows; lost workers, a killed,
bad or unreachable scheduler), a million designs, and the paper's and quickstart studies."""
import functools
import math
import os
import signal
import socket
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
from explore.dataset.rows import SCHEMA, failure
from explore.dataset.store import ResultStore, StoreBusy, part_files

ROOT = Path(__file__).resolve().parents[2]
PY = sys.executable

RESULT_COLUMNS = [c for c in SCHEMA.names if c not in ("elapsed_s", "row_digest")]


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


def test_schema_rows_and_statuses(small_study):
    spec, report, df = small_study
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


def test_rows_equal_cuspcore_analyze(small_study):
    _, _, df = small_study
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
        assert row.max_cusps == a.max_cusps and row.n_boundaries == len(a.dv_points)
        assert list(row.boundaries) == [p.value for p in a.dv_points]
        assert [dict(iv) for iv in row.intervals] == \
            [{"lo": iv.lo_float, "hi": iv.hi_float, "cusps": iv.cusps} for iv in a.intervals]


def test_resume_is_a_no_op_and_ids_never_duplicate(small_study, tmp_path):
    spec, report, df = small_study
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


def test_kill_and_resume_equals_uninterrupted(study_file, small_study, tmp_path):
    _, _, ref = small_study
    spec = study_file(tmp_path)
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


def wait_for_work(proc, scratch: Path, done: int = 3, limit: float = 120):
    """Until ``done`` analyses have finished: each runs in a sandboxed child whose private
    directory ``explore-*`` (in the run's TMPDIR, ``scratch``) goes when it ends."""
    seen: set[str] = set()
    deadline = time.monotonic() + limit
    while time.monotonic() < deadline:
        now = {p.name for p in scratch.glob("explore-*")}
        seen |= now
        if len(seen - now) >= done:
            return
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.02)
    raise AssertionError(f"fewer than {done} analyses in {limit} s")


def test_sigterm_stores_the_rows_computed_and_exits_130(study_file, tmp_path):
    spec = study_file(tmp_path, batch_size=1000, n=400)  # nothing written before the signal
    results = tmp_path / "results"
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    proc = subprocess.Popen([sys.executable, "-m", "explore", "run", str(spec), "--results",
                             str(results), "--no-progress"], cwd=ROOT, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "TMPDIR": str(scratch)})
    wait_for_work(proc, scratch)                        # start-up, then a few analyses
    proc.send_signal(signal.SIGTERM)
    err = proc.communicate(timeout=60)[1]
    assert proc.returncode == 130 and "interrupted" in err, err
    df = explore.load(results / "small")
    assert 0 < len(df) < 400 and df["geometry_id"].is_unique
    deadline = time.monotonic() + 30
    while _session_processes(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not _session_processes(proc.pid)


def test_tiny_timeout_gives_timeout_rows(study_file, tmp_path):
    spec = study_file(tmp_path, timeout=0.001, n=4)
    report = explore.run_study(spec, results=tmp_path, progress=False)
    df = explore.load(report.path)
    assert len(df) == 4
    for row in df.itertuples():
        if row.status != "invalid":
            assert row.status == "timeout" and "timeout" in row.error
            assert row.intervals is None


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


def test_one_timeout_and_invalid_rows_the_rest_completes(study_file, tmp_path):
    spec = study_file(tmp_path, timeout=3)
    cands = explore.candidates(explore.load_spec(spec))
    slow = next(c for c in cands if c.invalid is None).values["A2x"]
    report = explore.run_study(spec, results=tmp_path, progress=False,
                               _evaluate=functools.partial(evaluate,
                                                           work=functools.partial(sleepy, slow)))
    df = explore.load(report.path)
    assert len(df) == 20
    hung = df[df["A2x"] == slow]
    assert len(hung) >= 1
    for row in hung.itertuples():
        if row.status != "invalid":
            assert row.status == "timeout"
            # both orientations of the design are one task with twice the limit
            assert row.error == ("exceeded the per-geometry timeout of 3 s (killed; "
                                 "2 orientations analysed together)")
            assert row.elapsed_s >= 3                 # killed at the limit, not before
    rest = df[df["A2x"] != slow]
    assert set(rest["status"]) <= {"ok", "invalid", "error"} and (rest["status"] == "ok").any()
    assert (df["status"] == "invalid").any() and df.loc[df.status == "invalid", "error"].all()


def test_crashes_become_error_rows(study_file, tmp_path):
    spec = study_file(tmp_path, n=6)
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


def test_changed_spec_and_busy_store_are_refused(study_file, small_study, tmp_path):
    spec, report, _ = small_study
    other = study_file(tmp_path, seed=99)
    with pytest.raises(explore.ResultsMismatch, match="seed: 5 in the stored study, 99 now"):
        explore.run_study(other, results=report.path.parent, progress=False)
    with ResultStore(report.path):
        with pytest.raises(StoreBusy):
            explore.run_study(spec, results=report.path.parent, progress=False)


# -- retrying failed rows --------------------------------------------------------------------

def failing(bad: set, values, sigmas, timeout):
    """Sandbox work for the tests: designs whose A2x is in ``bad`` fail (error)."""
    if values["A2x"] in bad:
        for _ in sigmas:
            yield failure("error", "RuntimeError: injected failure")
        return
    yield from orientation_results(values, sigmas, timeout)


def test_retry_replaces_failed_rows(tiny_study, tmp_path, values_of, quiet_load):
    spec, ref = tiny_study
    cands = explore.candidates(explore.load_spec(spec))
    bad = {cands[0].values["A2x"], cands[4].values["A2x"]}
    work = functools.partial(evaluate, work=functools.partial(failing, bad))
    results = tmp_path / "results"
    first = explore.run_study(spec, results=results, progress=False, _evaluate=work)
    n_bad = first.by_status["error"]
    assert n_bad >= 4 and f"{n_bad} failed rows are kept" in first.line()
    assert f"explore run {spec} --retry" in first.line()
    # timeouts only: nothing to do
    again = explore.run_study(spec, results=results, progress=False, retry="timeout")
    assert again.computed == 0 and again.by_status["error"] == n_bad
    fixed = explore.run_study(spec, results=results, progress=False, retry="all")
    assert fixed.computed == n_bad and fixed.retried == n_bad
    assert fixed.by_status == {"ok": 16} and "failed rows" not in fixed.line()
    df, problems = quiet_load(results / "tiny")
    assert not problems and len(df) == 16 and df["geometry_id"].is_unique
    assert values_of(df) == values_of(explore.load(ref))


def test_interrupted_retry_is_atomic_for_readers(tiny_study, tmp_path, monkeypatch, values_of,
                                                  quiet_load):
    spec, ref = tiny_study
    cands = explore.candidates(explore.load_spec(spec))
    bad = {cands[2].values["A2x"]}
    results = tmp_path / "results"
    explore.run_study(spec, results=results, progress=False,
                      _evaluate=functools.partial(evaluate, work=functools.partial(failing, bad)))
    path = results / "tiny"
    # a crash between writing the replacement and removing the old rows
    monkeypatch.setattr(ResultStore, "_rewrite", lambda self, part, rows: (_ for _ in ()).throw(
        KeyboardInterrupt()))
    with pytest.raises(KeyboardInterrupt):
        explore.run_study(spec, results=results, progress=False, retry="all")
    monkeypatch.undo()
    df, problems = quiet_load(path)                 # readers see the new rows, once
    assert not problems and len(df) == 16 and set(df["status"]) == {"ok"}
    assert values_of(df) == values_of(explore.load(ref))
    with ResultStore(path):                         # the next writer finishes the retry
        pass
    assert sum(pq.read_metadata(p).num_rows for p in part_files(path)) == 16


# -- a changed spec names its key; a deleted _study.json -------------------------------------

def test_mismatch_names_the_key_and_missing_meta_warns(tiny_study, tmp_path, copy_of):
    spec, _ = tiny_study
    path = copy_of(tiny_study, tmp_path)
    changed = tmp_path / "changed.toml"
    changed.write_text(spec.read_text().replace("A3y = { values = [4, 5, 6] }",
                                                "A3y = { values = [4, 5, 7] }"))
    with pytest.raises(explore.ResultsMismatch,
                       match=r"params.A3y.values: \[4, 5, 6\] in the stored study, \[4, 5, 7\] now"):
        explore.run_study(changed, results=path.parent, progress=False)
    # the timeout is not part of a design's identity
    slower = tmp_path / "slower.toml"
    slower.write_text(spec.read_text().replace("timeout = 60", "timeout = 90"))
    assert explore.run_study(slower, results=path.parent, progress=False).computed == 0
    (path / "_study.json").unlink()
    notes = []
    report = explore.run_study(spec, results=path.parent, progress=False, echo=notes.append)
    assert report.computed == 0 and (path / "_study.json").exists()
    assert any("_study.json is missing" in n for n in notes)
    (path / "_study.json").unlink()
    with pytest.raises(explore.ResultsMismatch, match="does not sample"):
        explore.run_study(changed, results=path.parent, progress=False)


# -- dask: a LocalCluster, and a real scheduler and workers as processes --------------------

def one_line(stderr: str) -> str:
    lines = [ln for ln in stderr.strip().splitlines() if ln.startswith("explore: error:")]
    assert len(lines) == 1 and "Traceback" not in stderr, stderr
    return lines[0]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def dask_cmd(*args):
    return [PY, "-m", "distributed.cli." + args[0], *args[1:]]


class DaskCluster:
    """A real `dask scheduler` and `dask worker` on 127.0.0.1, as separate processes."""

    def __init__(self, tmp_path):
        pytest.importorskip("dask.distributed")
        self.port = free_port()
        self.address = f"tcp://127.0.0.1:{self.port}"
        self.log = tmp_path
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        self.env = env
        self.scheduler = subprocess.Popen(
            dask_cmd("dask_scheduler", "--host", "127.0.0.1", "--port", str(self.port),
                     "--no-dashboard"), cwd=ROOT, env=env, start_new_session=True,
            stdout=subprocess.DEVNULL, stderr=open(tmp_path / "scheduler.log", "w"))
        self.workers = []
        self.add_worker()

    def add_worker(self):
        w = subprocess.Popen(
            dask_cmd("dask_worker", self.address, "--nthreads", "1", "--no-nanny",
                     "--no-dashboard"), cwd=ROOT, env=self.env, start_new_session=True,
            stdout=subprocess.DEVNULL, stderr=open(self.log / f"worker{len(self.workers)}.log", "w"))
        self.workers.append(w)
        from dask.distributed import Client
        with Client(self.address, timeout=60) as c:
            c.wait_for_workers(1, timeout=60)
        return w

    def stop(self):
        for p in [*self.workers, self.scheduler]:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()


@pytest.fixture
def cluster(tmp_path):
    c = DaskCluster(tmp_path)
    yield c
    c.stop()


def wait_for_rows(path: Path, at_least: int, proc, limit=240):
    deadline = time.monotonic() + limit
    while time.monotonic() < deadline:
        if path.is_dir() and part_files(path):
            if sum(pq.read_metadata(p).num_rows for p in part_files(path)) >= at_least:
                return
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.2)
    raise AssertionError("no rows written in time")


def test_dask_backend_gives_identical_rows(small_study, tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    spec, _, ref = small_study
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        report = explore.run_study(spec, results=tmp_path, scheduler=cluster.scheduler_address,
                                   progress=False)
    df = explore.load(report.path)
    assert list(df["geometry_id"]) == list(ref["geometry_id"])
    assert comparable(df) == comparable(ref)


def test_lost_dask_workers_are_not_timeouts(cluster, tmp_path, tiny_study, study_file, cli,
                                             values_of, quiet_load):
    spec = study_file(tmp_path, "tiny", batch_size=2)
    results = tmp_path / "results"
    proc = subprocess.Popen([PY, "-m", "explore", "run", str(spec), "--results", str(results),
                             "--scheduler", cluster.address, "--no-progress",
                             "--worker-wait", "5"], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    wait_for_rows(results / "tiny", 2, proc)
    cluster.workers[0].kill()                       # kill -9 the only worker
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 2, (out, err)
    assert "no dask workers connected to " + cluster.address in err
    assert one_line(err).startswith(f"explore: error: no dask workers connected to "
                                    f"{cluster.address} for 5 s")
    df, problems = quiet_load(results / "tiny")
    assert not problems and 0 < len(df) < 16
    assert set(df["status"]) == {"ok"}, "a design that never ran got a row"
    cluster.add_worker()                            # resume computes exactly the rest
    p = cli("explore", "run", spec, "--results", results, "--scheduler", cluster.address,
            "--no-progress")
    assert p.returncode == 0, p.stderr
    assert values_of(explore.load(results / "tiny")) == values_of(explore.load(tiny_study[1]))


def test_killed_dask_scheduler_is_one_line(cluster, tmp_path, study_file, quiet_load):
    spec = study_file(tmp_path, "tiny", n=32, batch_size=2)
    results = tmp_path / "results"
    proc = subprocess.Popen([PY, "-m", "explore", "run", str(spec), "--results", str(results),
                             "--scheduler", cluster.address, "--no-progress"], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wait_for_rows(results / "tiny", 2, proc)
    os.killpg(cluster.scheduler.pid, signal.SIGKILL)
    out, err = proc.communicate(timeout=180)
    assert proc.returncode == 2, (out, err)
    assert one_line(err).startswith("explore: error: lost the dask scheduler")
    df, problems = quiet_load(results / "tiny")
    assert not problems and len(df) >= 2 and set(df["status"]) == {"ok"}


def test_bad_and_unreachable_dask_scheduler(tmp_path, study_file, cli):
    spec = study_file(tmp_path, "tiny")
    p = cli("explore", "run", spec, "--results", tmp_path / "r", "--scheduler", "foo://bar")
    assert p.returncode == 2
    assert one_line(p.stderr).startswith("explore: error: scheduler: 'foo://bar' is not a dask")
    p = cli("explore", "run", spec, "--results", tmp_path / "r", "--scheduler",
            f"tcp://127.0.0.1:{free_port()}", "--connect-timeout", "3")
    assert p.returncode == 2
    assert one_line(p.stderr).startswith("explore: error: cannot connect to the dask scheduler")
    assert not (tmp_path / "r").exists(), "an unreachable scheduler left a directory behind"


# -- backends and statuses are checked ------------------------------------------------------

def test_unknown_backend_and_failure_status_are_refused():
    from explore.engine.backends import BackendError, make_backend
    with pytest.raises(BackendError, match="backend: must be one of joblib, dask"):
        make_backend("lokky", 2)
    with pytest.raises(ValueError, match="status"):
        failure("ok", "not a failure")
    p = subprocess.run([PY, "-O", "-c", "from explore.dataset.rows import failure; failure('bogus', 'x')"],
                       cwd=ROOT, capture_output=True, text=True)
    assert p.returncode == 1 and "ValueError: status" in p.stderr


# -- a million designs start at once ----------------------------------------------------------

def test_a_million_designs_show_progress_at_once(tmp_path, study_file):
    spec = study_file(tmp_path, "million")
    results = tmp_path / "results"
    proc = subprocess.Popen([PY, "-m", "explore", "run", str(spec), "--results", str(results)],
                            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    try:
        wait_for_rows(results / "tiny", 1, proc, limit=60)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        err = proc.communicate()[1]
    assert "/1000000" in err, err                   # the bar, with the study's size


# -- the paper's and quickstart studies (slow) -----------------------------------------------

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
