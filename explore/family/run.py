"""Run families of designs: each segment followed by ``cuspcore.family.family`` in a sandboxed
child, through the study's backend (``execute``), one row per family written as it arrives.

``run_families`` runs the families of a study file with a ``[families]`` table into
``results/NAME/families/`` (``explore families``); ``run_segments`` is the part a map shares
for its bracket edges (``explore.map.events``).  A family that fails (an exact analysis that
times out, a degenerate design, a crash) is a row with its status and message, never lost; a
resumed run computes only the families without a row.
"""
from __future__ import annotations

import json
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable, Iterable

import cuspcore
from cuspcore import Geometry

from ..dataset.meta import check_identity, study_meta
from ..dataset.rows import format_statuses, status_counts
from ..engine.backends import Lost, execute
from ..engine.loop import echo_stderr, open_results, with_overrides
from ..engine.sandbox import call_in_child
from ..study.design import exact_str, geometry_id
from ..study.spec import FIELDS
from .spec import families_identity, load_families_spec
from .store import family_id, repair_families, scan_families, write_family

__all__ = ["FamilyTask", "evaluate_family", "run_segments", "run_families", "FamiliesReport",
           "unordered_segments", "TIMEOUT_FACTOR", "TUBES_FACTOR"]

TIMEOUT_FACTOR = 8       # a family makes several exact analyses: its limit, in study timeouts
TUBES_FACTOR = 8         # and its tubes cost 2.5x to 7x the family (bench/README.md): 8x that limit


@dataclass(frozen=True)
class FamilyTask:
    """One family: the exact designs of its two ends (field -> exact string), sigma, the study
    it belongs to, the study's timeout per analysis, ``outside`` (``cuspcore.family``'s
    choice of the analyses on each side of an event) and ``tubes`` (certified tubes)."""
    start: tuple[tuple[str, str], ...]
    end: tuple[tuple[str, str], ...]
    sigma: int
    study: str
    timeout: float | None
    outside: str = "changes"
    tubes: bool = False

    @classmethod
    def between(cls, start: dict, end: dict, sigma: int, study: str, timeout, **kw):
        strings = lambda v: tuple((f, exact_str(v[f])) for f in FIELDS)  # noqa: E731
        return cls(strings(start), strings(end), sigma, study, timeout, **kw)

    @property
    def ids(self) -> tuple[str, str]:
        return (geometry_id(dict(self.start), self.sigma), geometry_id(dict(self.end), self.sigma))

    @property
    def key(self) -> str:
        return family_id(*self.ids, self.tubes)

    @property
    def limit(self) -> float | None:
        if self.timeout is None:
            return None
        return self.timeout * TIMEOUT_FACTOR * (TUBES_FACTOR if self.tubes else 1)

    def row(self, status: str, message: str | None, result: dict | None,
            elapsed: float | None) -> dict:
        """The family's row from its result (``_family_result``) or its failure."""
        row = {"family_id": self.key, "study": self.study, "status": status, "error": message,
               "sigma": self.sigma}
        row.update({f"from_{f}": v for f, v in self.start})
        row.update({f"to_{f}": v for f, v in self.end})
        r = result or {}
        row.update({k: r.get(k) for k in ("n_events", "n_certified", "max_cusps_from",
                                           "max_cusps_to", "max_cusps_min", "max_cusps_max")})
        row["events"] = None if result is None else json.dumps(r["events"])
        row["segments"] = None if result is None else json.dumps(r["segments"])
        row["elapsed_s"], row["version"] = elapsed, cuspcore.__version__
        return row


def _family_result(start: dict, end: dict, sigma: int, outside: str, tubes: bool) -> dict:
    """In the child: the family and the summary columns of its row."""
    from cuspcore.family import family
    g0 = Geometry(*(start[f] for f in FIELDS), sigma=sigma)
    g1 = Geometry(*(end[f] for f in FIELDS), sigma=sigma)
    d = family(g0, g1, outside=outside, tubes=tubes).to_dict()
    counts = [s["max_cusps"] for s in d["segments"]]
    return {"events": d["events"], "segments": d["segments"], "n_events": len(d["events"]),
            "n_certified": sum(e["certified"] for e in d["events"]),
            "max_cusps_from": counts[0], "max_cusps_to": counts[-1],
            "max_cusps_min": min(counts), "max_cusps_max": max(counts)}


