"""Run a search: optuna proposes designs on the study's exact grid, each evaluated by the study
machinery (backends, sandbox, Parquet store) and told back to optuna.

The loop is ask -> build the candidate (constraints, mirror canonical form, identity) ->
claim it -> evaluate through the shared ``evaluate_tasks`` loop -> write its rows -> tell.
Every evaluated design becomes normal certified rows (the study schema plus ``trial`` and
``strategy``), so ``explore.load``, ``top``, ``summary`` and ``verify`` work unchanged.  The
optimizer sees ``objective(rows)`` (max_cusps, then a tie-break); rows are never copied into
optuna: trials carry the ``geometry_ids`` of their rows (a join key) and the ``owner`` (the id of
the results directory that evaluates them).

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

import time
import uuid
import warnings
from dataclasses import dataclass, field, replace
from fractions import Fraction
from pathlib import Path
from typing import Iterator

import optuna
from optuna.trial import TrialState

from .analysis import load, max_cusps_width
from .claims import Claims, engine_for
from .design import Candidate, exact_str, geometry_id
from .evaluate import Task, evaluate
from .meta import search_identity
from .objective import FAILED_VALUE, objective
from .rows import FAILED, identity
from .runner import (RETRY_KINDS, Progress, check_identity, echo_stderr, evaluate_tasks,
                     invalid_row, open_results, study_meta, with_overrides)
from .space import SearchSpace
from .spec import FIELDS, StudySpec, StudySpecError, load_spec
from .store import scan
from .strategies import make_sampler

__all__ = ["run_search", "SearchReport", "default_storage"]

MAX_PROPOSALS_PER_EVALUATION = 50     # rejected/duplicate proposals before the search gives up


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
        st = ", ".join(f"{v} {k}" for k, v in sorted(self.by_status.items()))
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
    return f"sqlite:///{(Path(path) / '_search.db').resolve()}"


def _optuna_study(spec: StudySpec, storage: str, space: SearchSpace) -> optuna.Study:
    s = spec.search
    kwargs = {"connect_args": {"timeout": 60}} if storage.startswith("sqlite") else {}
    study = _racing(lambda: optuna.create_study(
        study_name=spec.name, storage=optuna.storages.RDBStorage(storage, engine_kwargs=kwargs),
        direction="maximize", load_if_exists=True,
        sampler=optuna.samplers.RandomSampler(seed=s.seed)))
    # a resumed run must not replay the proposals of the first one: the seed moves on
    seed = (s.seed + len(study.get_trials(deepcopy=False))) % 2 ** 32
    study.sampler = make_sampler(s.strategy, space, seed=seed, startup=s.startup,
                                 step=s.step, patience=s.patience)
    return study


def _racing(make, attempts: int = 10):
    """``make()``, retried while another process is creating the same database schema (two
    searches started together on a new storage race to create its tables)."""
    import sqlalchemy
    for i in range(attempts):
        try:
            return make()
        except sqlalchemy.exc.DBAPIError:
            if i == attempts - 1:
                raise
            time.sleep(0.5 + i)


class _Search:
    """One run of a search over one results directory (see the module docstring)."""

    def __init__(self, spec: StudySpec, store, storage: str, owner: str, echo, redo: set,
                 private: bool):
        self.spec, self.store, self.echo, self.owner, self.redo = spec, store, echo, owner, redo
        self.private = private        # the storage is this directory's own: every trial is ours
        self.direct: list[dict] = []  # rows of invalid designs, written without computation
        self.space = SearchSpace(spec)
        self.strategy = spec.search.strategy
        self.study = _optuna_study(spec, storage, self.space)
        self.claims = _racing(lambda: Claims(storage, spec.name))
        self.rows = {r["geometry_id"]: r for r in scan(store.path).rows}   # verified
        self.index = max((r["sample_index"] for r in self.rows.values()), default=-1) + 1
        self.pending: dict[str, tuple] = {}      # task key -> (trial or None, candidates)
        self.report = SearchReport(spec.name, store.path, storage, self.strategy)

    # -- designs and rows ----------------------------------------------------------------
    def candidates(self, params: dict) -> tuple[dict, list[Candidate]]:
        """The design of a trial's parameters (canonical form) and one candidate per
        orientation (``index`` is set when it is evaluated)."""
        values = self.space.canonical(self.space.values(params))
        strings = {f: exact_str(values[f]) for f in FIELDS}
        return values, [Candidate(-1, geometry_id(values, sigma), strings, sigma)
                        for sigma in self.spec.sigmas]

    def numbered(self, cands: list[Candidate]) -> list[Candidate]:
        """The candidates with their evaluation order (``sample_index``)."""
        out = [replace(c, index=self.index + i) for i, c in enumerate(cands)]
        self.index += len(cands)
        return out

    def stored(self, cands) -> list[dict] | None:
        """The stored rows of these candidates if all are stored (and not being retried)."""
        rows = [self.rows.get(c.geometry_id) for c in cands]
        if all(r is not None and r["geometry_id"] not in self.redo for r in rows):
            return rows
        return None

    def value(self, rows) -> float:
        return objective(rows, self.spec.search.tiebreak)

    # -- recovery ----------------------------------------------------------------------
    def recover(self) -> list[tuple]:
        """Tell or re-enqueue this directory's interrupted trials; the (trial, candidates)
        of finished trials whose rows are missing, to be recomputed."""
        redo = []
        for t in self.study.get_trials(deepcopy=False):
            owner = t.user_attrs.get("owner")
            if owner != self.owner and not (self.private and owner is None):
                continue
            ids = t.user_attrs.get("geometry_ids", [])
            have = [self.rows.get(g) for g in ids]
            if t.state == TrialState.RUNNING:
                if ids and all(have):
                    self.study.tell(t.number, self.value(have))
                else:
                    self.study._storage.set_trial_user_attr(t._trial_id, "interrupted", True)
                    self.study.tell(t.number, state=TrialState.FAIL)
                    self.study.enqueue_trial(t.params, user_attrs={"requeued_from": t.number,
                                                                   **_seed_attr(t)})
                    self.report.requeued += 1
            elif t.state == TrialState.COMPLETE and ids and not all(have):
                _, cands = self.candidates(t.params)
                missing = self.numbered([c for c, r in zip(cands, have) if r is None])
                redo.append((missing, t.number))
        return redo

    # -- seeds -------------------------------------------------------------------------
    def seed(self):
        """Enqueue the seed designs (inline ones, then the best rows of each dataset)."""
        s = self.spec.search
        designs = [(d, "inline") for d in s.seeds]
        for path in s.seed_paths:
            if not Path(path).is_dir():
                raise StudySpecError(f"search.seed_from: {path}: no such results directory")
            df = load(path)
            ok = df[df["status"] == "ok"].copy()
            ok["width"] = [max_cusps_width(v) for v in ok["intervals"]]
            best = ok.sort_values(["max_cusps", "width"], ascending=False).drop_duplicates(
                subset=list(FIELDS)).head(s.seed_top)
            designs += [({f: r[f] for f in FIELDS}, str(path)) for _, r in best.iterrows()]
        for values, source in designs:
            params = self._seed_params(values)
            if params is None:
                self.echo(f"seed from {source} ({', '.join(f'{f}={values[f]}' for f in FIELDS)})"
                          " is outside the search space: skipped")
                continue
            self.study.enqueue_trial(params, user_attrs={"seed": source}, skip_if_exists=True)

    def _seed_params(self, values) -> dict | None:
        v = {f: Fraction(values[f]) for f in FIELDS}
        fixed = [f for f in FIELDS if self.spec.params[f].kind == "fixed"]
        if fixed and v[fixed[0]] != self.spec.params[fixed[0]].value:
            k = self.spec.params[fixed[0]].value / v[fixed[0]]    # counts do not depend on scale
            v = {f: x * k for f, x in v.items()}
        if any(v[f] != self.spec.params[f].value for f in fixed):
            return None
        return self.space.params(v) or self.space.nearest(v)

    # -- the loop ----------------------------------------------------------------------
    def tasks(self, budget: int, redo: list) -> Iterator[Task]:
        """The tasks of this run, pulled lazily (each proposal is asked when a worker is
        free, after the results told so far)."""
        for cands, number in redo:            # lost rows of finished trials first
            self.pending[cands[0].geometry_id] = (None, cands, number)
            self.report.recomputed += 1
            yield self._task(cands)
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
            task = self._propose(distributions)
            self.report.machinery_s += time.perf_counter() - t0
            if task is not None:
                yield task

    def _propose(self, distributions) -> Task | None:
        """Ask one trial and settle it without computing when possible (constraints, stored
        rows, another process's claim, an invalid design); else the task that evaluates it."""
        trial = self.study.ask(distributions)
        trial.set_user_attr("owner", self.owner)
        trial.set_user_attr("strategy", self.strategy)
        values, cands = self.candidates(trial.params)
        why = self.space.violation(values)
        if why:
            trial.set_user_attr("rejected", why)
            self.study.tell(trial, FAILED_VALUE)
            self.report.rejected += 1
            return None
        trial.set_user_attr("geometry_ids", [c.geometry_id for c in cands])
        rows = self.stored(cands)
        if rows is not None:
            self.study.tell(trial, self.value(rows))
            self.report.told_from_rows += 1
            return None
        claim = self.claims.claim(cands[0].geometry_id, trial.number, self.owner)
        if claim.owner != self.owner:
            trial.set_user_attr("duplicate_of", claim.trial)
            other = self.study._storage.get_trial(
                self.study._storage.get_trial_id_from_study_id_trial_number(
                    self.study._study_id, claim.trial))
            if other.state == TrialState.COMPLETE:
                self.study.tell(trial, other.value)
            else:
                self.study.tell(trial, state=TrialState.FAIL)
            self.report.duplicates += 1
            return None
        todo = self.numbered([c for c in cands if c.geometry_id not in self.rows
                              or c.geometry_id in self.redo])
        self.report.evaluations += 1
        if todo[0].invalid is not None:
            rows = [invalid_row(c, self.spec.name, trial=trial.number, strategy=self.strategy)
                    for c in todo]
            self.direct.extend(rows)
            self._done(trial, todo, rows)
            return None
        self.pending[todo[0].geometry_id] = (trial, todo, trial.number)
        return self._task(todo)

    def _task(self, cands) -> Task:
        return Task(cands[0].geometry_id, cands[0].values, tuple(c.sigma for c in cands),
                    self.spec.timeout)

    def identities(self, task: Task) -> list[dict]:
        _, cands, number = self.pending[task.key]
        return [identity(c, self.spec.name, trial=number, strategy=self.strategy)
                for c in cands]

    def on_rows(self, task: Task, rows: list[dict]):
        t0 = time.perf_counter()
        trial, cands, _ = self.pending.pop(task.key)
        self._done(trial, cands, rows)
        self.report.machinery_s += time.perf_counter() - t0

    def _done(self, trial, cands, rows):
        for r in rows:
            self.rows[r["geometry_id"]] = r
            self.redo.discard(r["geometry_id"])
        if trial is not None:
            ids = trial.user_attrs.get("geometry_ids", [c.geometry_id for c in cands])
            self.study.tell(trial, self.value([self.rows[g] for g in ids]))

    def run(self, budget: int, progress: bool, workers_backend, work) -> SearchReport:
        store, backend = workers_backend
        redo = self.recover()
        if not any(t.user_attrs.get("owner") == self.owner
                   for t in self.study.get_trials(deepcopy=False)):
            self.seed()
        bar = Progress(budget, 0, store.best_max_cusps(), progress,
                       f"{self.spec.name} ({self.strategy})", unit="design")

        def direct():
            rows, self.direct = self.direct, []
            return rows
        try:
            evaluate_tasks(self.tasks(budget, redo), store=store, backend=backend,
                           identities=self.identities, batch_size=self.spec.batch_size,
                           progress=_PerDesign(bar), work=work, replace_failed=bool(self.redo),
                           on_rows=self.on_rows, direct=direct)
        finally:
            bar.close()
            self.claims.close()
        r = self.report
        r.trials = len(self.study.get_trials(deepcopy=False))
        r.by_status = store.status_counts()
        r.rows = sum(r.by_status.values())
        r.best_max_cusps = store.best_max_cusps()
        done = [t.value for t in self.study.get_trials(deepcopy=False,
                                                      states=(TrialState.COMPLETE,))]
        r.best_value = max(done, default=None)
        return r


class _PerDesign:
    """The progress bar counts designs (a design's orientations are one step)."""

    def __init__(self, bar: Progress):
        self.bar = bar

    def update(self, rows):
        self.bar.update(rows, count=1)


def _seed_attr(t) -> dict:
    return {"seed": t.user_attrs["seed"]} if "seed" in t.user_attrs else {}


def run_search(spec, *, results: str | Path = "results", storage: str | None = None,
               budget: int | None = None, workers: int | None = None,
               backend: str | None = None, scheduler: str | None = None,
               progress: bool = True, retry: str | None = None, echo=echo_stderr,
               dask_options: dict | None = None, _evaluate=evaluate) -> SearchReport:
    """Run (or resume) the search of the study file ``spec`` (its ``[search]`` table) for
    ``budget`` more evaluated designs (default: the spec's); rows go to ``results/<name>/``,
    trials to ``storage`` (an SQLAlchemy URL; default ``default_storage``).  ``retry``
    ('all', 'error', 'timeout') re-evaluates this dataset's failed designs first, as new
    trials.  Raises like ``run_study``."""
    t0 = time.monotonic()
    if not isinstance(spec, StudySpec):
        spec = load_spec(spec)
    if spec.search is None:
        raise StudySpecError(f"search: {spec.source or spec.name} has no [search] table "
                             "(see studies/search_many_cusps.toml)")
    if retry is not None and retry not in RETRY_KINDS:
        raise ValueError(f"retry: one of {', '.join(RETRY_KINDS)}, got {retry!r}")
    spec = with_overrides(spec, workers, backend, scheduler)
    budget = spec.search.budget if budget is None else budget
    path = Path(results) / spec.name
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    with open_results(path, spec, echo, dask_options) as (store, runner):
        meta = check_identity(store, search_identity(spec),
                              {**study_meta(spec), "search_owner": uuid.uuid4().hex}, echo)
        own = default_storage(path)
        storage = storage or spec.search.storage or own
        _check_storage(storage)
        redo = store.failed_ids(RETRY_KINDS[retry]) if retry else set()
        search = _Search(spec, store, storage, meta["search_owner"], echo, redo,
                         private=storage == own)
        retried = {}
        for gid in sorted(redo):
            row = search.rows[gid]
            params = search.space.params({f: row[f] for f in FIELDS})
            if params is not None:
                retried.setdefault(tuple(sorted(params.items())), (params, row["trial"]))
        for params, trial in retried.values():
            search.study.enqueue_trial(params, user_attrs={"retry_of": trial})
        report = search.run(budget, progress, (store, runner), _evaluate)
    report.wall_s = time.monotonic() - t0
    return report


def _check_storage(url: str):
    """Fail early, in one line, on a storage URL that cannot be opened."""
    try:
        with engine_for(url).connect():
            pass
    except Exception as exc:   # noqa: BLE001 - SQLAlchemy raises many kinds
        text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise StudySpecError(f"storage: cannot open {url}: {text}") from None
