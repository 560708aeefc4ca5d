"""explore search: certified rows, resume after SIGKILL, shared storages (SQLite, PostgreSQL),
the [search] table, the objective, the local strategy, the search space's grid, and designs
claimed by another process."""
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import optuna
import pyarrow.parquet as pq
import pytest

import explore
from cuspcore import Geometry, analyze
from explore.search.objective import FAILED_VALUE, objective, tiebreak
from explore.search.run import default_storage, run_search
from explore.search.space import SearchSpace
from explore.dataset.store import part_files
from explore.search.strategies import LocalSampler

ROOT = Path(__file__).resolve().parents[2]
PY = sys.executable


def trials(path: Path, storage: str | None = None):
    storage = storage or default_storage(path)
    return optuna.load_study(study_name=path.name, storage=storage).get_trials()


def evaluated(ts):
    """Trials that own an evaluation (rows), i.e. not rejected, told or duplicates."""
    return [t for t in ts if "geometry_ids" in t.user_attrs and "duplicate_of" not in t.user_attrs
            and t.state == optuna.trial.TrialState.COMPLETE]


@pytest.fixture(scope="module")
def searched(tmp_path_factory, study_file):
    tmp = tmp_path_factory.mktemp("search")
    spec = study_file(tmp, "hunt", budget=10)
    report = run_search(spec, results=tmp / "results", progress=False)
    return spec, report


def test_search_rows_are_certified_study_rows(searched):
    spec, report = searched
    df = explore.load(report.path)
    assert report.evaluations == 10 and len(df) == 20 and df["geometry_id"].is_unique
    assert set(df["strategy"]) == {"local"} and df["trial"].notna().all()
    assert sorted(df["sample_index"]) == list(range(20))
    for row in df.sort_values("sample_index").head(6).itertuples():    # 3 designs re-analysed
        g = Geometry(row.A2x, row.A3x, row.A3y, row.d1, row.d2, row.d3, sigma=int(row.sigma))
        a = analyze(g, workers=1)
        assert row.status == "ok" and row.max_cusps == a.max_cusps
        assert [dict(iv) for iv in row.intervals] == \
            [{"lo": iv.lo_float, "hi": iv.hi_float, "cusps": iv.cusps} for iv in a.intervals]
    # the optimizer saw each design's objective, joined on geometry_id, nothing copied
    by_id = {r["geometry_id"]: r for r in df.to_dict("records")}
    for t in evaluated(trials(report.path)):
        rows = [by_id[g] for g in t.user_attrs["geometry_ids"]]
        assert {r["trial"] for r in rows} == {t.number}
        assert t.value == pytest.approx(objective(rows))
        assert set(t.user_attrs) <= {"owner", "strategy", "geometry_ids", "seed",
                                     "requeued_from", "retry_of"}
    # summary, top and verify work on a search unchanged
    assert explore.summary(df)["geometries"] == 20
    assert len(explore.top(df, 3)) == 3


def test_search_resume_adds_the_budget_and_tells_stored_designs(searched, tmp_path):
    spec, report = searched
    results = tmp_path / "results"
    shutil.copytree(report.path, results / "hunt", ignore=shutil.ignore_patterns("_lock"))
    again = run_search(spec, results=results, budget=4, progress=False)
    assert again.evaluations == 4 and again.rows == 28
    df = explore.load(results / "hunt")
    assert len(df) == 28 and df["geometry_id"].is_unique
    ts = trials(results / "hunt")
    owned = evaluated(ts)
    assert len(owned) == 14
    assert sorted(g for t in owned for g in t.user_attrs["geometry_ids"]) == \
        sorted(df["geometry_id"])


