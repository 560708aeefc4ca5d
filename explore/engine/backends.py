"""Executing tasks in parallel: joblib's loky process pool, or a dask.distributed cluster.

``execute`` pulls tasks lazily from an iterable (a task is taken only when a slot is free, so
a search can choose its next candidate after the last results) and yields ``(task, result)``
for every task it took, exactly once, in completion order.  It never raises because of one
task: a task that raises gives a ``Lost('error', ...)``; a worker process that dies is
replaced and the tasks it may have been running are retried one at a time (a task that kills
its worker when run alone is ``Lost('error', ...)``); a task that runs far past its timeout
(the sandbox should have stopped it) is ``Lost('timeout', ...)`` and the pool is restarted.

A design that never started never gets a result: if a dask cluster has no worker for longer
than its ``wait`` (the last one was killed, say), ``execute`` raises ``NoWorkers`` and the tasks
not finished are simply not yielded (a study run again computes them).  Only about two tasks
per worker thread are in flight, so an interrupt loses little work.
"""
from __future__ import annotations

import logging
import re
import sys
import time
from abc import ABC, abstractmethod
from collections import deque
from concurrent.futures import FIRST_COMPLETED, CancelledError, wait
from dataclasses import dataclass
from typing import Callable, Iterable, Iterator

from ..study.spec import BACKENDS

__all__ = ["execute", "make_backend", "Backend", "LokyBackend", "DaskBackend", "BackendError",
           "NoWorkers", "Lost", "WATCHDOG_GRACE", "WORKER_WAIT", "CONNECT_TIMEOUT", "BACKENDS"]

WATCHDOG_GRACE = 30.0     # seconds past a task's timeout before the pool is declared stuck
WORKER_WAIT = 120.0       # seconds a dask cluster may have no worker before the run stops
CONNECT_TIMEOUT = 30.0    # seconds to reach a dask scheduler
POLL = 1.0
_ADDRESS = re.compile(r"^(tcp|tls|ws|wss|ucx|inproc)://\S+$")


class BackendError(RuntimeError):
    """The backend cannot start or lost its cluster (dask missing, scheduler unreachable or
    gone); the message is one line."""


class NoWorkers(BackendError):
    """A dask cluster had no worker for longer than the allowed wait."""


@dataclass(frozen=True)
class Lost:
    """A task that gave no result: ``status`` 'error' or 'timeout', and why."""
    status: str
    message: str
    elapsed: float | None = None


class Backend(ABC):
    """Where tasks run: ``execute`` drives any backend through these methods only."""
    name: str

    @property
    @abstractmethod
    def slots(self) -> int:
        """How many tasks may be in flight at once."""

    @abstractmethod
    def submit(self, fn, arg):
        """A future of ``fn(arg)`` run on a worker."""

    @abstractmethod
    def wait_any(self, futures, timeout: float) -> set:
        """The futures done, waiting up to ``timeout`` seconds for the first one."""

    @abstractmethod
    def started(self, futures) -> set:
        """The futures a worker is running now (a task's time counts from its start)."""

    @abstractmethod
    def check(self):
        """Raise ``BackendError`` if the backend cannot go on."""

    @abstractmethod
    def lost(self, exc: BaseException) -> BackendError | None:
        """The error that stops the run when ``exc`` means the backend itself is gone, else
        None (the task failed)."""

    @abstractmethod
    def is_crash(self, exc: BaseException) -> bool:
        """True when ``exc`` means a worker process died (its tasks are retried alone)."""

    @abstractmethod
    def restart(self):
        """Replace the workers (after a crash or a stuck task)."""

    @abstractmethod
    def close(self):
        """The run ended normally."""

    @abstractmethod
    def abort(self):
        """The run stops on an exception: drop what is in flight."""


class LokyBackend(Backend):
    """joblib's loky process pool (the processes are reused across studies in one session)."""
    name = "joblib"

    def __init__(self, workers: int):
        self.workers = workers
        self._executor = None

    @property
    def slots(self) -> int:
        return self.workers

    def _pool(self):
        from joblib.externals.loky import get_reusable_executor
        if self._executor is None:
            from .sandbox import die_with_parent
            self._executor = get_reusable_executor(max_workers=self.workers, reuse=True,
                                                   initializer=die_with_parent)
        return self._executor

    def submit(self, fn, arg):
        return self._pool().submit(fn, arg)

    def wait_any(self, futures, timeout: float) -> set:
        return wait(futures, timeout=timeout, return_when=FIRST_COMPLETED)[0]

    def started(self, futures) -> set:
        """Futures running on a worker: with one task per worker, all of them."""
        return set(futures)

    def check(self):
        """Raise ``BackendError`` if the backend cannot go on (never, for a local pool)."""

    def lost(self, exc: BaseException) -> BackendError | None:
        """The error that stops the run when ``exc`` means the backend is gone (never here:
        a broken pool is restarted)."""
        return None

    def is_crash(self, exc: BaseException) -> bool:
        from joblib.externals.loky.process_executor import BrokenProcessPool
        return isinstance(exc, BrokenProcessPool)

    def restart(self):
        if self._executor is not None:
            self._executor.shutdown(wait=False, kill_workers=True)
            self._executor = None

    def close(self):
        pass        # keep the warm pool for the next study in this process

    def abort(self):
        self.restart()


