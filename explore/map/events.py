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

The families run as those of ``explore families`` do (``explore.family.run.run_segments``:
sandboxed, through the study's backend, one row per edge in ``results/NAME/families/`` written
as it arrives): a killed map resumes without recomputing the edges done, and
``explore.load_families(DIR)`` reads them.
"""
from __future__ import annotations

import json
from fractions import Fraction

from ..family.run import FamilyTask
from ..study.design import exact_str
from ..study.spec import FIELDS

__all__ = ["edge_tasks", "event_points"]


def _changes(row: dict, a: int, b: int) -> tuple[list[dict] | None, str]:
    """The certified events of the family ``row`` that change max_cusps, when they chain from
    ``a`` to ``b``; else (None, why not)."""
    if row.get("status") != "ok":
        return None, f"family {row.get('status')}: {(row.get('error') or '')[:200]}"
    events = json.loads(row["events"])
    moving = [e for e in events if e["max_cusps_before"] != e["max_cusps_after"]]
    if any(not e["certified"] for e in moving):
        return None, "the family has an uncertified event that changes max_cusps"
    chain = [a] + [x for e in moving for x in (e["max_cusps_before"], e["max_cusps_after"])] + [b]
    if not moving or any(chain[i] != chain[i + 1] for i in range(0, len(chain), 2)):
        return None, "the family's certified events do not account for the change"
    return moving, ""


def event_points(brackets: list[dict], tasks: list[FamilyTask], rows: dict[str, dict]
                 ) -> list[dict]:
    """The boundary points with events where the family of the edge (``rows``: family_id ->
    row, ``tasks`` in the order of ``brackets``) certified them: each bracket becomes its
    edge's events (kind "event") or stays a bracket (``certified_by`` then says why)."""
    out = []
    for br, task in zip(brackets, tasks):
        row = rows.get(task.key)
        if row is None:
            out.append(br)
            continue
        moving, why = _changes(row, br["max_cusps_a"], br["max_cusps_b"])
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
                "max_cusps_a": e["max_cusps_before"], "max_cusps_b": e["max_cusps_after"],
                "kind": "event",
                "certified_by": (f"Krawczyk certificate (arb) of the {e['kind']} system of the "
                                 f"family {task.key} between rows {br['geometry_id_a']} and "
                                 f"{br['geometry_id_b']}: t* in [{e['t_lo']}, {e['t_hi']}]; "
                                 f"counts: exact analyses at t = {e['t_before']} and "
                                 f"{e['t_after']}"),
                "x": float((x_lo + x_hi) / 2), "y": float((y_lo + y_hi) / 2)})
    return out


def edge_tasks(spec, lattice, brackets: list[dict]) -> list[FamilyTask]:
    """The family of each bracket edge, from its lower node to its upper one (``outside`` =
    "none": the counts on each side of an event are the samples of the sub-segments around
    it; analyses within 2^-30 of t* would cost ~4x more per edge)."""
    by_id = {r["geometry_id"]: r for r in lattice.rows.values()}
    tasks = []
    for br in brackets:
        ra, rb = by_id[br["geometry_id_a"]], by_id[br["geometry_id_b"]]
        tasks.append(FamilyTask(tuple((f, ra[f]) for f in FIELDS),
                                tuple((f, rb[f]) for f in FIELDS), spec.sigma, spec.study.name,
                                spec.study.timeout, outside="none", tubes=spec.tubes))
    return tasks
