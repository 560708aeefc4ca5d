"""A search after kills, on shared storages and with bad seeds: nothing lost, nothing mixed up.

The analyses are replaced by a deterministic stand-in (``fake_work``: a made-up ladder per
design, run in the real sandbox), so these tests exercise the search's own machinery (trials,
claims, recovery, seeds, storages) in seconds; tests/explore/test_search.py runs the real analyses.
"""
import functools
from fractions import Fraction
from pathlib import Path

import optuna
import pytest

import explore
from explore.dataset.meta import ResultsMismatch
from explore.engine.evaluate import evaluate
from explore.search import run as search_run
from explore.search.claims import Claims
from explore.search.run import default_storage, run_search
from explore.search.space import SearchSpace
from explore.search.spec import load_search
from explore.study.design import geometry_id
from explore.study.spec import StudySpecError

SPEC = """
name = "hunt"
decimals = 1
sigma = "both"
timeout = 60
batch_size = 2
workers = 1
[params]
A2x = {{ range = [5, 8] }}
A3x = {{ values = [0, 1] }}
A3y = {{ range = [4, 6] }}
d1 = {{ range = [3, 4] }}
d2 = {{ range = [3, 4] }}
d3 = {{ range = [3, 4] }}
[search]
strategy = "random"
budget = 2
seed = 1
{extra}
"""
SEED = {"A2x": "6.1", "A3x": "1", "A3y": "4.8", "d1": "3.7", "d2": "3.3", "d3": "3.8"}


def fake_work(failing: str, values, sigmas, timeout):
    """A made-up certified-looking result per orientation (even counts, one DV point); an
    error row for every design while the file ``failing`` exists."""
    for sigma in sigmas:
        if Path(failing).exists():
            yield {"status": "error", "error": "RuntimeError: stand-in failure",
                   "max_cusps": None, "n_boundaries": None, "boundaries": None,
                   "boundaries_exact": None, "intervals": None}
            continue
        m = 2 * (int(Fraction(values["A2x"]) * 10 + sigma) % 5)
        yield {"status": "ok", "error": None, "max_cusps": m, "n_boundaries": 1,
               "boundaries": [1.0], "boundaries_exact": [{"lo": "1", "hi": "1"}],
               "intervals": [{"lo": 0.0, "hi": 1.0, "cusps": 0},
                             {"lo": 1.0, "hi": None, "cusps": m}]}


def fake(tmp_path: Path):
    """The stand-in evaluation and the file that makes it fail."""
    flag = tmp_path / "failing"
    return functools.partial(evaluate, work=functools.partial(fake_work, str(flag))), flag


def spec_file(tmp_path: Path, extra: str = "", name: str = "hunt.toml", **fields) -> Path:
    text = SPEC.format(extra=extra)
    for key, value in fields.items():
        text = text.replace(f"{key} = 1\n", f"{key} = {value}\n", 1)
    path = tmp_path / name
    path.write_text(text)
    return path


def search(spec, results, **kw):
    work, _ = fake(Path(spec).parent)
    return run_search(spec, results=results, progress=False, _evaluate=work,
                      echo=kw.pop("echo", lambda line: None), **kw)


def seed_params(spec) -> dict:
    space = SearchSpace(load_search(spec).study)
    return space.params({k: Fraction(v) for k, v in SEED.items()})


def seed_ids():
    v = {k: Fraction(x) for k, x in SEED.items()}
    return {geometry_id(v, 1), geometry_id(v, -1)}


def test_a_kill_inside_ask_does_not_lose_the_seed(tmp_path):
    """Reproduced by a SIGKILL after optuna's ask popped the enqueued seed and wrote some of
    its parameters: the re-enqueued trial must carry the seed's intended parameters."""
    spec = spec_file(tmp_path)
    results = tmp_path / "r"
    search(spec, results, budget=1)
    study = optuna.load_study(study_name="hunt", storage=default_storage(results / "hunt"))
    study.enqueue_trial(seed_params(spec), user_attrs={"seed": "inline"})
    trial = study.ask()                                # popped the seed ...
    trial.suggest_int("A2x", 50, 80)                   # ... and the kill came here
    search(spec, results, budget=2)
    df = explore.load(results / "hunt")
    assert seed_ids() <= set(df["geometry_id"])
    ts = {t.number: t for t in study.get_trials()}
    assert ts[trial.number].state == optuna.trial.TrialState.FAIL
    requeued = [t for t in ts.values() if t.user_attrs.get("requeued_from") == trial.number]
    assert len(requeued) == 1 and requeued[0].params == seed_params(spec)
    assert requeued[0].user_attrs["seed"] == "inline"