class DaskBackend(Backend):
    """A dask.distributed cluster: ``scheduler`` is its address; without one a LocalCluster of
    ``workers`` single-threaded processes is started (and closed at the end).  ``wait``: how
    long the cluster may have no worker before ``NoWorkers`` stops the run."""
    name = "dask"

    def __init__(self, workers: int, scheduler: str | None = None, wait: float = WORKER_WAIT,
                 connect_timeout: float = CONNECT_TIMEOUT, quiet: bool = False):
        self.workers, self.address, self.wait = workers, scheduler, wait
        self.connect_timeout, self.quiet = connect_timeout, quiet
        self.client = self._cluster = None
        self._n = 0
        self._threads, self._threads_at = 0, float("-inf")
        self._empty_since = None

    def open(self) -> "DaskBackend":
        """Connect to the scheduler (or start the local cluster); ``BackendError`` in one line
        when that is not possible."""
        scheduler, workers = self.address, self.workers
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError:
            raise BackendError("the dask backend needs dask.distributed: "
                               "pip install 'dask[distributed]'") from None
        if self.quiet:   # dask logs a lost scheduler with tracebacks; explore says it in one line
            for name in list(logging.root.manager.loggerDict):
                if name == "distributed" or name.startswith("distributed."):
                    logging.getLogger(name).setLevel(logging.CRITICAL)
        if scheduler is not None and not _ADDRESS.match(scheduler):
            raise BackendError(f"scheduler: {scheduler!r} is not a dask scheduler address "
                               "(expected e.g. tcp://HOST:8786)")
        try:
            if scheduler:
                self.client = Client(scheduler, timeout=self.connect_timeout)
            else:
                self._cluster = LocalCluster(n_workers=workers, threads_per_worker=1,
                                             processes=True, dashboard_address=None)
                self.client = Client(self._cluster)
                self.address = self._cluster.scheduler_address
        except (OSError, TimeoutError, ValueError) as exc:
            raise BackendError(f"cannot connect to the dask scheduler {scheduler}: "
                               f"{_one_line(exc)}") from None
        return self

    def _call(self, fn, *args, **kwargs):
        """A client call; a lost scheduler becomes one ``BackendError`` line."""
        try:
            return fn(*args, **kwargs)
        except (OSError, TimeoutError, CancelledError) as exc:
            raise self.lost(exc if not isinstance(exc, TimeoutError) else OSError(str(exc))) \
                from None

    def _nthreads(self) -> int:
        now = time.monotonic()
        if now - self._threads_at > 2:       # workers may join or leave the cluster
            self._threads = sum(self._call(self.client.nthreads).values())
            self._threads_at = now
        return self._threads

    @property
    def slots(self) -> int:
        """Two tasks per worker thread (one running, one queued hides the latency)."""
        return 2 * max(1, self._nthreads())

    def submit(self, fn, arg):
        self._n += 1
        # pure=False: a retried task is a new computation, not a cached result
        return self._call(self.client.submit, fn, arg, pure=False,
                          key=f"explore-{arg.key}-{self._n}")

    def wait_any(self, futures, timeout: float) -> set:
        from dask.distributed import wait as dask_wait
        try:
            return set(dask_wait(futures, timeout=timeout, return_when="FIRST_COMPLETED").done)
        except TimeoutError:        # nothing finished within the poll interval
            return {f for f in futures if f.done()}
        except (OSError, CancelledError) as exc:
            raise self.lost(exc) from None

    def lost(self, exc: BaseException) -> BackendError | None:
        """The error that stops the run when ``exc`` (from a future or a client call) means
        the cluster is gone rather than that the task failed: a cancelled future (explore only
        cancels futures it has given up on), or a lost connection."""
        if isinstance(exc, (CancelledError, OSError)):
            return BackendError(f"lost the dask scheduler {self.address}: {_one_line(exc)}; "
                                "the rows computed so far are stored (run again to resume)")
        return None

    def started(self, futures) -> set:
        """Futures that a worker is processing now (queued ones have not started)."""
        running = {k for keys in self._call(self.client.processing).values() for k in keys}
        return {f for f in futures if f.key in running}

    def check(self):
        """Raise ``NoWorkers`` when the cluster has had no worker for longer than ``wait``;
        say once on stderr that the run is waiting."""
        if self._nthreads():
            if self._empty_since is not None:
                print(f"explore: dask workers connected to {self.address} again",
                      file=sys.stderr, flush=True)
            self._empty_since = None
            return
        now = time.monotonic()
        if self._empty_since is None:
            self._empty_since = now
            print(f"explore: no dask workers connected to {self.address}; waiting up to "
                  f"{self.wait:g} s for one", file=sys.stderr, flush=True)
        elif now - self._empty_since > self.wait:
            raise NoWorkers(f"no dask workers connected to {self.address} for {self.wait:g} s: "
                            "stopped; the designs not computed are left for the next run")

    def is_crash(self, exc: BaseException) -> bool:
        # raised after dask itself retried the task on other workers: final
        return type(exc).__name__ == "KilledWorker"

    def restart(self):
        pass            # dask replaces dead workers itself

    def close(self):
        if self.client is None:
            return
        try:
            self.client.close()
            if self._cluster is not None:
                self._cluster.close()
        except (OSError, TimeoutError):
            pass        # the scheduler is gone already

    def abort(self):
        self.close()


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}".rstrip(": ")


