"""Run a study: sample its designs lazily, analyse those not yet stored, write rows in batches.

``run_study`` guarantees, when it returns normally, that the results directory holds exactly
one row per geometry of the study (resuming an interrupted run adds only the missing ones;
``retry`` recomputes the stored ``error``/``timeout`` rows and replaces them).  Interrupted
(Ctrl-C, SIGKILL), it loses at most the rows of the batch not yet written.  The two platform
orientations of a design are one task (two rows, written in the same batch).

``evaluate_tasks`` is the loop that studies and searches share: tasks through a backend, rows
into the store in batches, the progress bar, and the abort path.
"""
from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable, Iterable, Iterator

import cuspcore

from .backends import Lost, execute, make_backend
from .design import Candidate, iter_candidates, study_size
from .evaluate import Task, evaluate
from .meta import identity_changes, spec_identity
from .rows import FAILED, failure, identity
from .spec import StudySpec, load_spec
from .store import ResultStore

__all__ = ["run_study", "RunReport", "ResultsMismatch", "evaluate_tasks", "Progress",
           "RETRY_KINDS"]

FLUSH_SECONDS = 30.0        # also write a batch at least this often (a slow study loses little)
RETRY_KINDS = {"all": FAILED, "error": ("error",), "timeout": ("timeout",)}


class ResultsMismatch(ValueError):
    """The results directory holds geometries that this spec does not sample."""


@dataclass
class RunReport:
    """What a run did: counts over the whole study (stored before + now)."""
    study: str
    path: Path
    total: int
    skipped: int                # already stored when the run started (and not retried)
    computed: int = 0
    by_status: dict = field(default_factory=dict)
    best_max_cusps: int | None = None
    wall_s: float = 0.0
    retried: int = 0
    spec_path: str = ""

    def line(self) -> str:
        st = ", ".join(f"{v} {k}" for k, v in sorted(self.by_status.items()))
        best = "-" if self.best_max_cusps is None else self.best_max_cusps
        text = (f"{self.study}: {self.total} geometries ({st}); {self.computed} computed now"
                f"{f' ({self.retried} retried)' if self.retried else ''}, {self.skipped} were "
                f"stored; best max_cusps {best}; {self.wall_s:.1f} s -> {self.path}")
        failed = {k: self.by_status.get(k, 0) for k in FAILED if self.by_status.get(k)}
        if failed:
            kinds = ", ".join(f"{v} {k}" for k, v in failed.items())
            text += (f"\n{sum(failed.values())} failed rows are kept ({kinds}): "
                     f"`explore run {self.spec_path or 'SPEC'} --retry` recomputes them")
        return text


class Progress:
    """tqdm bar: done/total, rate, ETA, and the best max_cusps so far."""

    def __init__(self, total: int | None, initial: int, best, enabled: bool, name: str,
                 unit: str = "geom"):
        self.best = best
        self.bar = None
        if enabled:
            from tqdm import tqdm
            self.bar = tqdm(total=total, initial=initial, desc=name, unit=unit,
                            dynamic_ncols=True, smoothing=0.1,
                            bar_format="{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} "
                                       "[{elapsed}<{remaining}, {rate_fmt}{postfix}]")
            self._postfix()

    def _postfix(self):
        if self.bar is not None:
            self.bar.set_postfix_str(f"best max_cusps={'-' if self.best is None else self.best}",
                                     refresh=False)

    def update(self, rows: list[dict], count: int | None = None):
        for row in rows:
            m = row.get("max_cusps")
            if m is not None and (self.best is None or m > self.best):
                self.best = m
        if self.bar is not None:
            self._postfix()
            self.bar.update(len(rows) if count is None else count)

    def close(self):
        if self.bar is not None:
            self.bar.close()


class _Batch:
    """Rows waiting to be written: flushed every ``size`` rows or ``FLUSH_SECONDS``."""

    def __init__(self, store: ResultStore, size: int, replace_failed: bool):
        self.store, self.size, self.replace_failed = store, size, replace_failed
        self.rows, self.last = [], time.monotonic()

    def add(self, rows: list[dict]):
        self.rows.extend(rows)      # the rows of one task always land in the same part
        if len(self.rows) >= self.size or time.monotonic() - self.last > FLUSH_SECONDS:
            self.flush()

    def flush(self):
        self.store.write(self.rows, replace_failed=self.replace_failed)
        self.rows, self.last = [], time.monotonic()


