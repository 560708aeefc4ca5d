"""Run a study: sample its designs lazily, analyse those not yet stored, write rows in batches.

``run_study`` guarantees, when it returns normally, that the results directory holds exactly
one row per geometry of the study (resuming an interrupted run adds only the missing ones;
``retry`` recomputes the stored ``error``/``timeout`` rows and replaces them).  Interrupted
(Ctrl-C, SIGKILL), it loses at most the rows of the batch not yet written.  The two platform
orientations of a design are one task (two rows, written in the same batch).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

from ..dataset.meta import check_identity, study_meta
from ..dataset.rows import FAILED, format_statuses
from ..study.design import Candidate, iter_candidates, study_size
from ..study.identity import spec_identity
from ..study.spec import StudySpec, StudySpecError, load_spec
from .evaluate import Task, evaluate
from .loop import Direct, Progress, echo_stderr, evaluate_tasks, open_results, with_overrides

__all__ = ["run_study", "RunReport", "RETRY_KINDS", "invalid_rows", "check_retry"]

RETRY_KINDS = {"all": FAILED, "error": ("error",), "timeout": ("timeout",)}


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
        st = format_statuses(self.by_status)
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


def invalid_rows(task: Task) -> list[dict]:
    """The rows of a task whose design cuspcore refuses (no computation)."""
    return task.failed("invalid", task.candidates[0].invalid, 0.0)


def check_retry(retry: str | None) -> tuple[str, ...]:
    """The statuses that ``retry`` ('all', 'error', 'timeout' or None) recomputes."""
    if retry is None:
        return ()
    if retry not in RETRY_KINDS:
        raise ValueError(f"retry: one of {', '.join(RETRY_KINDS)}, got {retry!r}")
    return RETRY_KINDS[retry]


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
    if spec.n is None and spec.sampler != "grid":     # parse_spec allows it for extensions only
        kind = next(iter(spec.tables))
        raise StudySpecError(f"{spec.source or spec.name}: a {kind} file (a [{kind}] table and "
                             f"no n): run it with `explore {kind}`, or give n to run it as a study")
    statuses = check_retry(retry)
    spec = with_overrides(spec, workers, backend, scheduler)
    total = study_size(spec)
    path = Path(results) / spec.name
    with open_results(path, spec, echo, dask_options) as (store, pools):
        check_identity(store, spec_identity(spec), study_meta(spec), echo,
                       wanted=lambda: {c.geometry_id for c in iter_candidates(spec)})
        stored = store.ids
        redo = store.failed_ids(statuses) if statuses else set()
        report = RunReport(spec.name, path, total, 0, spec_path=spec_path)
        bar = Progress(total, len(stored) - len(redo), store.best_max_cusps(), progress,
                       spec.name)
        seen = set()

        def tasks() -> Iterator[Task | Direct]:
            group: list[Candidate] = []
            for c in iter_candidates(spec):
                group.append(c)
                if len(group) < len(spec.sigmas):
                    continue
                design, group = group, []
                seen.update(x.geometry_id for x in design if x.geometry_id in stored)
                wanted = tuple(x for x in design if x.geometry_id not in stored
                               or x.geometry_id in redo)
                if not wanted:
                    continue
                task = Task(wanted, spec.name, spec.timeout)
                yield Direct(invalid_rows(task)) if wanted[0].invalid is not None else task

        try:
            report.computed = evaluate_tasks(
                tasks(), store=store, backend=pools.current, batch_size=spec.batch_size,
                progress=bar, work=_evaluate, replace_failed=bool(redo))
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
