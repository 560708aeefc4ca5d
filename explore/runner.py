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
from contextlib import contextmanager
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
           "RETRY_KINDS", "open_results", "check_identity", "with_overrides", "invalid_row"]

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


def check_identity(store: ResultStore, current: dict, meta: dict, echo,
                   wanted: Callable[[], set] | None = None) -> dict:
    """Refuse a results directory written with another identity (``ResultsMismatch`` naming
    the keys that differ); record ``current`` (with ``meta``) in ``_study.json`` when it is
    new or n grew.  Without a ``_study.json`` but with rows, warn, and compare the stored ids
    with ``wanted()`` when given.  Returns the meta stored in the end."""
    stored = store.read_meta()
    if stored is not None and "identity" in stored:
        changes = identity_changes(stored["identity"], current)
        if changes:
            raise ResultsMismatch(f"{store.path}: holds rows of a study that differs from this "
                                  f"spec: {'; '.join(changes)} (use --results DIR, or restore "
                                  "the spec, or remove the directory)")
        old_n, new_n = stored["identity"].get("n", ""), current.get("n", "")
        if not (new_n.isdigit() and old_n.isdigit() and int(new_n) > int(old_n)):
            return stored
        meta = {**stored, **{k: v for k, v in meta.items() if k not in stored}}
    elif store.ids:
        echo(f"{store.path}/_study.json is missing: it is re-created from the current spec")
        foreign = len(store.ids - wanted()) if wanted is not None else 0
        if foreign:
            raise ResultsMismatch(f"{store.path}: holds {foreign} geometries that this spec "
                                  "does not sample (was the study changed?); use --results DIR "
                                  "or remove the directory")
    meta = {**meta, "identity": current, "cuspcore_version": cuspcore.__version__}
    store.write_meta(meta)
    return meta


def study_meta(spec: StudySpec) -> dict:
    """What _study.json records about a spec besides its identity (name, source, text)."""
    return {"name": spec.name, "source": spec.source, "spec": _spec_text(spec)}


def with_overrides(spec: StudySpec, workers=None, backend=None, scheduler=None) -> StudySpec:
    """The spec with the command line's choices of workers, backend and scheduler."""
    if workers is not None:
        spec = replace(spec, workers=workers)
    if backend is not None:
        spec = replace(spec, backend=backend)
    if scheduler is not None:
        spec = replace(spec, scheduler=scheduler, backend="dask")
    return spec


def invalid_row(c: Candidate, study: str, **trial) -> dict:
    """The row of a candidate that cuspcore refuses (no computation)."""
    return {**identity(c, study, **trial), **failure("invalid", c.invalid), "elapsed_s": 0.0,
            "version": cuspcore.__version__}


@contextmanager
def open_results(path: Path, spec: StudySpec, echo, dask_options: dict | None):
    """(store, backend) for a run: the backend first, so that a scheduler that cannot be
    reached leaves no directory behind; the store's repairs are echoed; on an exception the
    backend is aborted (``evaluate_tasks`` closes it when it ends normally)."""
    backend = make_backend(spec.backend, spec.workers, spec.scheduler, **(dask_options or {}))
    try:
        with ResultStore(path) as store:
            for line in store.repairs:
                echo(line)
            yield store, backend
    except BaseException:
        backend.abort()
        raise


def echo_stderr(line: str):
    """Prints one line of the run's commentary on stderr, prefixed with the program name."""
    print(f"explore: {line}", file=sys.stderr, flush=True)


def run_study(spec, *, results: str | Path = "results", workers: int | None = None,
              backend: str | None = None, scheduler: str | None = None,
              progress: bool = True, retry: str | None = None, echo=echo_stderr,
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
    spec = with_overrides(spec, workers, backend, scheduler)
    total = study_size(spec)
    path = Path(results) / spec.name
    with open_results(path, spec, echo, dask_options) as (store, runner):
        check_identity(store, spec_identity(spec), study_meta(spec), echo,
                       wanted=lambda: {c.geometry_id for c in iter_candidates(spec)})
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
                    invalid_rows.extend(invalid_row(x, spec.name) for x in wanted)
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
    report.wall_s = time.monotonic() - t0
    return report


def _spec_text(spec: StudySpec) -> str:
    try:
        return Path(spec.source).read_text() if spec.source and Path(spec.source).is_file() else ""
    except (OSError, UnicodeDecodeError):
        return ""