def _lost_results(task: Task, lost: Lost) -> list[dict]:
    return [{**failure(lost.status, lost.message), "elapsed_s": lost.elapsed,
             "version": cuspcore.__version__} for _ in task.sigmas]


def evaluate_tasks(tasks: Iterable[Task], *, store: ResultStore, backend,
                   identities: Callable[[Task], list[dict]], batch_size: int,
                   progress: Progress, work=evaluate, replace_failed: bool = False,
                   on_rows: Callable[[Task, list[dict]], None] | None = None,
                   direct: Callable[[], list[dict]] | None = None) -> int:
    """Run ``tasks`` (an iterable pulled lazily) on ``backend`` and write one row per
    orientation: ``identities(task)`` gives the identity columns of its orientations, the
    result columns come from ``work(task)``.  ``on_rows(task, rows)`` is called after each
    task's rows are buffered (a search tells its optimizer there); ``direct()`` returns rows
    that need no computation (invalid designs met while pulling tasks), written in order.
    Rows are always written, also on an exception (which is re-raised after ``backend.abort``).
    Returns the number of rows written."""
    batch = _Batch(store, batch_size, replace_failed)
    written = 0

    def drain():
        nonlocal written
        if direct is not None:
            rows = direct()
            if rows:
                batch.add(rows)
                progress.update(rows)
                written += len(rows)

    try:
        for task, result in execute(_tapped(tasks, drain), work, backend):
            results = _lost_results(task, result) if isinstance(result, Lost) else result
            rows = [{**ident, **res} for ident, res in zip(identities(task), results)]
            batch.add(rows)
            progress.update(rows)
            written += len(rows)
            if on_rows is not None:
                on_rows(task, rows)
        drain()
    except BaseException:
        backend.abort()
        raise
    else:
        backend.close()
    finally:
        batch.flush()
    return written


def _tapped(tasks: Iterable[Task], after_each: Callable[[], None]) -> Iterator[Task]:
    for task in tasks:
        after_each()
        yield task
    after_each()


def _check_identity(store: ResultStore, spec: StudySpec, spec_path: str, echo) -> None:
    """Refuse a results directory written by a study with another identity; record it."""
    current = spec_identity(spec)
    meta = store.read_meta()
    if meta is not None and "identity" in meta:
        changes = identity_changes(meta["identity"], current)
        if changes:
            raise ResultsMismatch(f"{store.path}: holds rows of a study that differs from this "
                                  f"spec: {'; '.join(changes)} (use --results DIR, or restore "
                                  "the spec, or remove the directory)")
        stored_n = meta["identity"].get("n", "")
        if stored_n.isdigit() and current["n"].isdigit() and int(stored_n) >= int(current["n"]):
            return
    elif store.ids:
        echo(f"{store.path}/_study.json is missing: it is re-created from the current spec, "
             "whose designs are checked against the stored rows")
        wanted = {c.geometry_id for c in iter_candidates(spec)}
        foreign = len(store.ids - wanted)
        if foreign:
            raise ResultsMismatch(f"{store.path}: holds {foreign} geometries that this spec "
                                  "does not sample (was the study changed?); use --results DIR "
                                  "or remove the directory")
    store.write_meta({"name": spec.name, "identity": current, "source": spec.source,
                      "spec": _spec_text(spec), "cuspcore_version": cuspcore.__version__})


def _echo(line: str):
    print(f"explore: {line}", file=sys.stderr, flush=True)