def make_backend(name: str, workers: int, scheduler: str | None = None, **dask_options):
    """The backend called ``name`` (one of ``BACKENDS``); ``dask_options`` (wait,
    connect_timeout, quiet) go to ``DaskBackend``."""
    if name == "dask":
        return DaskBackend(workers, scheduler, **dask_options).open()
    if name == "joblib":
        return LokyBackend(workers)
    raise BackendError(f"backend: must be one of {', '.join(BACKENDS)}, got {name!r}")


def execute(tasks: Iterable, fn: Callable, backend) -> Iterator[tuple]:
    """Yield ``(task, fn(task) or Lost)`` once per task taken (see the module docstring).
    ``task.limit`` is the task's own hard limit in seconds (None: none); the watchdog allows
    ``WATCHDOG_GRACE`` more, counted from when the task started on a worker."""
    source = iter(tasks)
    exhausted = False
    retry = deque()             # tasks of a broken pool, run again before new ones
    suspects = deque()          # in flight when a worker died: rerun alone
    inflight = {}               # future -> [task, started at or None, is suspect]

    def submit(task, suspect=False):
        inflight[backend.submit(fn, task)] = [task, None, suspect]

    while True:
        if suspects:
            if not inflight:
                submit(suspects.popleft(), True)
        else:
            while len(inflight) < backend.slots:
                if retry:
                    submit(retry.popleft())
                    continue
                task = None if exhausted else next(source, None)
                if task is None:
                    exhausted = True
                    break
                submit(task)
        if not inflight:
            return
        backend.check()
        done = backend.wait_any(list(inflight), POLL)
        crashed = False
        for fut in done:
            task, started, suspect = inflight.pop(fut)
            try:
                result = fut.result()
            except Exception as exc:      # noqa: BLE001 - one task never stops the study
                gone = backend.lost(exc)
                if gone is not None:      # the task did not fail: it was never finished
                    raise gone from None
                if not backend.is_crash(exc):
                    result = Lost("error", f"{type(exc).__name__}: {exc}")
                elif suspect or backend.name == "dask":
                    crashed = True
                    result = Lost("error", f"worker process died while analysing this design "
                                  f"({type(exc).__name__}: {exc})")
                else:
                    crashed = True
                    suspects.append(task)
                    continue
            yield task, result
        if crashed and backend.name == "joblib":
            # the pool is broken: every other task in flight is lost with it
            for fut, (task, _, _) in list(inflight.items()):
                inflight.pop(fut)
                suspects.append(task)
            backend.restart()
        watched = {f: v for f, v in inflight.items() if v[0].limit is not None}
        if not watched:
            continue
        now = time.monotonic()
        for fut in backend.started([f for f, v in watched.items() if v[1] is None]):
            inflight[fut][1] = now
        stuck = [f for f, (task, t0, _) in watched.items()
                 if t0 is not None and now - t0 > task.limit + WATCHDOG_GRACE]
        for fut in stuck:
            task, t0, _ = inflight.pop(fut)
            yield task, Lost("timeout", f"no answer from the worker {now - t0:.0f} s after the "
                             f"start (timeout {task.limit:g} s); worker restarted", now - t0)
            fut.cancel()
        if stuck and backend.name == "joblib":
            for fut, (task, _, _) in list(inflight.items()):
                inflight.pop(fut)
                retry.append(task)
            backend.restart()
