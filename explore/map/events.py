"""Certified events on the grid edges of a map: the family of designs along each bracket edge.

A bracket (``explore.map.boundaries``) says that the boundary crosses the segment between two
adjacent finest nodes of different max_cusps.  With ``[map] events = true`` the family between
the two designs (``cuspcore.family.family``, docs/design.md section 9) is computed on each
bracket edge; where it certifies the change, the bracket is replaced by the events that make
it: each a point of the edge with an exact enclosure of t* (a Krawczyk certificate of the swap
or fold system, arb), its counts on both sides from exact analyses (the family's samples of the
sub-segments around it).  An edge gives events only when the certified events that change
max_cusps chain exactly from the count of one end to the count of the other and no uncertified
event changes it; otherwise the bracket stays, and says why.  As in a family, that no other
event lies on the edge rests on the float tracking and on the exact analyses at the samples,
not on a proof.

Each edge runs in a sandboxed child (``call_in_child``, with the study's timeout times
``EDGE_TIMEOUT_FACTOR``) through the study's backend (``execute``), and its result is appended
to ``boundaries/_families.jsonl`` as soon as it arrives (one JSON object per line, fsynced):
a killed map resumes without recomputing the edges done.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

from cuspcore import Geometry
from cuspcore.exact import to_ratio

from ..engine.backends import Lost, execute
from ..engine.sandbox import call_in_child
from ..study.design import exact_str
from ..study.spec import FIELDS
from .boundaries import DIRECTORY

__all__ = ["EdgeTask", "edge_family", "run_edges", "event_points", "CACHE"]

CACHE = "_families.jsonl"
EDGE_TIMEOUT_FACTOR = 8      # a family makes several exact analyses: its limit, in timeouts


@dataclass(frozen=True)
class EdgeTask:
    """One bracket edge: the exact designs of its two ends (strings, as in the rows), their
    geometry ids, sigma and the study's timeout per analysis."""
    a: tuple[tuple[str, str], ...]
    b: tuple[tuple[str, str], ...]
    sigma: int
    id_a: str
    id_b: str
    timeout: float | None

    @property
    def key(self) -> str:
        return f"{self.id_a}>{self.id_b}"

    @property
    def limit(self) -> float | None:
        return None if self.timeout is None else self.timeout * EDGE_TIMEOUT_FACTOR


def _ratio(q: Fraction | None) -> str | None:
    return None if q is None else to_ratio(q)


def _events_of(values_a: dict, values_b: dict, sigma: int) -> dict:
    from cuspcore.family import family
    ga = Geometry(*(values_a[f] for f in FIELDS), sigma=sigma)
    gb = Geometry(*(values_b[f] for f in FIELDS), sigma=sigma)
    # outside="none": the counts on both sides are the samples of the sub-segments around the
    # event (exact analyses); a tighter analysis within 2^-30 of t* costs ~4x more per edge
    fam = family(ga, gb, outside="none")
    return {"events": [{"kind": e.kind, "t_lo": to_ratio(e.t_lo), "t_hi": to_ratio(e.t_hi),
                        "certified": e.certified, "before": e.max_cusps_before,
                        "after": e.max_cusps_after, "t_before": _ratio(e.t_before),
                        "t_after": _ratio(e.t_after)} for e in fam.events],
            "segments": len(fam.segments), "seconds": fam.seconds}


def edge_family(task: EdgeTask) -> dict:
    """The family of one edge, run in a sandboxed child: {"key", "status" ("ok", "error" or
    "timeout"), "message", "events" (kind, t_lo, t_hi as p/q, certified, before, after,
    t_before, t_after), "elapsed_s"}.  Never raises for a failure of the family."""
    out = call_in_child(_events_of, dict(task.a), dict(task.b), task.sigma, timeout=task.limit)
    base = {"key": task.key, "elapsed_s": out.elapsed}
    if out.kind == "ok":
        return {**base, "status": "ok", "message": "", **out.value}
    status = "timeout" if out.kind == "timeout" else "error"
    message = (f"the family exceeded {task.limit:g} s" if out.kind == "timeout"
               else str(out.value))
    return {**base, "status": status, "message": message, "events": []}


def _cache_path(path: Path) -> Path:
    return Path(path) / DIRECTORY / CACHE


def load_cache(path: Path) -> dict[str, dict]:
    """The edges already done (key -> result); a torn last line (a kill mid-write) is ignored."""
    target = _cache_path(path)
    done = {}
    if target.is_file():
        for line in target.read_text().splitlines():
            try:
                item = json.loads(line)
            except json.JSONDecodeError:
                continue
            if isinstance(item, dict) and "key" in item:
                done[item["key"]] = item
    return done