def test_search_sigkill_then_resume_loses_and_repeats_nothing(tmp_path, study_file, cli):
    spec = study_file(tmp_path, "hunt", budget=12, extra="")
    results = tmp_path / "results"
    out = results / "hunt"
    proc = subprocess.Popen([PY, "-m", "explore", "search", str(spec), "--results",
                             str(results), "--no-progress"], cwd=ROOT, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline:
        if out.is_dir() and sum(pq.read_metadata(p).num_rows for p in part_files(out)) >= 4:
            break
        assert proc.poll() is None, proc.stderr.read()
        time.sleep(0.1)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    before = trials(out)
    running = [t for t in before if t.state == optuna.trial.TrialState.RUNNING]
    # trials whose rows were written count as done, even when the kill came before their tell
    done_before = explore.load(out)["trial"].nunique()
    p = cli("explore", "search", spec, "--results", results, "--no-progress",
            "--budget", 12 - done_before)
    assert p.returncode == 0, p.stderr
    df = explore.load(out)
    ts = trials(out)
    owned = evaluated(ts)
    ids = [g for t in owned for g in t.user_attrs["geometry_ids"]]
    # no duplicate: each design evaluated by one trial, one row per orientation
    assert len(ids) == len(set(ids)) and df["geometry_id"].is_unique
    # no lost trial: every evaluated trial has its rows, every row its trial
    assert sorted(ids) == sorted(df["geometry_id"])
    assert set(df["trial"]) == {t.number for t in owned}
    assert len(owned) == 12 and len(df) == 24
    # trials left RUNNING by the kill were failed and re-enqueued (or told from their rows); a
    # sampler's proposal cut short inside ask (a partial set of parameters) is only failed
    assert not [t for t in ts if t.state == optuna.trial.TrialState.RUNNING]
    for t in running:
        now = next(x for x in ts if x.number == t.number)
        if now.state == optuna.trial.TrialState.FAIL:
            assert now.user_attrs.get("interrupted")
            complete = len(now.params) == 6 or "fixed_params" in now.system_attrs
            assert any(x.user_attrs.get("requeued_from") == t.number for x in ts) == complete
        else:
            assert now.state == optuna.trial.TrialState.COMPLETE


def two_searches(spec, tmp_path, storage: str) -> list:
    """Runs two `explore search` processes at once on one storage (each with its own results
    directory, r0 and r1) and returns their datasets."""
    procs = [subprocess.Popen([PY, "-m", "explore", "search", str(spec), "--results",
                               str(tmp_path / f"r{i}"), "--storage", storage, "--no-progress",
                               "--workers", "1"], cwd=ROOT, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for i in range(2)]
    for p in procs:
        _, err = p.communicate(timeout=600)
        assert p.returncode == 0, err
    return [explore.load(tmp_path / f"r{i}" / "hunt") for i in range(2)]


# the claims on a shared SQLite storage are also tested with stand-in analyses in
# tests/explore/test_search_recovery.py; this is the real thing, in the slow suite
@pytest.mark.slow
def test_two_searches_share_one_sqlite_storage(tmp_path, study_file):
    spec = study_file(tmp_path, "hunt", strategy="random", budget=6)
    storage = f"sqlite:///{tmp_path / 'shared.db'}"
    frames = two_searches(spec, tmp_path, storage)
    ids = [g for df in frames for g in df["geometry_id"]]
    assert len(ids) == len(set(ids)), "a design was evaluated by both processes"
    ts = optuna.load_study(study_name="hunt", storage=storage).get_trials()
    owners = {t.user_attrs["owner"] for t in evaluated(ts)}
    assert len(owners) == 2 and len(evaluated(ts)) == 12
    for t in ts:
        if "duplicate_of" in t.user_attrs:
            assert t.user_attrs["duplicate_of"] in {x.number for x in evaluated(ts)}


def _postgres():
    if not shutil.which("initdb") or not shutil.which("pg_ctl"):
        return None
    try:
        import psycopg  # noqa: F401
    except ImportError:
        return None
    return True


def test_two_searches_share_one_postgresql_storage(tmp_path, study_file, require):
    require(_postgres(), "Debian's postgresql (initdb, pg_ctl) and psycopg "
                         "(pip install 'cusp-explorer[postgres]')")
    import pwd
    import socket
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    import tempfile
    top = Path(tempfile.mkdtemp(prefix="explore-pg-"))      # pytest's tmp dirs are private
    os.chmod(top, 0o755)
    data = top / "pg"
    data.mkdir()
    run_as = []
    if os.geteuid() == 0:               # postgres refuses to run as root
        user = "postgres" if "postgres" in {u.pw_name for u in pwd.getpwall()} else "nobody"
        shutil.chown(data, user)
        run_as = ["runuser", "-u", user, "--"]
    subprocess.run(run_as + ["initdb", "-D", str(data), "-A", "trust", "-U", "explore"],
                   check=True, capture_output=True)
    subprocess.run(run_as + ["pg_ctl", "-D", str(data), "-o", f"-p {port} -k {data} -h 127.0.0.1",
                             "-w", "start", "-l", str(data / "log")], check=True,
                   capture_output=True)
    try:
        url = f"postgresql://explore@127.0.0.1:{port}/postgres"
        spec = study_file(tmp_path, "hunt", strategy="random", budget=4)
        ids = [g for df in two_searches(spec, tmp_path, url) for g in df["geometry_id"]]
        assert len(ids) == len(set(ids)) == 16
    finally:
        subprocess.run(run_as + ["pg_ctl", "-D", str(data), "-m", "immediate", "stop"],
                       capture_output=True)
        shutil.rmtree(top, ignore_errors=True)


@pytest.mark.parametrize("line, key", [
    ('strategy = "annealing"', "search.strategy"),
    ("budget = 0", "search.budget"),
    ('tiebreak = "height"', "search.tiebreak"),
    ("frobnicate = 1", "search.frobnicate"),
    ('seed_from = [{ A2x = "1" }]', "search.seed_from[0].A3x"),
    ("step = 2", "search.step"),
    ('storage = "results/x.db"', "search.storage"),
])
def test_bad_search_keys_are_one_line(tmp_path, study_text, cli, line, key):
    text = study_text("hunt", budget=3)
    name = line.split("=")[0].strip()
    text = "\n".join(ln for ln in text.splitlines() if not ln.startswith(name + " ")) + "\n" + line
    spec = tmp_path / "bad.toml"
    spec.write_text(text + "\n")
    p = cli("explore", "search", spec, "--results", tmp_path / "r")
    assert p.returncode == 2 and "Traceback" not in p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"explore: error: {key}"), p.stderr
    assert not (tmp_path / "r").exists()


def test_study_without_search_table_is_refused(tmp_path, study_text, cli):
    spec = tmp_path / "plain.toml"
    spec.write_text("n = 4\n" + study_text("hunt", budget=3).split("[search]")[0])
    p = cli("explore", "search", spec, "--results", tmp_path / "r")
    assert p.returncode == 2
    assert p.stderr.startswith("explore: error: search: ") and "no [search] table" in p.stderr


# -- the objective ----------------------------------------------------------------------------

def iv(lo, hi, n):
    return {"lo": lo, "hi": hi, "cusps": n}


def test_objective_is_lexicographic_with_the_tiebreaks():
    wide = [iv(0, 1, 0), iv(1, 2, 12), iv(2, None, 4)]           # 12 on ]1, 2[: relative 0.5
    narrow = [iv(0, 1, 0), iv(1, 1 + 1e-8, 12), iv(1 + 1e-8, None, 4)]
    ten = [iv(0, 1, 0), iv(1, 100, 10), iv(100, None, 4)]
    ok = lambda ivs: {"status": "ok", "max_cusps": max(i["cusps"] for i in ivs), "intervals": ivs}  # noqa: E731
    assert objective([ok(wide)]) > objective([ok(narrow)]) > objective([ok(ten)])
    assert 12 <= objective([ok(narrow)]) < 13 and 10 <= objective([ok(ten)]) < 11
    # width: log10 of the relative width over 12 decades
    assert tiebreak(wide, "width") == pytest.approx(0.999 * (1 + math.log10(0.5) / 12))
    assert tiebreak(narrow, "width") == pytest.approx(0.999 * (1 - 8 / 12), rel=1e-6)
    # gap: a 10 between two 12s ("dip"), relative width 1e-6: a near miss of 14
    dip = [iv(0, 1, 8), iv(1, 2, 12), iv(2, 2 + 2e-6, 10), iv(2 + 2e-6, 3, 12), iv(3, None, 4)]
    assert tiebreak(dip, "gap") == pytest.approx(0.999 * 0.5, rel=1e-5)
    # ... and the last death below the maximum, 2.5 below it at rho1 = 10 (relative 0.25)
    far = [iv(0, 5, 2), iv(5, 7.5, 4), iv(7.5, 10, 2), iv(10, 10.1, 4), iv(10.1, None, 0)]
    assert tiebreak(far, "gap") == pytest.approx(0.999 * -math.log10(0.25) / 12)
    assert tiebreak(wide, "gap") == 0.0     # no death below, no birth above its maximum
    # the best orientation counts; failed rows are worth FAILED_VALUE
    failed = {"status": "error", "max_cusps": None, "intervals": None}
    assert objective([failed, ok(ten)]) == objective([ok(ten)])
    assert objective([failed]) == FAILED_VALUE


# -- the local strategy -----------------------------------------------------------------------

def test_local_sampler_keeps_its_state_in_the_storage(tmp_path, study_file):
    spec = explore.load_spec(study_file(tmp_path, "hunt"))
    space = SearchSpace(spec)
    storage = f"sqlite:///{tmp_path / 'local.db'}"
    target = {"A2x": 66, "A3y": 50, "d1": 35, "d2": 35, "d3": 35}

    def f(params):        # a bowl on the grid: the sampler must walk to its bottom
        return -sum(abs(params[k] - v) for k, v in target.items())

    def run(n, seed):
        study = optuna.create_study(study_name="s", storage=storage, direction="maximize",
                                    load_if_exists=True,
                                    sampler=LocalSampler(space, startup=3, patience=3, seed=seed))
        for _ in range(n):
            t = study.ask(space.distributions())
            study.tell(t, f(t.params))
        return study
    run(30, 1)
    study = run(30, 2)            # a second process/run continues from the stored trials
    ts = study.get_trials()
    local = [t for t in ts if "local:parent" in t.system_attrs]
    assert len(local) >= 50
    assert all(ts[t.system_attrs["local:parent"]].value is not None for t in local)
    steps = [t.system_attrs["local:step"] for t in local]
    assert min(steps) < max(steps)                      # the step shrank on failures
    assert study.best_value > max(t.value for t in ts[:3])


def test_space_maps_exact_grid_points(tmp_path, study_file):
    from fractions import Fraction
    spec = explore.load_spec(study_file(tmp_path, "hunt"))
    space = SearchSpace(spec)
    params = {"A2x": 61, "A3x": "1", "A3y": 45, "d1": 33, "d2": 30, "d3": 40}
    values = space.values(params)
    assert values["A2x"] == Fraction(61, 10) and values["A3x"] == 1
    assert space.params(values) == params
    assert space.params({**values, "A2x": Fraction(611, 100)}) is None      # off the grid
    assert space.nearest({**values, "A2x": Fraction(611, 100)})["A2x"] == 61
    # the mirror canonical form: A3y < 0 with both orientations is the same pair of robots
    assert space.canonical({**values, "A3y": -values["A3y"]}) == values


def test_a_design_claimed_by_another_process_is_told_its_value(tmp_path, study_file):
    from explore.search.claims import Claims
    storage = f"sqlite:///{tmp_path / 'shared.db'}"
    seed = '\nseed_from = [{ A2x = "6.1", A3x = "1", A3y = "4.8", d1 = "3.7", d2 = "3.3", d3 = "3.8" }]\n'
    spec = study_file(tmp_path, "hunt", strategy="random", budget=1, extra=seed)
    first = run_search(spec, results=tmp_path / "a", storage=storage, progress=False)
    assert first.evaluations == 1
    study = optuna.load_study(study_name="hunt", storage=storage)
    (owner_trial,) = evaluated(study.get_trials())
    study.enqueue_trial(owner_trial.params)          # another process proposes the same design
    second = run_search(spec, results=tmp_path / "b", storage=storage, progress=False)
    assert second.duplicates == 1 and second.evaluations == 1
    dup = next(t for t in study.get_trials() if "duplicate_of" in t.user_attrs)
    assert dup.user_attrs["duplicate_of"] == owner_trial.number
    assert dup.value == owner_trial.value
    b = explore.load(tmp_path / "b" / "hunt")
    assert not set(b["geometry_id"]) & set(owner_trial.user_attrs["geometry_ids"])
    # the claims table: one owner per design; an owner's own earlier claim passes on
    claims = Claims(storage, "hunt").open()
    gid = owner_trial.user_attrs["geometry_ids"][0]
    assert claims.claim(gid, 999, "someone-else").trial == owner_trial.number
    mine = owner_trial.user_attrs["owner"]
    assert claims.claim(gid, 1000, mine).trial == 1000
    claims.close()
