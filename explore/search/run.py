"""Run a search: optuna proposes designs on the study's exact grid, each evaluated by the study
machinery (backends, sandbox, Parquet store) and told back to optuna.

One path per trial: **ask** (optuna's sampler) -> **settle** (the constraints, the design's
canonical form and identity, the rows already stored, the claim on the design) -> **evaluate**
(the engine's shared loop, which writes the rows) -> **tell**.  ``_Search.tell`` is the only
place that tells optuna.  Every evaluated design becomes normal certified rows (the study
schema plus ``trial`` and ``strategy``), so ``explore.load``, ``top``, ``summary`` and
``verify`` work unchanged.  The optimizer sees ``objective(rows)`` (max_cusps, then a
tie-break); rows are never copied into optuna: trials carry the ``geometry_ids`` of their rows
(a join key) and the ``owner`` (the id of the results directory that evaluates them).

Guarantees:
* a design already stored in this dataset is told from its rows, never recomputed; a design
  claimed by another process sharing the storage is told the owner's value (``duplicate_of``);
* a failed, timed-out or invalid design is a row with its status and ``FAILED_VALUE`` for the
  optimizer; a proposal that breaks the study's constraints is told ``FAILED_VALUE`` without a
  row (``rejected``: nothing was evaluated);
* a killed search resumes without repeating or losing a trial: trials of this directory left
  RUNNING are told from their rows when the rows were written, else failed and re-enqueued
  (same parameters); a finished trial whose rows were lost with the batch in flight has them
  recomputed (no new trial).
"""
from __future__ import annotations

import datetime
import json
import time
import uuid
import warnings
from dataclasses import dataclass, field, replace
from fractions import Fraction
from pathlib import Path
from typing import Iterator

import optuna
from optuna.trial import TrialState

from ..dataset.frames import load, ranked
from ..dataset.meta import ResultsMismatch, check_identity, study_meta
from ..dataset.rows import FAILED, format_statuses
from ..dataset.store import ResultStore, scan
from ..engine.evaluate import Task, evaluate
from ..engine.loop import (Direct, Progress, echo_stderr, evaluate_tasks, open_results,
                           with_overrides)
from ..engine.run import check_retry, invalid_rows
from ..study.design import Candidate, exact_str, geometry_id
from ..study.identity import identity_changes
from ..study.spec import FIELDS, StudySpecError
from .claims import Claims
from .objective import FAILED_VALUE, objective
from .space import SearchSpace
from .spec import SearchSpec, load_search, search_identity
from .storage import (check_storage, enqueued_params, identity_of, open_study, record_identity,
                      set_user_attr, sqlite_url, trial_by_number)
from .strategies import make_sampler

__all__ = ["run_search", "SearchReport", "default_storage"]

MAX_PROPOSALS_PER_EVALUATION = 50     # rejected/duplicate proposals before the search gives up
STALE_SECONDS = 300.0     # a live process records a trial's owner within ms of asking it
ASK_GRACE = 5.0           # ... and within this many seconds even when its sampler is slow
ASKING = "_asking.json"   # in the results directory while this process is inside optuna's ask


@dataclass
class SearchReport:
    """What a search run did (``evaluations`` this run; the rest over the whole dataset)."""
    study: str
    path: Path
    storage: str
    strategy: str
    evaluations: int = 0
    told_from_rows: int = 0
    duplicates: int = 0
    rejected: int = 0
    requeued: int = 0
    recomputed: int = 0
    trials: int = 0
    rows: int = 0
    by_status: dict = field(default_factory=dict)
    best_max_cusps: int | None = None
    best_value: float | None = None
    wall_s: float = 0.0
    machinery_s: float = 0.0   # this run's own time: ask, candidates, claims, tell
    stopped: str = ""

    def line(self) -> str:
        st = format_statuses(self.by_status)
        best = "-" if self.best_max_cusps is None else self.best_max_cusps
        extra = [f"{n} {what}" for n, what in ((self.told_from_rows, "told from stored rows"),
                                                (self.duplicates, "claimed by another process"),
                                                (self.rejected, "rejected by the constraints"),
                                                (self.requeued, "interrupted trials re-enqueued"),
                                                (self.recomputed, "lost rows recomputed")) if n]
        text = (f"{self.study} ({self.strategy}): {self.evaluations} designs evaluated now"
                f"{' (' + ', '.join(extra) + ')' if extra else ''}; {self.rows} rows ({st}) in "
                f"{self.trials} trials; best max_cusps {best}; {self.wall_s:.1f} s -> {self.path}")
        return text + (f"\n{self.stopped}" if self.stopped else "")