def run_edges(path: Path, tasks: list[EdgeTask], backend, echo=None, work=edge_family
              ) -> dict[str, dict]:
    """The family of every edge of ``tasks`` not in the cache, on ``backend`` (``work(task)``
    gives the result, ``edge_family`` unless replaced for tests); each result is appended to
    the cache as it arrives.  Returns every edge's result (cached ones included)."""
    done = load_cache(path)
    todo = [t for t in tasks if t.key not in done]
    target = _cache_path(path)
    target.parent.mkdir(exist_ok=True)
    with open(target, "a", encoding="utf-8") as fh:
        for n, (task, result) in enumerate(execute(todo, work, backend), 1):
            if isinstance(result, Lost):
                result = {"key": task.key, "status": result.status, "message": result.message,
                          "events": [], "elapsed_s": result.elapsed}
            fh.write(json.dumps(result) + "\n")
            fh.flush()
            os.fsync(fh.fileno())
            done[task.key] = result
            if echo is not None:
                echo(f"events: edge {n}/{len(todo)} {result['status']} "
                     f"({sum(e['certified'] for e in result['events'])} certified events)")
    return done


def _changes(result: dict, a: int, b: int) -> tuple[list[dict] | None, str]:
    """The certified events of ``result`` that change max_cusps, when they chain from ``a`` to
    ``b``; else (None, why not)."""
    if result.get("status") != "ok":
        return None, f"family {result.get('status')}: {result.get('message', '')[:200]}"
    moving = [e for e in result["events"] if e["before"] != e["after"]]
    if any(not e["certified"] for e in moving):
        return None, "the family has an uncertified event that changes max_cusps"
    chain = [a] + [x for e in moving for x in (e["before"], e["after"])] + [b]
    if not moving or any(chain[i] != chain[i + 1] for i in range(0, len(chain), 2)):
        return None, "the family's certified events do not account for the change"
    return moving, ""


def event_points(spec, brackets: list[dict], results: dict[str, dict]) -> list[dict]:
    """The boundary points with events where the family certified them: each bracket becomes
    its edge's events (kind "event") or stays a bracket (``certified_by`` then says why the
    family did not replace it)."""
    out = []
    for br in brackets:
        res = results.get(f"{br['geometry_id_a']}>{br['geometry_id_b']}")
        if res is None:
            out.append(br)
            continue
        moving, why = _changes(res, br["max_cusps_a"], br["max_cusps_b"])
        if moving is None:
            out.append({**br, "certified_by": f"{br['certified_by']}; {why}"})
            continue
        xa, xb = Fraction(br["x_lo"]), Fraction(br["x_hi"])
        ya, yb = Fraction(br["y_lo"]), Fraction(br["y_hi"])
        for e in moving:
            t_lo, t_hi = Fraction(e["t_lo"]), Fraction(e["t_hi"])
            x_lo, x_hi = xa + t_lo * (xb - xa), xa + t_hi * (xb - xa)
            y_lo, y_hi = ya + t_lo * (yb - ya), ya + t_hi * (yb - ya)
            out.append({
                **br, "x_lo": exact_str(x_lo), "x_hi": exact_str(x_hi),
                "y_lo": exact_str(y_lo), "y_hi": exact_str(y_hi),
                "max_cusps_a": e["before"], "max_cusps_b": e["after"], "kind": "event",
                "certified_by": (f"Krawczyk certificate (arb) of the {e['kind']} system of the "
                                 f"family between rows {br['geometry_id_a']} and "
                                 f"{br['geometry_id_b']}: t* in [{e['t_lo']}, {e['t_hi']}]; "
                                 f"counts: exact analyses at t = {e['t_before']} and "
                                 f"{e['t_after']}"),
                "x": float((x_lo + x_hi) / 2), "y": float((y_lo + y_hi) / 2)})
    return out


def edge_tasks(spec, lattice, brackets: list[dict]) -> list[EdgeTask]:
    """One ``EdgeTask`` per bracket, from the lattice's rows."""
    by_id = {r["geometry_id"]: r for r in lattice.rows.values()}
    tasks = []
    for br in brackets:
        ra, rb = by_id[br["geometry_id_a"]], by_id[br["geometry_id_b"]]
        tasks.append(EdgeTask(tuple((f, ra[f]) for f in FIELDS), tuple((f, rb[f]) for f in FIELDS),
                              spec.sigma, br["geometry_id_a"], br["geometry_id_b"],
                              spec.study.timeout))
    return tasks
