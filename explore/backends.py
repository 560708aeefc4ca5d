"""Executing tasks in parallel: joblib's loky process pool, or a dask.distributed cluster.

``execute`` yields ``(task, result)`` for every task exactly once, in completion order, and
never raises because of one task: an exception becomes an ``error`` result; a worker process
that dies is replaced and the tasks it may have been running are retried one at a time (a task
that kills its worker when run alone gets an ``error`` result); a task that overstays its
timeout by far (the sandbox should have stopped it) gets a ``timeout`` result and the pool is
restarted.  Only about one task per worker is in flight, so an interrupt loses little work and
the watchdog knows when each task started.
"""
from __future__ import annotations

import time
from collections import deque
from concurrent.futures import FIRST_COMPLETED, wait
from typing import Callable, Iterable, Iterator

import cuspcore

from .rows import failure

__all__ = ["execute", "LokyBackend", "DaskBackend", "BackendError", "WATCHDOG_GRACE"]

WATCHDOG_GRACE = 30.0     # seconds past a task's timeout before the pool is declared stuck
POLL = 1.0


class BackendError(RuntimeError):
    """The backend cannot start (dask missing, scheduler unreachable)."""


def _error(message: str) -> dict:
    return {**failure("error", message), "elapsed_s": None, "version": cuspcore.__version__}


class LokyBackend:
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


class DaskBackend:
    """A dask.distributed cluster: ``scheduler`` is its address; without one a LocalCluster of
    ``workers`` single-threaded processes is started (and closed at the end)."""
    name = "dask"

    def __init__(self, workers: int, scheduler: str | None = None):
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError:
            raise BackendError("the dask backend needs dask.distributed: "
                               "pip install 'dask[distributed]'") from None
        self._cluster = None
        try:
            if scheduler:
                self.client = Client(scheduler, timeout=30)
            else:
                self._cluster = LocalCluster(n_workers=workers, threads_per_worker=1,
                                             processes=True, dashboard_address=None)
                self.client = Client(self._cluster)
        except (OSError, TimeoutError) as exc:
            raise BackendError(f"cannot connect to the dask scheduler {scheduler}: {exc}") from None
        self._n = 0
        self._slots, self._slots_at = 1, float("-inf")

    @property
    def slots(self) -> int:
        """Two tasks per worker thread (one running, one queued hides the latency); refreshed
        every few seconds, as workers may join or leave the cluster."""
        now = time.monotonic()
        if now - self._slots_at > 5:
            self._slots = 2 * max(1, sum(self.client.nthreads().values()))
            self._slots_at = now
        return self._slots

    def submit(self, fn, arg):
        self._n += 1
        # pure=False: a retried task is a new computation, not a cached result
        return self.client.submit(fn, arg, pure=False, key=f"explore-{arg.geometry_id}-{self._n}")

    def wait_any(self, futures, timeout: float) -> set:
        from dask.distributed import wait as dask_wait
        try:
            return set(dask_wait(futures, timeout=timeout, return_when="FIRST_COMPLETED").done)
        except TimeoutError:        # nothing finished within the poll interval
            return {f for f in futures if f.done()}

    def is_crash(self, exc: BaseException) -> bool:
        # raised after dask itself retried the task on other workers: final
        return type(exc).__name__ == "KilledWorker"

    def restart(self):
        pass            # dask replaces dead workers itself

    def close(self):
        self.client.close()
        if self._cluster is not None:
            self._cluster.close()

    def abort(self):
        self.close()


def execute(tasks: Iterable, fn: Callable, backend, timeout: float | None) -> Iterator[tuple]:
    """Yield ``(task, result)`` once per task (see the module docstring for the guarantees)."""
    pending = deque(tasks)
    suspects = deque()          # in flight when a worker died: rerun alone
    inflight = {}               # future -> (task, submitted at, is suspect)
    limit = None if timeout is None else (2 * timeout if backend.name == "dask" else timeout) \
        + WATCHDOG_GRACE
    while pending or suspects or inflight:
        if suspects:
            if not inflight:
                task = suspects.popleft()
                inflight[backend.submit(fn, task)] = (task, time.monotonic(), True)
        else:
            while pending and len(inflight) < backend.slots:
                task = pending.popleft()
                inflight[backend.submit(fn, task)] = (task, time.monotonic(), False)
        done = backend.wait_any(list(inflight), POLL)
        crashed = False
        for fut in done:
            task, _, suspect = inflight.pop(fut)
            try:
                result = fut.result()
            except Exception as exc:      # noqa: BLE001 - one task never stops the study
                if not backend.is_crash(exc):
                    result = _error(f"{type(exc).__name__}: {exc}")
                elif suspect or backend.name == "dask":
                    crashed = True
                    result = _error(f"worker process died while analysing this geometry "
                                    f"({type(exc).__name__}: {exc})")
                else:
                    crashed = True
                    suspects.append(task)
                    continue
            yield task, result
        if crashed:
            # the pool is broken: every other task in flight is lost with it
            for fut, (task, _, suspect) in list(inflight.items()):
                if backend.name == "joblib":
                    inflight.pop(fut)
                    suspects.append(task)
            backend.restart()
        if limit is not None:
            now = time.monotonic()
            stuck = [f for f, (_, t0, _) in inflight.items() if now - t0 > limit]
            if stuck:
                for fut in stuck:
                    task, t0, _ = inflight.pop(fut)
                    yield task, {**failure("timeout", f"no answer from the worker {now - t0:.0f} s "
                                           f"after the start (timeout {timeout:g} s); worker "
                                           "restarted"), "elapsed_s": now - t0,
                                 "version": cuspcore.__version__}
                if backend.name == "joblib":
                    for fut, (task, _, _) in list(inflight.items()):
                        inflight.pop(fut)
                        pending.appendleft(task)
                    backend.restart()
                else:
                    for fut in stuck:
                        fut.cancel()
