"""The work of one geometry, as run on a worker: the cuspcore pipeline in a sandboxed child.

``evaluate(task)`` never raises for a failure of the analysis: it returns the result columns of
the row with a status.  Inside a study every analysis is single-threaded (``workers=1``): the
study's parallelism is across geometries, so the machine is not oversubscribed.
"""
from __future__ import annotations

from dataclasses import dataclass

import cuspcore
from cuspcore import (CertificationError, Geometry, GeometryError, MsolveError, MsolveTimeout,
                      analyze)

from .rows import failure, ok_result
from .sandbox import call_in_child
from .spec import FIELDS

__all__ = ["Task", "evaluate", "analysis_result"]


@dataclass(frozen=True)
class Task:
    """What a worker needs: the exact geometry and the hard limit in seconds."""
    geometry_id: str
    values: dict
    sigma: int
    timeout: float | None


def analysis_result(values: dict, sigma: int, timeout: float | None) -> dict:
    """Result columns for one geometry, computed in the current process."""
    try:
        g = Geometry(*(values[f] for f in FIELDS), sigma=sigma)
    except GeometryError as exc:
        return failure("invalid", str(exc))
    try:
        return ok_result(analyze(g, workers=1, timeout=timeout))
    except MsolveTimeout as exc:
        return failure("timeout", f"MsolveTimeout: {exc}")
    except (CertificationError, MsolveError, ArithmeticError, RuntimeError, ValueError) as exc:
        # DegenerateGeometry is a CertificationError: the design is reported, not tabulated
        return failure("error", f"{type(exc).__name__}: {exc}")


def evaluate(task: Task, work=analysis_result) -> dict:
    """The row's result columns plus ``elapsed_s`` (wall time of the sandbox) and ``version``.
    ``work(values, sigma, timeout)`` is what runs in the sandbox (replaceable for tests)."""
    out = call_in_child(work, task.values, task.sigma, task.timeout, timeout=task.timeout)
    if out.kind == "ok":
        result = out.value
    elif out.kind == "timeout":
        result = failure("timeout", out.value + " (killed)")
    else:           # 'raised' (an unexpected exception) or 'crashed' (the child died)
        result = failure("error", out.value)
    return {**result, "elapsed_s": out.elapsed, "version": cuspcore.__version__}
