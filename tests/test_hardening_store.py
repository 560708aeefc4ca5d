"""Issue 9 (hardening), results and runs: each test reproduces one defect that was found and
checks that it is gone.  Named after the item of the issue."""
import functools
import os
import random
import shutil
import signal
import socket
import subprocess
import sys
import time
import tracemalloc
import warnings
from pathlib import Path

import pyarrow.parquet as pq
import pytest

import explore
from explore.study.design import iter_candidates, study_size
from explore.engine.evaluate import evaluate, orientation_results
from explore.dataset.rows import failure
from explore.dataset.store import DAMAGED, STAGING, DatasetWarning, ResultStore, part_files, scan

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable

# 8 designs x 2 orientations of small, fast robots (no invalid one)
TINY = """
name = "tiny"
sampler = "random"
seed = 3
n = {n}
decimals = 1
sigma = "both"
timeout = 60
batch_size = {batch}
[params]
A2x = {{ range = [5, 8] }}
A3x = {{ values = [0, 1] }}
A3y = {{ values = [4, 5, 6] }}
d1 = {{ values = [3, 4] }}
d2 = {{ values = [3, 4] }}
d3 = {{ values = [3, 4] }}
"""


def tiny(tmp_path, n=16, batch=4, name="tiny.toml") -> Path:
    path = tmp_path / name
    path.write_text(TINY.format(n=n, batch=batch))
    return path


def values_of(df):
    """Every column but timing and digest, per geometry (what a reader relies on)."""
    keep = [c for c in df.columns if c not in ("elapsed_s", "row_digest")]
    return {r["geometry_id"]: repr([r[c] for c in keep]) for r in df.to_dict("records")}


def quiet_load(path):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        df = explore.load(path)
    return df, [str(w.message) for w in caught if issubclass(w.category, DatasetWarning)]


def cli(*args, timeout=300, **kw):
    return subprocess.run([PY, "-m", "explore", *map(str, args)], cwd=ROOT, capture_output=True,
                          text=True, timeout=timeout, **kw)


def one_line(stderr: str) -> str:
    lines = [ln for ln in stderr.strip().splitlines() if ln.startswith("explore: error:")]
    assert len(lines) == 1 and "Traceback" not in stderr, stderr
    return lines[0]


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """A complete tiny study (16 rows): its spec and results directory."""
    tmp = tmp_path_factory.mktemp("tiny")
    spec = tiny(tmp)
    report = explore.run_study(spec, results=tmp / "results", progress=False)
    assert report.total == 16 and report.by_status == {"ok": 16}
    return spec, report.path


def copy_of(study, tmp_path) -> Path:
    _, path = study
    target = tmp_path / "results" / path.name
    shutil.copytree(path, target, ignore=shutil.ignore_patterns("_lock"))
    return target


# -- item 1: lost dask workers ------------------------------------------------------------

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


def test_issue9_item1_lost_dask_workers_are_not_timeouts(cluster, tmp_path, study):
    spec = tiny(tmp_path, batch=2)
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
    p = cli("run", spec, "--results", results, "--scheduler", cluster.address, "--no-progress")
    assert p.returncode == 0, p.stderr
    assert values_of(explore.load(results / "tiny")) == values_of(explore.load(study[1]))


# -- item 2: failed rows can be retried -----------------------------------------------------

def failing(bad: set, values, sigmas, timeout):
    """Sandbox work for the tests: designs whose A2x is in ``bad`` fail (error)."""
    if values["A2x"] in bad:
        for _ in sigmas:
            yield failure("error", "RuntimeError: injected failure")
        return
    yield from orientation_results(values, sigmas, timeout)


def test_issue9_item2_retry_replaces_failed_rows(study, tmp_path):
    spec, ref = study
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


def test_issue9_item2_retry_is_atomic_for_readers(study, tmp_path, monkeypatch):
    spec, ref = study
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


# -- item 3: a flipped byte never changes what is read --------------------------------------

