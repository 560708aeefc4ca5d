"""The work of one design, as run on a worker: the cuspcore pipeline in a sandboxed child.

A task is one design in one or both platform orientations: both are analysed together when
both are wanted (one discriminant-variety call serves the two robots) and each orientation
ends as its own result, with its own status.  ``evaluate(task)`` never raises for a failure of
the analysis.  Inside a study every analysis is single-threaded (``workers=1``): the study's
parallelism is across designs, so the machine is not oversubscribed.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterator

import cuspcore
from cuspcore import Geometry, GeometryError, MsolveTimeout, analyze_orientations

from ..dataset.rows import build_row, failure, ok_result
from ..study.design import Candidate
from .sandbox import stream_in_child
from ..study.spec import FIELDS

__all__ = ["Task", "evaluate", "orientation_results", "failure_of"]


@dataclass(frozen=True)
class Task:
    """One design to evaluate: its candidates (the orientations wanted, in order; they carry
    the exact values and the geometry ids), the study they belong to, the search trial and
    strategy that asked for it (None in a study) and the hard limit per orientation in
    seconds."""
    candidates: tuple[Candidate, ...]
    study: str
    timeout: float | None
    trial: int | None = None
    strategy: str | None = None

    @property
    def key(self) -> str:
        """The task's name: the geometry_id of its first orientation."""
        return self.candidates[0].geometry_id

    @property
    def values(self) -> dict:
        return self.candidates[0].values

    @property
    def sigmas(self) -> tuple[int, ...]:
        return tuple(c.sigma for c in self.candidates)

    @property
    def limit(self) -> float | None:
        """The hard limit of the whole task: ``timeout`` per orientation."""
        return None if self.timeout is None else self.timeout * len(self.candidates)

    def rows(self, results: list[dict]) -> list[dict]:
        """The rows of the task from one result per orientation, in the task's order."""
        if len(results) != len(self.candidates):
            raise ValueError(f"task {self.key}: {len(results)} results for "
                             f"{len(self.candidates)} orientations")
        return [build_row(c, self.study, r, trial=self.trial, strategy=self.strategy)
                for c, r in zip(self.candidates, results)]

    def failed(self, status: str, message: str, elapsed: float | None = None) -> list[dict]:
        """The rows of a task that gave no result (``status`` 'invalid', 'error' or 'timeout'),
        every orientation with the same message."""
        return self.rows([{**failure(status, message), "elapsed_s": elapsed,
                           "version": cuspcore.__version__} for _ in self.candidates])


def failure_of(exc: BaseException) -> dict:
    """Result columns for an analysis that raised ``exc``."""
    if isinstance(exc, MsolveTimeout):
        return failure("timeout", f"MsolveTimeout: {exc}")
    # DegenerateGeometry is a CertificationError: the design is reported, not tabulated
    return failure("error", f"{type(exc).__name__}: {exc}")


def orientation_results(values: dict, sigmas: tuple[int, ...], timeout: float | None
                        ) -> Iterator[dict]:
    """Result columns for each orientation of the design, in order, each yielded as soon as
    it is certified (computed in the current process, one DV call for both orientations)."""
    try:
        g = Geometry(*(values[f] for f in FIELDS), sigma=sigmas[0])
    except GeometryError as exc:
        for _ in sigmas:
            yield failure("invalid", str(exc))
        return
    for _, result in analyze_orientations(g, sigmas, workers=1, timeout=timeout):
        yield failure_of(result) if isinstance(result, BaseException) else ok_result(result)


def evaluate(task: Task, work=orientation_results) -> list[dict]:
    """The rows of the task, one per orientation, each with ``elapsed_s`` (wall time from the
    previous orientation's result, or from the start, so that a shared computation is charged
    to the first) and ``version``.  ``work(values, sigmas, timeout)`` is what runs in the
    sandbox (replaceable for tests); orientations it did not finish get the sandbox's verdict
    (timeout, or error for a crash)."""
    out = stream_in_child(work, task.values, task.sigmas, task.timeout, timeout=task.limit)
    results, last = [], 0.0
    for item, t in zip(out.items, out.times):
        results.append({**item, "elapsed_s": t - last})
        last = t
    missing = len(task.sigmas) - len(results)
    if missing:
        if out.kind == "timeout":
            together = (f"; {len(task.sigmas)} orientations analysed together"
                        if len(task.sigmas) > 1 else "")
            verdict = failure("timeout", f"exceeded the per-geometry timeout of "
                                         f"{task.timeout:g} s (killed{together})")
        elif out.kind == "ok":
            verdict = failure("error", "the analysis ended without a result")
        else:       # 'raised' (an unexpected exception) or 'crashed' (the child died)
            verdict = failure("error", out.value)
        share = (out.elapsed - last) / missing
        results += [{**verdict, "elapsed_s": share} for _ in range(missing)]
    return task.rows([{**r, "version": cuspcore.__version__} for r in results])