def test_a_claim_held_by_a_failed_trial_does_not_block_the_design(tmp_path):
    storage = f"sqlite:///{tmp_path / 'shared.db'}"
    spec = spec_file(tmp_path)
    search(spec, tmp_path / "a", storage=storage, budget=1)
    study = optuna.load_study(study_name="hunt", storage=storage)
    dead = study.ask()                                 # another process's trial ...
    study.tell(dead, state=optuna.trial.TrialState.FAIL)   # ... failed on its recovery
    claims = Claims(storage, "hunt").open()
    first = geometry_id({k: Fraction(x) for k, x in SEED.items()}, 1)    # the claim's key
    assert claims.claim(first, dead.number, "a-dead-owner").owner == "a-dead-owner"
    claims.close()
    study.enqueue_trial(seed_params(spec))           # proposed again, by another process
    report = search(spec, tmp_path / "b", storage=storage, budget=1)
    assert report.duplicates == 0
    assert seed_ids() <= set(explore.load(tmp_path / "b" / "hunt")["geometry_id"])


def test_a_trial_killed_before_its_owner_was_recorded_does_not_stay_running(tmp_path,
                                                                              monkeypatch):
    storage = f"sqlite:///{tmp_path / 'shared.db'}"
    spec = spec_file(tmp_path)
    search(spec, tmp_path / "a", storage=storage, budget=1)
    study = optuna.load_study(study_name="hunt", storage=storage)
    orphan = study.ask()                               # killed before set_user_attr("owner")
    monkeypatch.setattr(search_run, "STALE_SECONDS", 0.0)
    search(spec, tmp_path / "b", storage=storage, budget=1)
    state = {t.number: t.state for t in study.get_trials()}[orphan.number]
    assert state == optuna.trial.TrialState.FAIL
    assert not [t for t in study.get_trials() if t.state == optuna.trial.TrialState.RUNNING]


def test_retried_designs_beyond_the_budget_are_recomputed_later(tmp_path):
    spec = spec_file(tmp_path)
    results = tmp_path / "r"
    _, failing = fake(tmp_path)
    failing.touch()
    search(spec, results, budget=4)
    failing.unlink()
    df = explore.load(results / "hunt")
    failed = df[df["status"] == "error"]
    assert len(failed) == 8
    for _ in range(3):                  # killed retries do not pile up trials
        search(spec, results, budget=1, retry="all")
    study = optuna.load_study(study_name="hunt", storage=default_storage(results / "hunt"))
    retries = [t for t in study.get_trials() if "retry_of" in t.user_attrs]
    assert len(retries) == 4            # one per failed design, never twice
    search(spec, results, budget=3)     # no --retry: the waiting retry trials still recompute
    df = explore.load(results / "hunt")
    assert (df["status"] == "ok").all() and df["geometry_id"].is_unique


def test_a_dataset_whose_storage_is_gone_is_refused(tmp_path):
    spec = spec_file(tmp_path)
    results = tmp_path / "r"
    search(spec, results, budget=2)
    (results / "hunt" / "_search.db").unlink()
    with pytest.raises(ResultsMismatch, match="does not hold"):
        search(spec, results, budget=1)
    other = f"sqlite:///{tmp_path / 'other.db'}"
    with pytest.raises(ResultsMismatch, match="does not hold"):
        search(spec, results, budget=1, storage=other)


def test_two_search_spaces_never_share_one_optuna_study(tmp_path):
    storage = f"sqlite:///{tmp_path / 'shared.db'}"
    search(spec_file(tmp_path), tmp_path / "a", storage=storage, budget=1)
    finer = spec_file(tmp_path, name="finer.toml")
    finer.write_text(finer.read_text().replace("decimals = 1", "decimals = 2"))
    with pytest.raises(ResultsMismatch, match=r"decimals: 1 in the stored study, 2 now"):
        search(finer, tmp_path / "b", storage=storage, budget=1)
    wider = spec_file(tmp_path, name="wider.toml")
    wider.write_text(wider.read_text().replace("range = [5, 8]", "range = [5, 9]"))
    with pytest.raises(ResultsMismatch, match=r"params.A2x.range"):
        search(wider, tmp_path / "c", storage=storage, budget=1)