def test_issue9_item3_bit_flips_are_detected(study, tmp_path):
    path = copy_of(study, tmp_path)
    ref = values_of(explore.load(path))
    part = part_files(path)[0]
    data = part.read_bytes()
    rng = random.Random(7)
    positions = sorted(rng.sample(range(len(data)), min(200, len(data))))
    identical = reported = 0
    for pos in positions:
        flipped = bytearray(data)
        flipped[pos] ^= 1 << rng.randrange(8)
        part.write_bytes(bytes(flipped))
        df, problems = quiet_load(path)
        got = values_of(df)
        if any(part.name in p for p in problems):
            reported += 1
            # what is still returned is exactly what was written
            assert all(got[g] == ref[g] for g in got), f"byte {pos}: different values read"
        else:
            assert got == ref, f"byte {pos}: different values read back without a report"
            identical += 1
    part.write_bytes(data)
    assert identical + reported == len(positions) and reported > 0


def test_issue9_item3_odd_counts_are_corruption(study):
    """A row whose values agree with its digest but that no certified analysis produces (an
    odd count, max_cusps not the maximum) is refused too."""
    from explore.dataset.rows import row_problem
    from explore.dataset.store import _sealed_table
    row = scan(study[1]).rows[0]
    odd = {**row, "intervals": [dict(iv) for iv in row["intervals"]]}
    odd["intervals"][1]["cusps"] += 1
    assert "odd" in row_problem(_sealed_table([odd]).to_pylist()[0])
    wrong_max = {**row, "max_cusps": row["max_cusps"] + 2}
    assert "max_cusps" in row_problem(_sealed_table([wrong_max]).to_pylist()[0])
    assert row_problem(_sealed_table([row]).to_pylist()[0]) is None


# -- item 4: truncated or garbage part files ------------------------------------------------