def evaluate_family(task: FamilyTask) -> dict:
    """The row of one family, computed in a sandboxed child with the limit ``task.limit``.
    Never raises for a failure of the family: it is the row's status ("error", "timeout";
    "invalid" for an end cuspcore refuses)."""
    out = call_in_child(_family_result, dict(task.start), dict(task.end), task.sigma,
                        task.outside, task.tubes, timeout=task.limit)
    if out.kind == "ok":
        return task.row("ok", None, out.value, out.elapsed)
    if out.kind == "timeout":
        return task.row("timeout", f"the family exceeded {task.limit:g} s (killed)", None,
                        out.elapsed)
    status = "invalid" if str(out.value).startswith("GeometryError") else "error"
    return task.row(status, str(out.value), None, out.elapsed)


def run_segments(path: Path, tasks: Iterable[FamilyTask], backend, *, echo=None,
                 work: Callable[[FamilyTask], dict] = evaluate_family) -> dict[str, dict]:
    """Every family of ``tasks`` without a row in ``path/families/`` computed on ``backend``
    (``work(task)`` gives the row; replaceable for tests), each row written as it arrives.
    Returns family_id -> row for all of ``tasks`` (rows already stored included).  The caller
    holds the directory's lock and closes the backend."""
    stored = {r["family_id"]: r for r in scan_families(path)[0]}
    tasks = list(tasks)
    todo = [t for t in tasks if t.key not in stored]
    for n, (task, row) in enumerate(execute(todo, work, backend), 1):
        if isinstance(row, Lost):
            row = task.row(row.status, row.message, None, row.elapsed)
        write_family(path, row)
        stored[task.key] = row
        if echo is not None:
            echo(f"family {n}/{len(todo)}: {row['status']}"
                 + (f", {row['n_certified']}/{row['n_events']} events certified, max_cusps "
                    f"{row['max_cusps_from']} -> {row['max_cusps_to']}"
                    + (_order_line(row) if task.tubes else "")
                    if row["status"] == "ok" else f" ({row['error']})"))
    return {t.key: stored[t.key] for t in tasks}


def unordered_segments(row: dict) -> tuple[int, int]:
    """(segments whose DV points' order is not certified, segments) of an ok family's row."""
    segments = json.loads(row["segments"])
    return sum(not s.get("order_certified") for s in segments), len(segments)


def _order_line(row: dict) -> str:
    missing, n = unordered_segments(row)
    return f", order certified on {n - missing}/{n} segments"


@dataclass
class FamiliesReport:
    """What a families run did (``computed`` now; ``by_status`` over all its families;
    ``rows``: the row of each family of the spec, in its order)."""
    study: str
    path: Path
    families: int = 0
    computed: int = 0
    by_status: dict = field(default_factory=dict)
    wall_s: float = 0.0
    rows: list = field(default_factory=list, repr=False)

    def line(self) -> str:
        st = format_statuses(self.by_status)
        return (f"{self.study}: {self.families} families ({st}), {self.computed} computed now; "
                f"{self.wall_s:.1f} s -> {self.path}")


def run_families(spec, *, results: str | Path = "results", workers: int | None = None,
                 backend: str | None = None, scheduler: str | None = None, progress: bool = True,
                 echo=echo_stderr, dask_options: dict | None = None,
                 _work=None) -> FamiliesReport:
    """Run (or resume) the families of ``spec`` (a study file with a ``[families]`` table, its
    ``StudySpec`` or a ``FamiliesSpec``) into ``results/<name>/families/``; raises like
    ``run_study`` (another study's directory, a busy store, a backend that cannot start)."""
    t0 = time.monotonic()
    fs = load_families_spec(spec)
    study = with_overrides(fs.study, workers, backend, scheduler)
    fs = replace(fs, study=study)
    path = Path(results) / study.name
    tasks = [FamilyTask.between(fs.start, end, fs.sigma, study.name, study.timeout,
                                tubes=fs.tubes) for end in fs.ends]
    report = FamiliesReport(study.name, path, families=len(tasks))
    with open_results(path, study, echo, dask_options) as (store, pools):
        check_identity(store, families_identity(fs), study_meta(study), echo)
        for line in repair_families(path):
            echo(line)
        before = {r["family_id"] for r in scan_families(path)[0]}
        rows = run_segments(path, tasks, pools.current, echo=echo if progress else None,
                            work=_work or evaluate_family)
        pools.current.close()
    report.rows = list(rows.values())
    report.computed = sum(1 for k in rows if k not in before)
    report.by_status = status_counts(rows.values())
    report.wall_s = time.monotonic() - t0
    return report