def default_storage(path: Path) -> str:
    """The default optuna storage of a search dataset: an SQLite file inside it."""
    return sqlite_url((Path(path) / "_search.db").resolve())


class _Search:
    """One run of a search over one results directory (see the module docstring).  The
    constructor only stores its arguments; ``open()`` connects to the storage and reads the
    dataset."""

    def __init__(self, search: SearchSpec, store: ResultStore, storage: str, owner: str, echo,
                 redo: set, private: bool):
        self.search, self.spec = search, search.study
        self.store, self.storage, self.owner, self.echo, self.redo = store, storage, owner, \
            echo, redo
        self.private = private        # the storage is this directory's own: every trial is ours
        self.space = SearchSpace(search.study)
        self.asked: dict[int, optuna.Trial] = {}     # trials being evaluated, by number
        self.report = SearchReport(self.spec.name, store.path, storage, search.strategy)

    def open(self) -> "_Search":
        self.study = open_study(self.spec.name, self.storage,
                                optuna.samplers.RandomSampler(seed=self.search.seed))
        # a resumed run must not replay the proposals of the first one: the seed moves on
        seed = (self.search.seed + len(self.trials())) % 2 ** 32
        self.study.sampler = make_sampler(self.search, self.space, seed)
        self.claims = Claims(self.storage, self.spec.name).open()
        self.rows = {r["geometry_id"]: r for r in scan(self.store.path).rows}   # verified
        self.index = max((r["sample_index"] for r in self.rows.values()), default=-1) + 1
        self._check_study()
        return self

    def _check_study(self):
        """Refuse an optuna study of another search (shared storages hold one study per name)
        and a storage that does not hold this dataset's trials (a trial's number in a row means
        a trial of that storage)."""
        current = search_identity(self.spec)
        recorded = identity_of(self.study)
        if recorded is None:
            record_identity(self.study, current)
        else:
            changes = identity_changes(recorded, current)
            if changes:
                raise ResultsMismatch(f"storage {self.storage}: its search {self.spec.name!r} "
                                      f"searches another space: {'; '.join(changes)} (give the "
                                      "search another name, or another --storage)")
        numbered = sum(1 for r in self.rows.values() if r.get("trial") is not None)
        if numbered and not any(self.ours(t) for t in self.trials()):
            raise ResultsMismatch(
                f"{self.store.path}: holds {numbered} rows of search trials that the storage "
                f"{self.storage} does not hold (the dataset was searched with another storage, "
                "or its _search.db was removed); give that --storage, or --results DIR for a "
                "new dataset")

    def ours(self, t) -> bool:
        """True for a trial of this results directory."""
        owner = t.user_attrs.get("owner")
        return owner == self.owner or (self.private and owner is None)

    def close(self):
        self.claims.close()

    def trials(self, states=None) -> list:
        return self.study.get_trials(deepcopy=False, states=states)

    # -- designs and rows ----------------------------------------------------------------
    def candidates(self, params: dict) -> tuple[dict, list[Candidate]]:
        """The design of a trial's parameters (canonical form) and one candidate per
        orientation (``index`` is set when it is evaluated)."""
        values = self.space.canonical(self.space.values(params))
        strings = {f: exact_str(values[f]) for f in FIELDS}
        return values, [Candidate(-1, geometry_id(values, sigma), strings, sigma)
                        for sigma in self.spec.sigmas]

    def numbered(self, cands: list[Candidate]) -> tuple[Candidate, ...]:
        """The candidates with their evaluation order (``sample_index``)."""
        out = tuple(replace(c, index=self.index + i) for i, c in enumerate(cands))
        self.index += len(cands)
        return out

    def stored(self, ids: list[str]) -> list[dict] | None:
        """The stored rows of these geometries if all are stored (and not being retried)."""
        rows = [self.rows.get(g) for g in ids]
        if all(r is not None and r["geometry_id"] not in self.redo for r in rows):
            return rows
        return None

    def value(self, ids: list[str]) -> float:
        """The objective of a trial from the rows of its geometries."""
        return objective([self.rows[g] for g in ids], self.search.tiebreak)

    def task(self, cands: tuple[Candidate, ...], number: int) -> Task:
        return Task(cands, self.spec.name, self.spec.timeout, trial=number,
                    strategy=self.search.strategy)

    # -- the one place that tells optuna ---------------------------------------------------
    def tell(self, trial, value: float | None):
        """Finish ``trial`` (an optuna Trial or a trial number) with ``value``; None: FAIL."""
        if value is None:
            self.study.tell(trial, state=TrialState.FAIL)
        else:
            self.study.tell(trial, value)

    # -- recovery ----------------------------------------------------------------------
    def recover(self) -> list[Task]:
        """Tell or re-enqueue this directory's interrupted trials; the tasks that recompute
        the lost rows of finished trials."""
        redo = []
        self._claim_orphans()
        now = datetime.datetime.now()
        for t in self.trials():
            if not self.ours(t):
                # killed between ask and recording its owner: nobody would ever finish it
                stale = (t.state == TrialState.RUNNING and "owner" not in t.user_attrs
                         and t.datetime_start is not None
                         and (now - t.datetime_start).total_seconds() > STALE_SECONDS)
                if stale:
                    self._requeue(t)
                continue
            ids = t.user_attrs.get("geometry_ids", [])
            have = [self.rows.get(g) for g in ids]
            if t.state == TrialState.RUNNING:
                if ids and all(have):
                    self.tell(t.number, self.value(ids))
                else:
                    self._requeue(t)
            elif t.state == TrialState.COMPLETE and ids and not all(have):
                _, cands = self.candidates(t.params)
                missing = self.numbered([c for c, r in zip(cands, have) if r is None])
                redo.append(self.task(missing, t.number))
        return redo

    def _claim_orphans(self):
        """The trial a kill inside ``ask`` left without an owner is this directory's when the
        marker of that ask is still here: an ownerless RUNNING trial created after the marker,
        still ownerless ``ASK_GRACE`` seconds after its creation (a live process has recorded
        its owner by then), is failed and re-enqueued like any interrupted trial of ours."""
        marker = self.store.path / ASKING
        if not marker.exists():
            return
        since = datetime.datetime.fromisoformat(json.loads(marker.read_text())["time"])

        def orphans():
            return [t for t in self.trials((TrialState.RUNNING,))
                    if "owner" not in t.user_attrs and t.datetime_start is not None
                    and t.datetime_start >= since]
        found = orphans()
        if found:
            youngest = max(t.datetime_start for t in found)
            wait = ASK_GRACE - (datetime.datetime.now() - youngest).total_seconds()
            if wait > 0:
                time.sleep(wait)
            for t in orphans():
                if (datetime.datetime.now() - t.datetime_start).total_seconds() >= ASK_GRACE:
                    self._requeue(t)
        marker.unlink(missing_ok=True)

    def _ask(self, distributions) -> optuna.Trial:
        """optuna's ask, with this process's owner recorded on the trial; a marker in the
        results directory covers the moment the trial exists without its owner."""
        marker = self.store.path / ASKING
        marker.write_text(json.dumps({"time": datetime.datetime.now().isoformat()}))
        trial = self.study.ask(distributions)
        trial.set_user_attr("owner", self.owner)
        marker.unlink()
        return trial

    def _requeue(self, t):
        """Fail an interrupted trial and enqueue what it was to evaluate: the parameters it was
        enqueued with (a seed, a retry; never the partial set a kill inside ``ask`` left), or
        its parameters when the sampler had proposed all of them; a partial proposal of the
        sampler's is simply failed (the sampler proposes again).  The new trial is enqueued
        before the old one fails, and only once: a kill between the two leaves the old trial RUNNING, and the next recovery finds its
        successor (``requeued_from``) instead of losing it."""
        params = enqueued_params(t)
        if params is None and set(t.params) == set(self.space.distributions()):
            params = t.params           # a complete proposal of the sampler's
        if params is not None:
            if not any(x.user_attrs.get("requeued_from") == t.number for x in self.trials()):
                attrs = {k: t.user_attrs[k] for k in ("seed", "retry_of") if k in t.user_attrs}
                self.study.enqueue_trial(params, user_attrs={"requeued_from": t.number, **attrs})
            self.report.requeued += 1
        set_user_attr(self.study, t, "interrupted", True)
        self.tell(t.number, None)

    # -- seeds -------------------------------------------------------------------------
    def seed(self):
        """Enqueue the seed designs not tried yet (inline ones, then the best rows of each
        dataset).  An inline seed that is not a design of the search space is an error naming
        it; a dataset's row outside the space is skipped (said), a dataset with no ok row is an
        error."""
        s = self.search
        designs = [(d, "inline") for d in s.seeds]
        for path in s.seed_paths:
            if not Path(path).is_dir():
                raise StudySpecError(f"search.seed_from: {path}: no such results directory")
            best = ranked(load(path)).drop_duplicates(subset=list(FIELDS)).head(s.seed_top)
            if best.empty:
                raise StudySpecError(f"search.seed_from: {path}: no ok rows to seed from")
            designs += [({f: r[f] for f in FIELDS}, str(path)) for _, r in best.iterrows()]
        resumed, new = bool(self.trials()), 0
        for values, source in designs:
            params, why = self._seed_params(values)
            if params is None:
                if source == "inline":
                    raise StudySpecError(f"search.seed_from: the seed {_seed_text(values)}: {why}")
                self.echo(f"seed from {source} ({_seed_text(values)}): {why}; skipped")
                continue
            before = len(self.trials())
            self.study.enqueue_trial(params, user_attrs={"seed": source}, skip_if_exists=True)
            new += len(self.trials()) > before
        if resumed and new:
            self.echo(f"{new} new seed design{'s' if new > 1 else ''} enqueued")

    def _seed_params(self, values) -> tuple[dict | None, str]:
        """The trial parameters of a seed design, or None and why it is not in the space."""
        v = {f: Fraction(values[f]) for f in FIELDS}
        p = self.spec.params
        lengths = [f for f in ("A2x", "d1", "d2", "d3") if p[f].kind == "fixed"]
        if lengths and v[lengths[0]] != p[lengths[0]].value:
            k = p[lengths[0]].value / v[lengths[0]]    # counts do not depend on scale
            v = {f: x * k for f, x in v.items()}
        for f in FIELDS:
            if p[f].kind == "fixed" and v[f] != p[f].value:
                return None, (f"{f} = {exact_str(v[f])}, the search fixes it to "
                              f"{exact_str(p[f].value)}")
            if p[f].kind == "range" and not p[f].range[0] <= v[f] <= p[f].range[1]:
                lo, hi = p[f].range
                return None, (f"{f} = {exact_str(v[f])} is outside the search range "
                              f"[{exact_str(lo)}, {exact_str(hi)}]")
            if p[f].kind == "values" and v[f] not in p[f].values:
                return None, f"{f} = {exact_str(v[f])} is not one of the search's values"
        params = self.space.params(v) or self.space.nearest(v)
        why = self.space.violation(self.space.values(params))
        if why:
            return None, f"breaks the constraint {why}"
        return params, ""

    # -- the path of a trial -------------------------------------------------------------
    def proposals(self, budget: int, redo: list[Task]) -> Iterator[Task | Direct]:
        """The tasks of this run, pulled lazily (each proposal is asked when a worker is
        free, after the results told so far): the lost rows of finished trials first."""
        for task in redo:
            self.report.recomputed += 1
            yield task
        distributions = self.space.distributions()
        proposals, limit = 0, MAX_PROPOSALS_PER_EVALUATION * max(budget, 1)
        while self.report.evaluations < budget:
            if proposals >= limit:
                self.report.stopped = (f"stopped after {proposals} proposals that needed no "
                                       "evaluation (the strategy keeps proposing designs already "
                                       "known or outside the constraints)")
                return
            proposals += 1
            t0 = time.perf_counter()
            trial = self._ask(distributions)
            trial.set_user_attr("strategy", self.search.strategy)
            task = self.settle(trial)
            self.report.machinery_s += time.perf_counter() - t0
            if task is not None:
                yield task

    def settle(self, trial: optuna.Trial) -> Task | Direct | None:
        """Settle a trial without computing when possible (the constraints, the stored rows,
        another process's claim, telling it; an invalid design: told, and its rows to write,
        ``Direct``); else the task that evaluates it (it is told in ``on_rows``)."""
        values, cands = self.candidates(trial.params)
        why = self.space.violation(values)
        if why:
            trial.set_user_attr("rejected", why)
            self.tell(trial, FAILED_VALUE)
            self.report.rejected += 1
            return None
        ids = [c.geometry_id for c in cands]
        trial.set_user_attr("geometry_ids", ids)
        if "retry_of" in trial.user_attrs:     # enqueued by --retry: its failed rows are redone
            self.redo.update(g for g in ids if self.rows.get(g, {}).get("status") in FAILED)
        if self.stored(ids) is not None:
            self.tell(trial, self.value(ids))
            self.report.told_from_rows += 1
            return None
        claim = self.claims.claim(ids[0], trial.number, self.owner)
        if claim.owner != self.owner and \
                trial_by_number(self.study, claim.trial).state == TrialState.FAIL and \
                self.claims.take_over(ids[0], claim, trial.number, self.owner):
            claim = replace(claim, trial=trial.number, owner=self.owner)
        if claim.owner != self.owner:
            trial.set_user_attr("duplicate_of", claim.trial)
            other = trial_by_number(self.study, claim.trial)
            self.tell(trial, other.value if other.state == TrialState.COMPLETE else None)
            self.report.duplicates += 1
            return None
        todo = self.numbered([c for c in cands if c.geometry_id not in self.rows
                              or c.geometry_id in self.redo])
        self.report.evaluations += 1
        task = self.task(todo, trial.number)
        self.asked[trial.number] = trial
        if todo[0].invalid is not None:
            rows = invalid_rows(task)
            self.record(task, rows)
            return Direct(rows)
        return task

    def on_rows(self, task: Task, rows: list[dict]):
        """The engine buffered a task's rows (``record``, timed as the search's own work)."""
        t0 = time.perf_counter()
        self.record(task, rows)
        self.report.machinery_s += time.perf_counter() - t0

    def record(self, task: Task, rows: list[dict]):
        """Record a task's rows and tell its trial (a recomputation of a finished trial's lost
        rows tells nothing)."""
        for r in rows:
            self.rows[r["geometry_id"]] = r
            self.redo.discard(r["geometry_id"])
        trial = self.asked.pop(task.trial, None)
        if trial is not None:
            self.tell(trial, self.value(trial.user_attrs["geometry_ids"]))

    def run(self, budget: int, progress: bool, backend, work) -> SearchReport:
        redo = self.recover()
        self.seed()
        bar = Progress(budget, 0, self.store.best_max_cusps(), progress,
                       f"{self.spec.name} ({self.search.strategy})", unit="design",
                       per_task=True)
        try:
            evaluate_tasks(self.proposals(budget, redo), store=self.store, backend=backend,
                           batch_size=self.spec.batch_size, progress=bar, work=work,
                           replace_failed=True, on_rows=self.on_rows)
        finally:
            bar.close()
        r = self.report
        r.trials = len(self.trials())
        r.by_status = self.store.status_counts()
        r.rows = sum(r.by_status.values())
        r.best_max_cusps = self.store.best_max_cusps()
        r.best_value = max((t.value for t in self.trials((TrialState.COMPLETE,))), default=None)
        return r

    def enqueue_retries(self):
        """Enqueue one trial per design whose failed rows are retried (none twice: a retry
        trial still waiting from an earlier run is kept)."""
        waiting = {_key(enqueued_params(t) or {})
                   for t in self.trials((TrialState.WAITING,)) if "retry_of" in t.user_attrs}
        retried = {}
        for gid in sorted(self.redo):
            row = self.rows[gid]
            params = self.space.params({f: row[f] for f in FIELDS})
            if params is not None:
                retried.setdefault(tuple(sorted(params.items())), (params, row["trial"]))
        for key, (params, trial) in retried.items():
            if _key(params) not in waiting:
                self.study.enqueue_trial(params, user_attrs={"retry_of": trial})