@pytest.mark.parametrize("seed, message", [
    ('{ A2x = "6", A3x = "0", A3y = "5", d1 = "3", d2 = "3", d3 = "20" }',
     "d3 = 20 is outside the search range"),
    ('{ A2x = "6", A3x = "0", A3y = "5", d1 = "3", d2 = "3", d3 = "3.9" }', None),
    ('{ A2x = "-10", A3x = "0", A3y = "5", d1 = "3", d2 = "3", d3 = "3" }',
     "A2x = -10 is outside the search range"),
    ('{ A2x = "6", A3x = "2", A3y = "5", d1 = "3", d2 = "3", d3 = "3" }',
     "A3x = 2 is not one of the search's values"),
])
def test_a_seed_outside_the_search_is_refused_by_name(tmp_path, seed, message):
    spec = spec_file(tmp_path, extra=f"seed_from = [{seed}]")
    if message is None:
        search(spec, tmp_path / "r", budget=1)         # a feasible seed in range is evaluated
        return
    with pytest.raises(StudySpecError, match=f"^search.seed_from: the seed .*{message}"):
        search(spec, tmp_path / "r", budget=1)


def test_an_infeasible_seed_is_refused(tmp_path):
    bad = spec_file(tmp_path, name="bad.toml",
                    extra='seed_from = [{ A2x = "6", A3x = "0", A3y = "5", d1 = "3", d2 = "3", '
                          'd3 = "6.5" }]')
    bad.write_text(bad.read_text().replace("d3 = { range = [3, 4] }", 'd3 = { range = [3, 7] }'))
    with pytest.raises(StudySpecError, match="breaks the constraint platform_triangle"):
        search(bad, tmp_path / "r", budget=1)


def test_a_seed_sigma_the_search_does_not_evaluate_is_refused(tmp_path):
    spec = spec_file(tmp_path, extra='seed_from = [{ A2x = "6", A3x = "0", A3y = "5", '
                                     'd1 = "3", d2 = "3", d3 = "3", sigma = 7 }]')
    with pytest.raises(StudySpecError, match=r"search.seed_from\[0\].sigma"):
        load_search(spec)


def test_an_empty_seed_dataset_is_refused(tmp_path):
    spec = spec_file(tmp_path, extra=f'seed_from = ["{tmp_path / "empty"}"]')
    (tmp_path / "empty").mkdir()
    with pytest.raises(StudySpecError, match="no ok rows to seed from"):
        search(spec, tmp_path / "r", budget=1)


def test_new_seeds_on_resume_are_enqueued_and_said(tmp_path):
    spec = spec_file(tmp_path)
    results = tmp_path / "r"
    search(spec, results, budget=1)
    spec.write_text(spec.read_text().replace(
        "seed = 1\n", "seed = 1\nseed_from = [{ " + ", ".join(f'{k} = "{v}"'
                                                              for k, v in SEED.items()) + " }]\n"))
    said = []
    search(spec, results, budget=1, echo=said.append)
    assert "1 new seed design enqueued" in said
    assert seed_ids() <= set(explore.load(results / "hunt")["geometry_id"])
    said.clear()
    search(spec, results, budget=1, echo=said.append)      # the same seeds: nothing new
    assert not any("new seed" in line for line in said)


def test_a_search_file_given_to_run_is_one_line():
    root = Path(__file__).resolve().parents[2]
    with pytest.raises(StudySpecError, match="run it with `explore search`"):
        explore.run_study(root / "studies" / "search_many_cusps.toml", progress=False)


def test_a_huge_spec_file_is_refused_before_it_is_read():
    with pytest.raises(StudySpecError, match="at most 1048576 bytes"):
        explore.load_spec("/dev/zero")


@pytest.mark.parametrize("url, why", [
    ("sqlite:////dev/null", "is not a regular file"),
    ("sqlite://", "in-memory"),
    ("sqlite:///:memory:", "in-memory"),
    ("sqlite:////nonexistent-dir/x.db", "no such directory"),
])
def test_a_refused_storage_leaves_nothing_behind(tmp_path, url, why):
    with pytest.raises(StudySpecError, match=f"^storage: cannot use .*{why}"):
        search(spec_file(tmp_path), tmp_path / "r", storage=url)
    assert not (tmp_path / "r").exists()
    assert not Path("/dev/null-journal").exists()


