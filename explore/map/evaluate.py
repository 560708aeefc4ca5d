"""The designs of a map evaluated through the engine of studies: one row each, stored rows
reused (``evaluate_candidates``), for the lattice's nodes and the regions' sample points."""
from __future__ import annotations

from typing import Iterator

from ..engine.evaluate import Task
from ..engine.loop import Direct, evaluate_tasks
from ..engine.run import invalid_rows
from ..study.design import Candidate

__all__ = ["evaluate_candidates"]


def evaluate_candidates(candidates, stored: dict, store, pool, study, bar, work
                        ) -> tuple[dict, int]:
    """The row of every candidate (geometry_id -> row): the stored one, or computed now
    through the engine (an invalid design gets its invalid row at once); and the number of
    rows written.  Closes ``pool``."""
    out: dict[str, dict] = {}
    todo: dict[str, Candidate] = {}

    def tasks() -> Iterator[Task | Direct]:
        for c in candidates:
            if c.geometry_id in out or c.geometry_id in todo:
                continue
            if c.geometry_id in stored:
                out[c.geometry_id] = stored[c.geometry_id]
                continue
            todo[c.geometry_id] = c
            task = Task((c,), study.name, study.timeout)
            if c.invalid is not None:
                rows = invalid_rows(task)
                out[c.geometry_id] = rows[0]
                yield Direct(rows)
                continue
            yield task

    def on_rows(task: Task, rows: list[dict]):
        out[task.key] = rows[0]

    written = evaluate_tasks(tasks(), store=store, backend=pool, batch_size=study.batch_size,
                             progress=bar, work=work, on_rows=on_rows)
    return out, written