@pytest.mark.parametrize("damage", ["truncate", "garbage"])
def test_issue9_item4_damaged_part_is_one_line_and_recomputed(study, tmp_path, damage):
    spec, ref = study
    path = copy_of(study, tmp_path)
    part = part_files(path)[1]
    held = pq.read_table(part).column("geometry_id").to_pylist()
    if damage == "truncate":
        part.write_bytes(part.read_bytes()[: part.stat().st_size // 2])
    else:
        part.write_bytes(os.urandom(part.stat().st_size))
    df, problems = quiet_load(path)
    assert len(df) == 16 - len(held) and len(problems) == 1
    assert problems[0].startswith(f"{part}: damaged") and "recomputes its designs" in problems[0]
    for cmd in (["summary", path], ["top", path]):
        p = cli(*cmd)
        assert p.returncode == 0 and "Traceback" not in p.stderr
        warn = [ln for ln in p.stderr.splitlines() if ln.startswith("explore: warning:")]
        assert len(warn) == 1 and str(part) in warn[0]
    p = cli("run", spec, "--results", path.parent, "--no-progress")
    assert p.returncode == 0, p.stderr
    assert f"{part}: damaged" in p.stderr and f"moved to {DAMAGED}/" in p.stderr
    assert f"{len(held)} computed now" in p.stdout
    assert (path / DAMAGED / part.name).exists()
    df, problems = quiet_load(path)
    assert not problems and values_of(df) == values_of(explore.load(ref))


# -- item 5: copied parts and foreign files -------------------------------------------------

def test_issue9_item5_copied_part_and_foreign_file(study, tmp_path):
    path = copy_of(study, tmp_path)
    first = part_files(path)[0]
    copy = path / "part-000099-0badc0de.parquet"
    shutil.copy(first, copy)
    pq.write_table(pq.read_table(first).drop_columns(["row_digest"]).slice(0, 2),
                   path / "notes.parquet")
    df, problems = quiet_load(path)
    assert len(df) == 16 and df["geometry_id"].is_unique
    kinds = sorted(p.split(": ")[1].split(" ")[0] for p in problems)
    assert kinds == ["duplicate", "foreign"], problems
    p = cli("summary", path)
    assert p.returncode == 0 and "16 geometries" in p.stdout
    assert len([ln for ln in p.stderr.splitlines() if ln.startswith("explore: warning:")]) == 2
    with ResultStore(path) as store:                # the writer removes the copy
        assert any("duplicate rows removed" in r for r in store.repairs)
    assert not copy.exists()


# -- item 6: a glob of the dataset never sees a half-written file ---------------------------

def test_issue9_item6_duckdb_glob_after_a_kill(study, tmp_path):
    duckdb = pytest.importorskip("duckdb")
    path = copy_of(study, tmp_path)
    # what a writer killed mid-batch leaves behind
    (path / STAGING).mkdir(exist_ok=True)
    (path / STAGING / "0123abcd.parquet").write_bytes(b"PAR1 half a file")
    query = f"SELECT count(*) FROM read_parquet('{path}/*.parquet')"
    n = duckdb.connect().execute(query).fetchall()[0][0]
    assert n == 16
    assert "_staging" in (ROOT / "results" / "README.md").read_text()


# -- item 9: dask scheduler failures --------------------------------------------------------

def test_issue9_item9_killed_scheduler_is_one_line(cluster, tmp_path):
    spec = tiny(tmp_path, n=32, batch=2)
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


def test_issue9_item9_bad_and_unreachable_scheduler(tmp_path):
    spec = tiny(tmp_path)
    p = cli("run", spec, "--results", tmp_path / "r", "--scheduler", "foo://bar")
    assert p.returncode == 2
    assert one_line(p.stderr).startswith("explore: error: scheduler: 'foo://bar' is not a dask")
    p = cli("run", spec, "--results", tmp_path / "r", "--scheduler",
            f"tcp://127.0.0.1:{free_port()}", "--connect-timeout", "3")
    assert p.returncode == 2
    assert one_line(p.stderr).startswith("explore: error: cannot connect to the dask scheduler")
    assert not (tmp_path / "r").exists(), "an unreachable scheduler left a directory behind"


# -- item 10: which key changed; a deleted _study.json --------------------------------------

def test_issue9_item10_mismatch_names_the_key_and_missing_meta_warns(study, tmp_path):
    spec, _ = study
    path = copy_of(study, tmp_path)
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


# -- item 11: small defects -----------------------------------------------------------------

def test_issue9_item11_unknown_backend_and_checked_status():
    from explore.engine.backends import BackendError, make_backend
    with pytest.raises(BackendError, match="backend: must be one of joblib, dask"):
        make_backend("lokky", 2)
    with pytest.raises(ValueError, match="status"):
        failure("ok", "not a failure")
    p = subprocess.run([PY, "-O", "-c", "from explore.dataset.rows import failure; failure('bogus', 'x')"],
                       cwd=ROOT, capture_output=True, text=True)
    assert p.returncode == 1 and "ValueError: status" in p.stderr


# -- item 12: a million designs start at once, in flat memory -------------------------------

MILLION = TINY.replace("n = {n}", "n = 1000000").replace("decimals = 1", "decimals = 6") \
    .replace("batch_size = {batch}", "batch_size = 1")


def test_issue9_item12_designs_are_lazy_and_memory_is_flat(tmp_path):
    spec = explore.parse_spec(__import__("tomllib").loads(MILLION.replace("{{", "{")
                                                          .replace("}}", "}")))
    t0 = time.monotonic()
    assert study_size(spec) == 1_000_000
    stream = iter_candidates(spec)
    first = next(stream)
    assert first.index == 0 and time.monotonic() - t0 < 5

    def peak(count):
        tracemalloc.start()
        for _, _ in zip(range(count), iter_candidates(spec)):
            pass
        top = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        return top
    small, large = peak(2_000), peak(20_000)
    # only duplicate detection grows: well under 200 bytes per design (a design's objects
    # take ~2 KB, which is what a list of candidates cost)
    assert (large - small) / 18_000 < 200, (small, large)


def test_issue9_item12_a_million_designs_show_progress_at_once(tmp_path):
    spec = tmp_path / "million.toml"
    spec.write_text(MILLION.replace("{{", "{").replace("}}", "}"))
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
