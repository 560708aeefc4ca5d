"""The loop that studies, searches and maps share: tasks through a backend, rows into the store
in batches, the progress bar, and the abort path.

``evaluate_tasks`` pulls tasks lazily (a search asks its next proposal only when a worker is
free), writes every task's rows, also on an exception (re-raised after ``backend.abort``), and
tells the caller about each task's rows (a search tells its optimizer there).  The stream of
tasks may hold ``Direct`` items: rows that need no computation (an invalid design), written in
their place.  ``open_results`` opens a run's results directory with its backends (``Pools``).
"""
from __future__ import annotations

import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable, Iterable, Iterator

from ..dataset.store import ResultStore
from ..study.spec import StudySpec
from .backends import Lost, execute, make_backend
from .evaluate import Task, evaluate

__all__ = ["evaluate_tasks", "Direct", "Progress", "Pools", "open_results", "with_overrides",
           "echo_stderr", "FLUSH_SECONDS"]

FLUSH_SECONDS = 30.0        # also write a batch at least this often (a slow study loses little)


class Progress:
    """tqdm bar: done/total, rate, ETA, and the best max_cusps so far (``total`` None: the
    number done, without a percentage).  ``per_task`` counts tasks (a search's designs) instead
    of rows."""

    def __init__(self, total: int | None, initial: int, best, enabled: bool, name: str,
                 unit: str = "geom", per_task: bool = False):
        self.best, self.per_task = best, per_task
        self.bar = None
        if enabled:
            from tqdm import tqdm
            # an unknown total (a map refines where it must): designs done, no percentage
            fmt = ("{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} "
                   "[{elapsed}<{remaining}, {rate_fmt}{postfix}]") if total is not None else \
                "{desc}: {n_fmt} {unit}s done [{elapsed}, {rate_fmt}{postfix}]"
            self.bar = tqdm(total=total, initial=initial, desc=name, unit=unit,
                            dynamic_ncols=True, smoothing=0.1, bar_format=fmt)
            self._postfix()

    def _postfix(self):
        if self.bar is not None:
            self.bar.set_postfix_str(f"best max_cusps={'-' if self.best is None else self.best}",
                                     refresh=False)

    def update(self, rows: list[dict]):
        for row in rows:
            m = row.get("max_cusps")
            if m is not None and (self.best is None or m > self.best):
                self.best = m
        if self.bar is not None:
            self._postfix()
            self.bar.update(1 if self.per_task else len(rows))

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


@dataclass(frozen=True)
class Direct:
    """Rows that need no computation (the design is invalid), met in a stream of tasks."""
    rows: list


def evaluate_tasks(tasks: Iterable[Task | Direct], *, store: ResultStore, backend,
                   batch_size: int, progress: Progress, work=evaluate,
                   replace_failed: bool = False,
                   on_rows: Callable[[Task, list[dict]], None] | None = None) -> int:
    """Run ``tasks`` (an iterable pulled lazily) on ``backend`` and write their rows (one per
    orientation, built by ``work(task)``; a task the backend lost gets failed rows; a ``Direct``
    item's rows are written as they are met).  ``on_rows(task, rows)`` is called after each
    task's rows are buffered.  Rows are always written, also on an exception (which is re-raised
    after ``backend.abort``).  Returns the number of rows written."""
    batch = _Batch(store, batch_size, replace_failed)
    written = 0

    def add(rows):
        nonlocal written
        batch.add(rows)
        progress.update(rows)
        written += len(rows)

    def computed() -> Iterator[Task]:
        for item in tasks:
            if isinstance(item, Direct):
                add(item.rows)
            else:
                yield item

    try:
        for task, result in execute(computed(), work, backend):
            rows = (task.failed(result.status, result.message, result.elapsed)
                    if isinstance(result, Lost) else result)
            add(rows)
            if on_rows is not None:
                on_rows(task, rows)
    except BaseException:
        backend.abort()
        raise
    else:
        backend.close()
    finally:
        batch.flush()
    return written


def with_overrides(spec: StudySpec, workers=None, backend=None, scheduler=None) -> StudySpec:
    """The spec with the command line's choices of workers, backend and scheduler."""
    if workers is not None:
        spec = replace(spec, workers=workers)
    if backend is not None:
        spec = replace(spec, backend=backend)
    if scheduler is not None:
        spec = replace(spec, scheduler=scheduler, backend="dask")
    return spec


class Pools:
    """The backends of one run: each ``evaluate_tasks`` closes the backend it is given, so a run
    of several rounds (a map's levels, then its edges) asks ``next()`` for a new one;
    ``current`` is the one in use, and ``abort`` stops it."""

    def __init__(self, spec: StudySpec, dask_options: dict | None):
        self._make = lambda: make_backend(spec.backend, spec.workers, spec.scheduler,
                                          **(dask_options or {}))
        self.current = self._make()

    def next(self):
        self.current = self._make()
        return self.current

    def abort(self):
        self.current.abort()


@contextmanager
def open_results(path: Path, spec: StudySpec, echo, dask_options: dict | None):
    """(store, pools) for a run: the backend first, so that a scheduler that cannot be
    reached leaves no directory behind; the store's repairs are echoed; on an exception the
    current backend is aborted (``evaluate_tasks`` closes each when it ends normally)."""
    pools = Pools(spec, dask_options)
    try:
        with ResultStore(path) as store:
            for line in store.repairs:
                echo(line)
            yield store, pools
    except BaseException:
        pools.abort()
        raise


def echo_stderr(line: str):
    """Prints one line of the run's commentary on stderr, prefixed with the program name."""
    print(f"explore: {line}", file=sys.stderr, flush=True)