def test_a_storage_file_that_is_not_a_database_is_refused(tmp_path):
    junk = tmp_path / "junk.db"
    junk.write_text("not a database")
    with pytest.raises(StudySpecError, match="is not an SQLite database"):
        search(spec_file(tmp_path), tmp_path / "r", storage=f"sqlite:///{junk}")


@pytest.mark.parametrize("folder", ["a?b", "x%41y", "sp ace"])
def test_the_default_storage_lives_inside_any_results_directory(tmp_path, folder):
    results = tmp_path / folder
    search(spec_file(tmp_path), results, budget=1)
    assert (results / "hunt" / "_search.db").is_file()
    assert len(list(tmp_path.iterdir())) == 2       # the spec and the results directory


def test_the_local_sampler_steps_as_the_spec_says(tmp_path):
    """The sampler's defaults are the [search] table's, and production passes the spec's."""
    from dataclasses import replace

    from explore.search.strategies import LocalSampler, make_sampler
    search = load_search(spec_file(tmp_path))           # no step, patience, startup given
    space = SearchSpace(search.study)
    default = LocalSampler(space)
    assert (default._step, default._patience, default._startup) == \
        (search.step, search.patience, search.startup) == (0.02, 8, 20)
    made = make_sampler(replace(search, strategy="local", step=0.003, patience=3, startup=1),
                        space, seed=1)
    assert (made._step, made._patience, made._startup) == (0.003, 3, 1)


def test_a_kill_inside_ask_on_a_shared_storage_is_recovered_by_its_own_directory(
        tmp_path, monkeypatch):
    """The trial exists without its owner while optuna's ask runs; the marker of that ask,
    left in the results directory by the kill, lets the directory's next run recover it at
    once (not after STALE_SECONDS)."""
    import datetime
    import json
    storage = f"sqlite:///{tmp_path / 'shared.db'}"
    spec = spec_file(tmp_path)
    search(spec, tmp_path / "a", storage=storage, budget=1)
    marker = tmp_path / "a" / "hunt" / search_run.ASKING
    marker.write_text(json.dumps({"time": datetime.datetime.now().isoformat()}))
    study = optuna.load_study(study_name="hunt", storage=storage)
    study.enqueue_trial(seed_params(spec), user_attrs={"seed": "inline"})
    orphan = study.ask()                               # the kill came before its owner
    monkeypatch.setattr(search_run, "ASK_GRACE", 0.0)
    search(spec, tmp_path / "a", storage=storage, budget=1)
    ts = {t.number: t for t in study.get_trials()}
    assert ts[orphan.number].state == optuna.trial.TrialState.FAIL
    assert not [t for t in ts.values() if t.state == optuna.trial.TrialState.RUNNING]
    assert seed_ids() <= set(explore.load(tmp_path / "a" / "hunt")["geometry_id"])
    assert not marker.exists()


def test_the_storage_adapter_works_on_the_installed_optuna(tmp_path):
    """Every private optuna call of explore.search.storage, on a real RDB storage, inside the
    tested version range."""
    from explore.search import storage as adapter
    lo, hi = adapter.TESTED
    major, minor = map(int, optuna.__version__.split(".")[:2])
    assert lo <= (major, minor) < hi
    study = adapter.open_study("s", adapter.sqlite_url(tmp_path / "s.db"),
                               optuna.samplers.RandomSampler(seed=1))
    study.enqueue_trial({"k": 3})
    trial = study.ask({"k": optuna.distributions.IntDistribution(0, 9)})
    adapter.set_system_attr(study, trial, "local:parent", 7)
    adapter.set_user_attr(study, trial, "owner", "me")
    frozen = adapter.trial_by_number(study, trial.number)
    assert frozen.system_attrs["local:parent"] == 7 and frozen.user_attrs["owner"] == "me"
    assert adapter.enqueued_params(frozen) == {"k": 3}
    adapter.record_identity(study, {"decimals": "2"})
    assert adapter.identity_of(study) == {"decimals": "2"}
    assert adapter.check_storage(adapter.sqlite_url(tmp_path / "s.db")) is None
