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

from .rows import failure, ok_result
from .sandbox import stream_in_child
from .spec import FIELDS

__all__ = ["Task", "evaluate", "orientation_results", "failure_of"]


@dataclass(frozen=True)
class Task:
    """What a worker needs: the exact design, the orientations to analyse (in this order) and
    the hard limit per orientation in seconds.  ``key`` names the task (a geometry_id)."""
    key: str
    values: dict
    sigmas: tuple[int, ...]
    timeout: float | None

    @property
    def limit(self) -> float | None:
        """The hard limit of the whole task: ``timeout`` per orientation."""
        return None if self.timeout is None else self.timeout * len(self.sigmas)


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
    """One result per orientation of the task: its columns plus ``elapsed_s`` (wall time from
    the previous orientation's result, or from the start, so that a shared computation is
    charged to the first) and ``version``.  ``work(values, sigmas, timeout)`` is what runs in
    the sandbox (replaceable for tests); orientations it did not finish get the sandbox's
    verdict (timeout, or error for a crash)."""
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
    return [{**r, "version": cuspcore.__version__} for r in results]
