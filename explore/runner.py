"""Run a study: sample its geometries, analyse those not yet stored, write rows in batches.

``run_study`` guarantees, when it returns normally, that the results directory holds exactly
one row per geometry of the study (resuming an interrupted run adds only the missing ones).
Interrupted (Ctrl-C, SIGKILL), it loses at most the rows of the batch not yet written.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import cuspcore

from .backends import DaskBackend, LokyBackend, execute
from .design import candidates
from .evaluate import Task, evaluate
from .rows import failure, identity
from .spec import StudySpec, load_spec
from .store import ResultStore, read_table

__all__ = ["run_study", "RunReport", "ResultsMismatch"]

FLUSH_SECONDS = 30.0        # also write a batch at least this often (a slow study loses little)


class ResultsMismatch(ValueError):
    """The results directory holds geometries that this spec does not sample."""


@dataclass
class RunReport:
    """What a run did: counts over the whole study (stored before + now)."""
    study: str
    path: Path
    total: int
    skipped: int                # already stored when the run started
    computed: int = 0
    by_status: dict = field(default_factory=dict)
    best_max_cusps: int | None = None
    wall_s: float = 0.0

    def line(self) -> str:
        st = ", ".join(f"{v} {k}" for k, v in sorted(self.by_status.items()))
        best = "-" if self.best_max_cusps is None else self.best_max_cusps
        return (f"{self.study}: {self.total} geometries ({st}); {self.computed} computed now, "
                f"{self.skipped} were stored; best max_cusps {best}; {self.wall_s:.1f} s "
                f"-> {self.path}")


class _Progress:
    """tqdm bar: done/total, rate, ETA, and the best max_cusps so far."""

    def __init__(self, total: int, initial: int, best, enabled: bool, name: str):
        self.best = best
        self.bar = None
        if enabled:
            from tqdm import tqdm
            self.bar = tqdm(total=total, initial=initial, desc=name, unit="geom",
                            dynamic_ncols=True, smoothing=0.1,
                            bar_format="{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} "
                                       "[{elapsed}<{remaining}, {rate_fmt}{postfix}]")
            self._postfix()

    def _postfix(self):
        if self.bar is not None:
            self.bar.set_postfix_str(f"best max_cusps={'-' if self.best is None else self.best}",
                                     refresh=False)

    def update(self, row: dict):
        if row.get("max_cusps") is not None and (self.best is None or row["max_cusps"] > self.best):
            self.best = row["max_cusps"]
        if self.bar is not None:
            self._postfix()
            self.bar.update(1)

    def close(self):
        if self.bar is not None:
            self.bar.close()


def _backend(name: str, workers: int, scheduler: str | None):
    if name == "dask":
        return DaskBackend(workers, scheduler)
    return LokyBackend(workers)


def run_study(spec, *, results: str | Path = "results", workers: int | None = None,
              backend: str | None = None, scheduler: str | None = None,
              progress: bool = True, _evaluate=evaluate) -> RunReport:
    """Run (or resume) the study ``spec`` (a ``StudySpec`` or a TOML path); rows go to
    ``results/<name>/``.  Raises ``StudySpecError`` for a bad spec, ``ResultsMismatch`` if the
    directory holds other geometries, ``StoreBusy`` if another run writes it."""
    t0 = time.monotonic()
    if not isinstance(spec, StudySpec):
        spec = load_spec(spec)
    if workers is not None:
        spec = replace(spec, workers=workers)
    if backend is not None:
        spec = replace(spec, backend=backend)
    if scheduler is not None:
        spec = replace(spec, scheduler=scheduler, backend="dask")
    todo_all = candidates(spec)
    path = Path(results) / spec.name
    with ResultStore(path) as store:
        stored = store.ids
        wanted = {c.geometry_id for c in todo_all}
        foreign = stored - wanted
        if foreign:
            raise ResultsMismatch(f"{path}: holds {len(foreign)} geometries that this spec does not "
                                  "sample (was the study changed?); use --results DIR or remove "
                                  "the directory")
        store.write_meta({"name": spec.name, "source": spec.source, "spec": _spec_text(spec),
                          "cuspcore_version": cuspcore.__version__, "geometries": len(todo_all)})
        todo = [c for c in todo_all if c.geometry_id not in stored]
        report = RunReport(spec.name, path, len(todo_all), len(todo_all) - len(todo))
        prior = read_table(path, ["max_cusps"]).column("max_cusps").to_pylist() if stored else []
        best = max((m for m in prior if m is not None), default=None)
        bar = _Progress(len(todo_all), report.skipped, best, progress, spec.name)
        buffer, last_flush = [], time.monotonic()

        def flush():
            nonlocal buffer, last_flush
            store.write(buffer)
            buffer, last_flush = [], time.monotonic()

        by_id = {c.geometry_id: c for c in todo}
        try:
            # invalid geometries need no computation: their rows come first
            for c in todo:
                if c.invalid is not None:
                    row = {**identity(c, spec.name), **failure("invalid", c.invalid),
                           "elapsed_s": 0.0, "version": cuspcore.__version__}
                    buffer.append(row)
                    bar.update(row)
                    report.computed += 1
            tasks = [Task(c.geometry_id, c.values, c.sigma, spec.timeout)
                     for c in todo if c.invalid is None]
            if tasks:
                runner = _backend(spec.backend, spec.workers, spec.scheduler)
                try:
                    for task, result in execute(tasks, _evaluate, runner, spec.timeout):
                        row = {**identity(by_id[task.geometry_id], spec.name), **result}
                        buffer.append(row)
                        bar.update(row)
                        report.computed += 1
                        if len(buffer) >= spec.batch_size or \
                                time.monotonic() - last_flush > FLUSH_SECONDS:
                            flush()
                except BaseException:
                    runner.abort()
                    raise
                else:
                    runner.close()
        finally:
            # rows already computed are kept, also on Ctrl-C
            flush()
            bar.close()
    statuses = read_table(path, ["status", "max_cusps"])
    report.by_status = {}
    for s in statuses.column("status").to_pylist():
        report.by_status[s] = report.by_status.get(s, 0) + 1
    report.best_max_cusps = max((m for m in statuses.column("max_cusps").to_pylist()
                                 if m is not None), default=None)
    report.wall_s = time.monotonic() - t0
    return report


def _spec_text(spec: StudySpec) -> str:
    try:
        return Path(spec.source).read_text() if spec.source and Path(spec.source).is_file() else ""
    except OSError:
        return ""