def run_study(spec, *, results: str | Path = "results", workers: int | None = None,
              backend: str | None = None, scheduler: str | None = None,
              progress: bool = True, retry: str | None = None, echo=_echo,
              dask_options: dict | None = None, _evaluate=evaluate) -> RunReport:
    """Run (or resume) the study ``spec`` (a ``StudySpec`` or a TOML path); rows go to
    ``results/<name>/``.  ``retry`` ('all', 'error' or 'timeout') recomputes stored failed
    rows of that kind with the spec's current timeout.  Raises ``StudySpecError`` for a bad
    spec, ``ResultsMismatch`` if the directory holds another study, ``StoreBusy`` if another
    run writes it, ``BackendError`` if the backend cannot start or loses its cluster.
    ``echo`` receives one-line notes (repairs of the dataset, warnings); ``dask_options``
    (``wait``, ``connect_timeout`` in seconds) tune the dask backend."""
    t0 = time.monotonic()
    spec_path = str(spec) if not isinstance(spec, StudySpec) else spec.source
    if not isinstance(spec, StudySpec):
        spec = load_spec(spec)
    if retry is not None and retry not in RETRY_KINDS:
        raise ValueError(f"retry: one of {', '.join(RETRY_KINDS)}, got {retry!r}")
    if workers is not None:
        spec = replace(spec, workers=workers)
    if backend is not None:
        spec = replace(spec, backend=backend)
    if scheduler is not None:
        spec = replace(spec, scheduler=scheduler, backend="dask")
    total = study_size(spec)
    path = Path(results) / spec.name
    # the backend first: a scheduler that cannot be reached leaves no directory behind
    runner = make_backend(spec.backend, spec.workers, spec.scheduler, **(dask_options or {}))
    store = ResultStore(path)
    try:
        store.__enter__()
    except BaseException:
        runner.abort()
        raise
    try:
        for line in store.repairs:
            echo(line)
        try:
            _check_identity(store, spec, spec_path, echo)
        except BaseException:
            runner.abort()
            raise
        stored = store.ids
        redo = store.failed_ids(RETRY_KINDS[retry]) if retry else set()
        report = RunReport(spec.name, path, total, 0, spec_path=spec_path)
        bar = Progress(total, len(stored) - len(redo), store.best_max_cusps(), progress,
                       spec.name)
        todo: dict[str, list[Candidate]] = {}
        seen = set()
        invalid_rows: list[dict] = []

        def tasks() -> Iterator[Task]:
            group: list[Candidate] = []
            for c in iter_candidates(spec):
                group.append(c)
                if len(group) < len(spec.sigmas):
                    continue
                design, group = group, []
                seen.update(x.geometry_id for x in design if x.geometry_id in stored)
                wanted = [x for x in design if x.geometry_id not in stored
                          or x.geometry_id in redo]
                if not wanted:
                    continue
                if wanted[0].invalid is not None:
                    invalid_rows.extend({**identity(x, spec.name), **failure("invalid", x.invalid),
                                         "elapsed_s": 0.0, "version": cuspcore.__version__}
                                        for x in wanted)
                    continue
                todo[wanted[0].geometry_id] = wanted
                yield Task(wanted[0].geometry_id, wanted[0].values,
                           tuple(x.sigma for x in wanted), spec.timeout)

        def direct() -> list[dict]:
            rows = list(invalid_rows)
            invalid_rows.clear()
            return rows

        try:
            report.computed = evaluate_tasks(
                tasks(), store=store, backend=runner, batch_size=spec.batch_size, progress=bar,
                identities=lambda task: [identity(c, spec.name) for c in todo.pop(task.key)],
                work=_evaluate, replace_failed=bool(redo), direct=direct)
        finally:
            bar.close()
        if len(seen) < len(stored):     # the identity matched: a change of the sampling code
            echo(f"{path}: {len(stored) - len(seen)} stored geometries are not sampled by this "
                 "spec any more (they are kept; see the study's _study.json)")
        report.skipped = len(stored) - len(redo)
        report.retried = len(redo)
        report.by_status = store.status_counts()
        report.best_max_cusps = store.best_max_cusps()
    finally:
        store.__exit__()
    report.wall_s = time.monotonic() - t0
    return report


def _spec_text(spec: StudySpec) -> str:
    try:
        return Path(spec.source).read_text() if spec.source and Path(spec.source).is_file() else ""
    except (OSError, UnicodeDecodeError):
        return ""