def _key(params: dict) -> tuple:
    return tuple(sorted((k, str(v)) for k, v in params.items()))


def _seed_text(values) -> str:
    return ", ".join(f"{f}={exact_str(Fraction(values[f]))}" for f in FIELDS)


def run_search(spec, *, results: str | Path = "results", storage: str | None = None,
               budget: int | None = None, workers: int | None = None,
               backend: str | None = None, scheduler: str | None = None,
               progress: bool = True, retry: str | None = None, echo=echo_stderr,
               dask_options: dict | None = None, _evaluate=evaluate) -> SearchReport:
    """Run (or resume) the search of ``spec`` (a study file with a ``[search]`` table, its
    ``StudySpec`` or a ``SearchSpec``) for ``budget`` more evaluated designs (default: the
    spec's); rows go to ``results/<name>/``, trials to ``storage`` (an SQLAlchemy URL; default
    ``default_storage``).  ``retry`` ('all', 'error', 'timeout') re-evaluates this dataset's
    failed designs first, as new trials.  Raises like ``run_study``."""
    t0 = time.monotonic()
    search = load_search(spec)
    statuses = check_retry(retry)
    study = with_overrides(search.study, workers, backend, scheduler)
    search = replace(search, study=study)
    budget = search.budget if budget is None else budget
    path = Path(results) / study.name
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    given = storage or search.storage
    if given is not None:           # checked before the dataset's directory is created
        problem = check_storage(given)
        if problem is not None:
            raise StudySpecError(f"storage: cannot use {given}: {problem}")
    with open_results(path, study, echo, dask_options) as (store, pools):
        meta = check_identity(store, search_identity(study),
                              {**study_meta(study), "search_owner": uuid.uuid4().hex}, echo)
        own = default_storage(path)
        storage = given or own
        redo = store.failed_ids(statuses) if statuses else set()
        run = _Search(search, store, storage, meta["search_owner"], echo, redo,
                      private=storage == own)
        run.open()
        try:
            run.enqueue_retries()
            report = run.run(budget, progress, pools.current, _evaluate)
        finally:
            run.close()
    report.wall_s = time.monotonic() - t0
    return report
