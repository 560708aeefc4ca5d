"""Families of designs: how the DV points move with the design, and where the ladder changes.

Three layers (docs/design.md section 9; the polynomials are in ``cuspcore.family.system``):

* ``sensitivities(g)``: d rho1*/dp for every DV point of ``analyze(g)`` and each design
  parameter (or one direction), by the implicit function theorem on the local DV system
  G_k = (E4, J, M_k, D_k, BX, B) at the DV point's certified msolve box (no msolve call beyond
  the analysis).  Floats: the value is the derivative of the smooth function rho1*(p) at the
  float-polished point (measured against finite differences of exact analyses: ~1e-11
  relative); with ``certified=True`` also an enclosure (an interval solve of the same linear
  system over the DV point's certified box).
* ``track(...)``: predictor-corrector continuation in t of every real DV point along a segment
  of designs, with step control, recording candidate events (swaps: two tracked rho1 cross;
  folds: a tracked point cannot be continued / det G_Z changes sign).  Floats, steering only.
* ``family(g0, g1)``: the ordered events, each certified by a Krawczyk test of its augmented
  square system (``cuspcore.family.events``), and the sub-segments between them, whose ladders
  follow by arithmetic from the exact analysis at t = 0 and the events
  (``cuspcore.family.ladders``), checked against the exact analysis at t = 1; when that check
  fails (or ``exact_segments=True``), from an exact ``analyze`` at a short rational inside each
  sub-segment and just outside each event, as before.

What is proven and what is not (also in ``Family.to_dict()['guarantee']``): every event with
``certified=True`` is proven (a solution of its event system lies in its box, so t* lies in
[t_lo, t_hi]); the ends' ladders are exact analyses; a ladder by arithmetic is exact if no
event was missed, and a missed event that changes the ladder at t = 1 (or the one-to-one end of
the tracks) sends the family back to exact analyses; that no event lies unseen between two
samples rests on the float tracking and is not a proof (no segment is ``complete``; one
is ``order_certified`` only when ``tubes=True`` proves it: ``cuspcore.family.tubes``).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from fractions import Fraction

import numpy as np

from ..analysis.counting import Analysis, analyze
from ..arith.balls import PRECISION as _PRECISION, arb_precision, ball
from ..arith.exact import check_timeout, simplest_between, to_str
from ..errors import DegenerateGeometry, MsolveTimeout, TimeLimit
from ..model import Geometry
from .arcs import fold_arc, separated
from .events import (EventCertificate, certify_fold, certify_fold_near, certify_swap,
                     fold_point)
from .ladders import FOLD_PAIRS, SINGULAR_PAIRS, Change, Inconsistent, replay
from .local import box_points, choose_minor, polish
from .system import SegmentSystem, edge_designs, similar_designs, vertex_designs
from .tubes import LagrangeSystem, holds_swap, order_between, refine, refine_ends, tube
from .tracking import (EventGuess, TrackedPoint, Tracking, pair_folds, swap_guess, time_left,
                       track)
from .unseen import locate_fold

__all__ = ["Event", "Segment", "Family", "family", "family_table", "GUARANTEE"]


@dataclass(frozen=True)
class Event:
    """One event of a family: ``kind`` ("swap", "fold" or "degenerate"), the tracked points
    involved (labels, none for a fold located from exact analyses, and their rho1 at t*,
    floats), the exact enclosure [t_lo, t_hi] of t*
    (proven when ``certified``: ``certified_by`` says how; else a float bracket from the
    tracking), the segments' samples ``t_before`` < t_lo and ``t_after`` > t_hi (or the exact
    analyses just outside), the counts on both sides, and the Krawczyk certificate if any."""
    kind: str
    labels: tuple
    rho1: tuple
    t_lo: Fraction
    t_hi: Fraction
    certified: bool
    t_before: Fraction | None = None
    t_after: Fraction | None = None
    max_cusps_before: int | None = None
    max_cusps_after: int | None = None
    counts_before: tuple | None = None
    counts_after: tuple | None = None
    certificate: EventCertificate | None = None
    certified_by: str | None = None

    def to_dict(self) -> dict:
        return {"kind": self.kind, "points": list(self.labels), "rho1": list(self.rho1),
                "t_lo": to_str(self.t_lo), "t_hi": to_str(self.t_hi),
                "t": float((self.t_lo + self.t_hi) / 2),
                "t_before": None if self.t_before is None else to_str(self.t_before),
                "t_after": None if self.t_after is None else to_str(self.t_after),
                "max_cusps_before": self.max_cusps_before,
                "max_cusps_after": self.max_cusps_after,
                "counts_before": None if self.counts_before is None else list(self.counts_before),
                "counts_after": None if self.counts_after is None else list(self.counts_after),
                "certified": self.certified, "certified_by": self.certified_by,
                "certificate": None if self.certificate is None else self.certificate.to_dict()}


@dataclass(frozen=True)
class Segment:
    """A sub-segment ]t_lo, t_hi[ between events: its ladder ``counts`` (``max_cusps``, number
    of DV points), known as ``counts_by`` says ("arithmetic": from the ladder at t = 0 and the
    events; else "exact analysis at t=SAMPLE"); ``order_certified``: every DV point of the
    segment lies in a certified tube over all of it (next to a fold, in its tube and then on
    the certified arc through the fold, ``cuspcore.family.arcs``) and their order is proven
    (only with ``family(..., tubes=True)``), and ``complete``: no event is missed (not
    claimed today: births are not excluded, see ``GUARANTEE``)."""
    t_lo: Fraction
    t_hi: Fraction
    sample: Fraction
    max_cusps: int
    counts: tuple
    dv_points: int
    complete: bool = False
    order_certified: bool = False
    counts_by: str = ""

    def to_dict(self) -> dict:
        return {"t_lo": to_str(self.t_lo), "t_hi": to_str(self.t_hi),
                "sample": to_str(self.sample), "max_cusps": self.max_cusps,
                "counts": list(self.counts), "dv_points": self.dv_points,
                "complete": self.complete, "order_certified": self.order_certified,
                "counts_by": self.counts_by}


GUARANTEE = ("events with certified=true: certified_by says how (a Krawczyk proof that the "
             "event system has exactly one solution in the box, so t* lies in [t_lo, t_hi]; "
             "swap: two distinct DV points of p(t*) with equal rho1; fold: a degenerate "
             "critical point of rho1 on the cusp curve, or, with singular=true in its "
             "certificate, a point of the cusp curve where the tangent is not proven non-zero "
             "(a singular point of the curve)); segments with counts_by=arithmetic: "
             "the ladder follows from the exact ladder at t = 0 through the certified events "
             "(a swap exchanges two adjacent DV points, a fold removes an adjacent pair or, "
             "for points tracked back from t = 1, inserts one), and "
             "the ladder so computed at t = 1 equals the exact analysis there, with the "
             "tracked DV points ending one to one at its DV points; it is exact if no event "
             "was missed between samples; counts_by=exact analysis at t=T: the ladder is the "
             "exact analysis of the design p(T); order_certified=true (only with tubes=true): "
             "every tracked DV point of the segment (as many as its ladder has) lies in a chain "
             "of Krawczyk boxes of its Lagrange system over all of it, the chains meet the exact "
             "DV points of t = 0 and t = 1 one to one, and the order of every pair is proven on "
             "the segment (next to a certified fold, the fold's two DV points lie in their "
             "chains up to a t_cut and from there on a certified arc through the fold: a chain "
             "of Krawczyk boxes of the Lagrange system with a pose coordinate as parameter "
             "(at a singular fold, with projective multipliers), joined to both chains, on "
             "which t has exactly one critical point, the certified fold, and along which the "
             "two points' rho1 keep one order, by the envelope theorem, or at a singular fold "
             "as rho1 is monotone along the arc); "
             "complete=false everywhere: a pair of DV points born from complex solutions and "
             "dying again, which neither end sees, is not excluded, and without a certified "
             "order neither are two swaps of one pair between two samples (docs/design.md "
             "section 9)")


@dataclass
class Family:
    """The result of ``family``: the two ends, the ordered events, the sub-segments, the
    tracking (floats, for display), the exact analyses made (t -> Analysis), the seconds spent
    and ``notes`` (why the segments were re-derived by exact analyses, when they were)."""
    g0: Geometry
    g1: Geometry
    events: list
    segments: list
    tracking: Tracking
    analyses: dict
    seconds: dict
    notes: list = field(default_factory=list)

    def to_dict(self) -> dict:
        """The JSON object of the contract (docs/design.md section 9)."""
        return {"from": self.g0.as_strings(), "to": self.g1.as_strings(),
                "sigma": self.g0.sigma,
                "events": [e.to_dict() for e in self.events],
                "segments": [s.to_dict() for s in self.segments],
                "guarantee": GUARANTEE, "notes": list(self.notes),
                "seconds": dict(self.seconds)}


def _counts(a: Analysis) -> tuple:
    return tuple(iv.cusps for iv in a.intervals)


def _short(lo: Fraction, hi: Fraction) -> Fraction:
    return simplest_between(lo, hi)


class _Analyses:
    """The exact analyses of a family, each made once, within the family's deadline."""

    def __init__(self, seg: SegmentSystem, g0, g1, workers: int, timeout, deadline):
        self.seg, self.g0, self.g1 = seg, g0, g1
        self.workers, self.timeout, self.deadline = workers, timeout, deadline
        self.done: dict = {}

    def __call__(self, t: Fraction) -> Analysis:
        if t not in self.done:
            g = self.g0 if t == 0 else self.g1 if t == 1 else self.seg.geometry(t)
            left = time_left(self.deadline)
            try:
                self.done[t] = analyze(g, workers=self.workers, timeout=left, keep_dv=True)
            except MsolveTimeout:
                if self.deadline is None:
                    raise
                raise TimeLimit(f"the family exceeded its time limit of {self.timeout:g} s "
                                f"(in the exact analysis at t = {to_str(t)})") from None
            except DegenerateGeometry as exc:
                where = {0: "the start design (t = 0)", 1: "the end design (t = 1)"}.get(
                    t, f"the design at t = {to_str(t)} of the segment")
                raise DegenerateGeometry(f"{where} is degenerate: {exc}") from None
        return self.done[t]


def family(g0: Geometry, g1: Geometry, *, workers: int = 1, hmax: float = 1 / 32,
           outside: str = "changes", window: Fraction = Fraction(1, 2 ** 30),
           certify: bool = True, timeout: float | None = None,
           exact_segments: bool = False, tubes: bool = False) -> Family:
    """The family p(t) = (1 - t) g0 + t g1, t in [0, 1] (exact, same sigma).

    0. a design of the segment whose platform is directly similar to its base (degenerate,
       found exactly: ``similar_designs``) raises ``DegenerateGeometry`` naming its t, at once;
    1. exact analyses (with DV boxes) at t = 0 and t = 1 (a degenerate end raises
       ``DegenerateGeometry`` naming it);
    2. float tracking of every DV point of t = 0 (``track``), and backward from t = 1 of the
       DV points of t = 1 that no forward track reaches (born along the segment: where they
       merge is a birth), and from each fold that only one tracked point reaches, its partner
       (``_partners``: a pair living inside the segment), guessing events, each certified
       (``certify_swap`` / ``certify_fold``, in the tracked minors and, when those fail, in
       others; one that is not is reported ``certified=False``);
    3. every segment's ladder by arithmetic from the ladder at t = 0 and the events
       (``cuspcore.family.ladders``), checked against the exact analysis at t = 1 (its ladder,
       and the tracked points ending one to one at its DV points).  When that check fails (an
       event the tracking did not see, one that is not certified or does not fit), the family
       says why in ``notes`` and falls back to step 3';
    3'. (``exact_segments``, or the fallback) an exact analysis at a short rational inside each
       sub-segment, and, for the events that change max_cusps (``outside`` "changes"; "all":
       every event), just outside their enclosures (within ``window``); a change of the DV
       count there that the tracking does not explain is located and certified as a fold when
       two samples' numbers of DV solutions differ by two (``locate_fold``), else reported
       uncertified.

    4. (``tubes``, with ladders by arithmetic) certified tubes of every tracked point
       (``cuspcore.family.tubes``), arcs through the certified folds joining the tubes of
       their pairs (``cuspcore.family.arcs``) and, per segment, ``order_certified`` when the
       tubes (and arcs) of its DV points cover it and the order of every pair is proven there
       (``_prove_order``).

    ``timeout`` (seconds) bounds the whole family: every msolve call gets the time left, the
    tracking and the proofs stop at the deadline, and ``TimeLimit`` is raised when it passes."""
    seconds = {}
    clock = time.perf_counter()
    deadline = None if timeout is None else time.monotonic() + check_timeout(timeout)
    seg = SegmentSystem.between(g0, g1)
    for lo, hi in similar_designs(seg):
        where = {0: "the start design (t = 0)", 1: "the end design (t = 1)"}.get(
            lo if lo == hi else None,
            f"the design at t = {to_str(lo)}" if lo == hi else
            f"a design at t in [{to_str(lo)}, {to_str(hi)}]")
        raise DegenerateGeometry(f"{where} of the segment has its platform directly similar to "
                                 "its base: a degenerate design (docs/design.md section 4); a "
                                 "family does not reach or cross one (end the segment before "
                                 "it)")
    analysis = _Analyses(seg, g0, g1, workers, timeout, deadline)
    a0, a1 = analysis(Fraction(0)), analysis(Fraction(1))
    dv0 = a0.dv
    starts, origin = [], []
    for n, z0 in box_points(g0, dv0):
        chosen = choose_minor(seg, z0, 0.0, dv0.vanishing or (0, 1))
        if chosen is not None:
            starts.append(chosen)
            origin.append(n)
    seconds["analyses_ends"] = time.perf_counter() - clock
    tr = track(seg, starts, 0.0, 1.0, hmax=hmax, deadline=deadline)
    born = _born(seg, tr, a1, g1, hmax, deadline)
    if born is not None:
        tr, born_origin = born
    else:
        born_origin = []
    tr = _partners(seg, tr, hmax, deadline)
    seconds["tracking"] = tr.seconds
    clock = time.perf_counter()
    events = _certified_events(seg, tr, certify)
    seconds["certification"] = time.perf_counter() - clock
    notes = [_vertex_note(seg, i, lo, hi) for i, (lo, hi) in vertex_designs(seg)]
    notes += [_edge_note(seg, pair, lo, hi) for pair, (lo, hi) in edge_designs(seg)]
    if not exact_segments:
        out = _by_arithmetic(seg, tr, events, a0, a1, origin, born_origin, g1, notes)
        if out is not None:
            if tubes:
                clock = time.perf_counter()
                out = _prove_order(seg, tr, *out, a0, a1, notes, deadline)
                seconds["tubes"] = time.perf_counter() - clock
            return Family(g0, g1, *out, tr, analysis.done, seconds, notes)
    clock = time.perf_counter()
    evs, segments = _by_exact_analyses(tr, events, analysis, outside, window, certify)
    seconds["analyses_segments"] = time.perf_counter() - clock
    return Family(g0, g1, evs, segments, tr, analysis.done, seconds, notes)


def _vertex_note(seg: SegmentSystem, i: int, lo: Fraction, hi: Fraction) -> str:
    """What a family says of a vertex design on its segment (``vertex_designs``)."""
    A2x, A3x, A3y, d1, _, d3 = (float(v) for v in seg.design((lo + hi) / 2))
    side, far = {2: (d1, A2x), 3: (d3, float(np.hypot(A3x, A3y)))}.get(i, (0.0, 0.0))
    reach = "rho1 = 0" if i == 1 else f"rho1 ~ {abs(side - far):.6g} and {side + far:.6g}"
    return (f"{_where(lo, hi)} a vertex design: the platform's angle at B{i} equals the "
            f"base's at A{i} (modulo pi), so the two poses with B{i} at A{i} and the "
            f"platform's sides there along the base's are points of the cusp curve (leg {i} of "
            f"length 0; {reach}); "
            "near it DV points can crowd at those rho1, and events there can stay uncertified "
            "(docs/design.md section 9)")


def _edge_note(seg: SegmentSystem, pair: tuple, lo: Fraction, hi: Fraction) -> str:
    """What a family says of an edge design on its segment (``edge_designs``)."""
    i, j = pair
    if i == 1:
        reach = "rho1 = 0"
    else:
        # B1 of the platform placed with B2 at A2 and B3 at A3 (floats: for the note only)
        A2x, A3x, A3y, d1, d2, d3 = (float(v) for v in seg.design((lo + hi) / 2))
        b3x = (d1 ** 2 + d3 ** 2 - d2 ** 2) / (2 * d1)
        b3y = seg.sigma * float(np.sqrt(max(d3 ** 2 - b3x ** 2, 0.0)))
        turn = np.arctan2(A3y, A3x - A2x) - np.arctan2(b3y, b3x - d1)
        reach = f"rho1 ~ {float(np.hypot(A2x - d1 * np.cos(turn), -d1 * np.sin(turn))):.6g}"
    return (f"{_where(lo, hi)} an edge design: the platform's side B{i}B{j} has the length of "
            f"the base's A{i}A{j}, so the pose with B{i} at A{i} and B{j} at A{j} is a point of "
            f"the cusp curve (legs {i} and {j} of length 0; {reach}); near it DV points can "
            "crowd at that rho1, and events can stay uncertified (docs/design.md section 9)")


def _where(lo: Fraction, hi: Fraction) -> str:
    """Where on the segment an exact enclosure of t lies, for a note."""
    if (lo, hi) == (0, 1):
        return "every design of the segment is"
    if lo == hi:
        return f"t = {to_str(lo)} is"
    return f"t ~ {float(lo):.10f} (exact enclosure of width {float(hi - lo):.0e}) is"


# half-lengths of the shorter pieces where an order is not proven (next to a swap: two rho1
# nearer than a long piece encloses them), tried in turn
REFINE_PIECES = tuple(Fraction(1, 2 ** n) for n in (6, 9, 12, 15))
REFINE_ROUNDS = 16
REFINE_PLACES = 16                 # the places refined per round, at most


def _exact(v: float) -> Fraction:
    return Fraction(0) if v <= 0 else Fraction(1) if v >= 1 else Fraction(v)


def _prove_order(seg: SegmentSystem, tr: Tracking, evs: list, segments: list, a0: Analysis,
                 a1: Analysis, notes: list, deadline):
    """``segments`` with ``order_certified`` set where it is proven: the tubes of the tracked
    points alive on the segment cover it (the two of a fold at its end or start up to the
    arc through it: ``_fold_arcs``), they are as many as its DV points, the tubes at
    t = 0 and t = 1 meet the exact DV points there one to one, and every pair's order is
    proven on the segment (next to a swap of the pair, identified as the tubes' own points
    by ``holds_swap``, from the sign of d(rho_i^2 - rho_j^2)/dt)."""
    systems, tubes = {}, {}
    for p in tr.points:
        lo, hi = _exact(p.ts[0]), _exact(p.ts[-1])
        anchor = lo if lo == 0 else hi if hi == 1 else Fraction(round((lo + hi) * 2 ** 19),
                                                                2 ** 20)
        tubes[p.label] = _tube(seg, systems, p, lo, hi, anchor, deadline)
    ends = ((a0, Fraction(0)), (a1, Fraction(1)))
    if not all(_ends_match(tubes, a, t) for a, t in ends):
        for tb in tubes.values():          # tighter enclosures where the exact analyses are
            refine_ends(systems[tb.k], tr.points[tb.label], tb)
    if not all(_ends_match(tubes, a, t) for a, t in ends):
        notes.append("the tubes at t = 0 or t = 1 do not meet the exact DV points one to one: "
                     "no segment's order is certified")
        return evs, segments
    # an end of a segment -> (the pair that swaps there, identified; the other end of the
    # swap's enclosure: the two rho1 are equal somewhere between the two ends)
    swaps = {}
    for e in evs:
        if e.kind == "swap" and e.certificate is not None:
            i, j = e.labels
            box, t = e.certificate.box, (e.t_lo, e.t_hi)
            if holds_swap(tubes[i], systems[tubes[i].k], [*box[0:4], *box[8:10]], t) and \
                    holds_swap(tubes[j], systems[tubes[j].k], [*box[4:8], *box[8:10]], t):
                swaps[e.t_hi] = (frozenset(e.labels), e.t_lo)
                swaps[e.t_lo] = (frozenset(e.labels), e.t_hi)
    arcs = _fold_arcs(evs, segments, tubes, systems, swaps, tr, deadline)
    out = []
    for s in segments:
        arc = arcs.get((s.t_lo, s.t_hi))
        # with an arc through the fold at one end: its two tubes up to the arc's t_cut (where
        # ``_fold_arcs`` proved their own order)
        part = _tubes_part(arc, s)
        near = set() if arc is None else set(arc.labels)
        alive = [t for t in tubes.values() if t.covers(s.t_lo, s.t_hi) or
                 (t.label in near and t.covers(part.t_lo, part.t_hi))]
        proven = len(alive) == s.dv_points and all(
            (near == {a.label, b.label} or
             _pair_order(a, b, part if near & {a.label, b.label} else s, swaps, systems, tr,
                         deadline)) and _arc_order(arc, a, b, s, systems, tr)
            for n, a in enumerate(alive) for b in alive[n + 1:])
        out.append(replace(s, order_certified=proven))
    pieces = sum(len(t.pieces) for t in tubes.values())
    gaps = sum(len(t.gaps) for t in tubes.values())
    folds = sum(e.kind == "fold" for e in evs)
    moved = sum(t.k != tr.points[t.label].k for t in tubes.values())
    notes.append(f"tubes: {pieces} certified pieces, {gaps} gaps"
                 + (f", {moved} in another minor's system" if moved else "")
                 + f"; arcs through {len(arcs)} of "
                 f"{folds} folds; order certified on {sum(s.order_certified for s in out)} of "
                 f"{len(out)} segments")
    return evs, out


# the distances from a fold at which its arc takes over from the tubes, tried in turn: near
# the fold the tubes do not separate the pair (their rho1 differ by ~(t* - t)^(3/2)), far from
# it the arc's pieces do not certify
ARC_REACH = tuple(Fraction(1, 2 ** n) for n in (11, 13, 9, 15, 7))


def _fold_arcs(evs: list, segments: list, tubes: dict, systems: dict, swaps: dict,
               tr: Tracking, deadline) -> dict:
    """(t_lo, t_hi) of a segment -> the certified arc (``cuspcore.family.arcs``) through the
    fold at its end (the pair dies there) or at its start (the pair is born there), joining
    the tubes of the fold's two DV points at a t (``ARC_REACH`` from the fold) up to which
    the tubes prove the pair's order, where one is found."""
    out = {}
    for e in evs:
        cert = e.certificate
        if e.kind != "fold" or cert is None or len(e.labels) != 2 or \
                any(tubes[x].k != cert.minors[0] or not tubes[x].pieces for x in e.labels):
            continue
        pair = [tubes[x] for x in e.labels]
        death = all(tb.pieces[-1].t_hi <= e.t_lo for tb in pair)
        birth = all(tb.pieces[0].t_lo >= e.t_hi for tb in pair)
        seg = next((s for s in segments if (s.t_hi == e.t_lo if death else s.t_lo == e.t_hi)),
                   None)
        if death == birth or seg is None:
            continue
        for reach in ARC_REACH:
            time_left(deadline)
            t_cut = e.t_lo - reach if death else e.t_hi + reach
            if not all(tb.covers(*((seg.t_lo, t_cut) if death else (t_cut, seg.t_hi)))
                       for tb in pair):
                continue
            arc = fold_arc(systems[cert.minors[0]], cert, *pair, t_cut, death,
                           deadline=deadline)
            if arc is None:
                continue
            part = _tubes_part(arc, seg)
            if all(tb.covers(part.t_lo, part.t_hi) for tb in pair) and \
                    _pair_order(*pair, part, swaps, systems, tr, deadline):
                out[(seg.t_lo, seg.t_hi)] = arc
                break
    return out


def _tubes_part(arc, s: Segment) -> Segment:
    """The part of the segment ``s`` that the tubes cover up to the arc at its end (all of it
    without an arc)."""
    if arc is None:
        return s
    return replace(s, **({"t_hi": arc.t_cut} if arc.before else {"t_lo": arc.t_cut}))


def _arc_order(arc, a, b, s, systems: dict, tr: Tracking) -> bool:
    """On the arc's part of the segment ``s``: the arc's two DV points (ordered by the arc's
    proof) against every other tube (with a short piece of that tube over the part where its
    own pieces enclose rho1 too loosely); True when the segment has no arc or neither is
    its."""
    if arc is None:
        return True
    lo, hi = (arc.t_cut, s.t_hi) if arc.before else (s.t_lo, arc.t_cut)
    mine = {a.label, b.label} & set(arc.labels)
    if not mine or len(mine) == 2:
        return True
    other = b if a.label in mine else a
    return separated(arc, other, lo, hi) or (
        refine(systems[other.k], tr.points[other.label], other, lo, hi)
        and separated(arc, other, lo, hi))


def _pair_order(a, b, s, swaps: dict, systems: dict, tr: Tracking, deadline) -> bool:
    """The order of two tubes proven on the segment ``s``; where it is not (two rho1 nearer
    than a long piece encloses them: next to a swap, or two DV points close all along), with
    shorter pieces of both tubes at every place that failed (at most ``REFINE_PLACES`` per
    round; the first length of ``REFINE_PIECES`` shorter than the longer piece that failed
    there, the next at once where those do not certify), at most ``REFINE_ROUNDS`` rounds."""
    pair = {a.label, b.label}
    left, right = (swaps.get(x, (None, None)) for x in (s.t_lo, s.t_hi))
    zero_left = left[1] if left[0] == pair else None
    zero_right = right[1] if right[0] == pair else None
    for _ in range(REFINE_ROUNDS):
        time_left(deadline)
        failed = []
        if order_between(a, b, s.t_lo, s.t_hi, zero_left=zero_left, zero_right=zero_right,
                         failed=failed) is not None:
            return True
        if not failed:
            return False
        # every place that failed this round (two DV points close all along fail at many),
        # with pieces shorter than the longer of the two that failed there
        for x, y in failed[:REFINE_PLACES]:
            used = [p.t_hi - p.t_lo for p in (a.piece_at(x, y), b.piece_at(x, y)) if p]
            level = next((n for n, half in enumerate(REFINE_PIECES)
                          if 2 * half < max(used, default=1)), len(REFINE_PIECES))
            centre = Fraction(round((x + y) * 2 ** 23), 2 ** 24)
            # a length whose pieces do not certify there (too long for a nearly singular
            # system) is passed over at once: the next shorter one in the same round
            while level < len(REFINE_PIECES):
                half = REFINE_PIECES[level]
                if all([refine(systems[tb.k], tr.points[tb.label], tb,
                               max(centre - half, tb.pieces[0].t_lo),
                               min(centre + half, tb.pieces[-1].t_hi)) for tb in (a, b)]):
                    break
                level += 1
            else:
                return False
    return False


# a tube that leaves more than this of its range uncovered in its own minor's system is grown
# again in the others' (a gap before a fold is shorter: every L_k is singular at the fold)
STRAY_GAP = Fraction(1, 2 ** 12)


def _tube(seg: SegmentSystem, systems: dict, p: TrackedPoint, lo: Fraction, hi: Fraction,
          anchor: Fraction, deadline):
    """The tube of the tracked point ``p`` over [lo, hi] in the system L_k of its minor k; where
    that one leaves more than ``STRAY_GAP`` uncovered, the tube of another minor's system that
    leaves least (L_k can be nearly singular all along a stretch of a DV point where the
    others are not: its pieces fail there, theirs certify).  A tube in any L_k' is a DV
    point's (its pieces check that one minor of the rows {dE_i : i != k'} is non-zero), so
    what the tubes prove does not depend on the choice; ``systems`` (k -> L_k) gains the
    systems built."""
    def grown(k):
        if k not in systems:
            systems[k] = LagrangeSystem(seg, k)
        return tube(systems[k], p, lo, hi, anchor, deadline=deadline)

    def uncovered(tb):
        return sum(b - a for a, b in tb.gaps)
    best = grown(p.k)
    for k in range(len(seg.M)):
        if uncovered(best) <= STRAY_GAP:
            break
        if k != p.k and uncovered(other := grown(k)) < uncovered(best):
            best = other
    return best


def _ends_match(tubes: dict, a: Analysis, t: Fraction) -> bool:
    """Every tube reaching ``t`` meets exactly one exact DV point of ``a`` there (rho1^2 of its
    box against the point's isolating interval squared), distinct tubes distinct points, and
    every DV point is met."""
    hits = []
    with arb_precision(_PRECISION["events"]):
        for tb in tubes.values():
            if not tb.covers(t, t):
                continue
            r2 = tb.piece_at(t, t).rho2(t, t)
            met = [n for n, d in enumerate(a.dv_points)
                   if r2.overlaps(ball(d.lo ** 2, d.hi ** 2))]
            if len(met) != 1:
                return False
            hits.append(met[0])
    return len(hits) == len(set(hits)) == len(a.dv_points)


def _end_matching(tr: Tracking, a1: Analysis, labels=None) -> dict | None:
    """box number at t = 1 -> the label of the tracked point (of ``labels``, default all) that
    reaches t = 1 nearest to it (within 1e-6 of its size), when that is one to one; None
    otherwise.  Boxes are numbered as ``box_points`` lists them."""
    pts = [p for p in tr.points if p.ts[-1] >= 1 - 1e-12 and (labels is None or p.label in labels)]
    boxes = [b for group in a1.dv.boxes for b in group]
    out = {}
    for n, box in enumerate(boxes):
        mid = np.array([float((lo + hi) / 2) for lo, hi in zip(box.lo, box.hi)])
        d = [float(np.max(np.abs(np.asarray(p.zs[-1][:5]) - mid))) for p in pts]
        if not d:
            continue
        i = int(np.argmin(d))
        if d[i] <= 1e-6 * (1 + float(np.max(np.abs(mid)))):
            if pts[i].label in out.values():
                return None
            out[n] = pts[i].label
    return out if len(out) == len(pts) else None


def _born(seg: SegmentSystem, tr: Tracking, a1: Analysis, g1: Geometry, hmax: float,
          deadline) -> tuple[Tracking, list[int]] | None:
    """The points born along the segment: the DV points of t = 1 that no forward track reaches,
    tracked backward from t = 1 (where they merge, a fold seen from its right: a birth), as
    one tracking with the forward one (their labels after the forward ones, their states in
    increasing t), with the swap candidates between born and forward points (their rho1
    cross); and the DV point of t = 1 of each born label.  None when the forward ends do not
    match t = 1 one to one, or nothing is born."""
    matched = _end_matching(tr, a1)
    if matched is None or any(len(group) != 1 for group in a1.dv.boxes):
        return None
    unmatched = [(n, z) for n, z in box_points(g1, a1.dv) if n not in matched]
    if not unmatched:
        return None
    starts, origin = [], []
    for n, z in unmatched:
        chosen = choose_minor(seg, z, 1.0, a1.dv.vanishing or (0, 1))
        if chosen is not None:
            starts.append(chosen)
            origin.append(n)
    back = track(seg, starts, 1.0, 0.0, hmax=hmax, deadline=deadline)
    shift = len(tr.points)
    points = list(tr.points)
    for p in back.points:
        p.label += shift
        p.ts, p.zs, p.dets = p.ts[::-1], p.zs[::-1], p.dets[::-1]
        _cut_at_stopped(p, tr.points)
        points.append(p)
    cands = list(tr.candidates)
    for c in back.candidates:
        cands.append(EventGuess(c.kind, tuple(label + shift for label in c.labels), c.t, c.u0,
                                c.minors))
    for b in points[shift:]:
        for f in points[:shift]:
            cands += _crossings(f, b)
    return Tracking(points, cands, tr.steps + back.steps, tr.seconds + back.seconds), origin


def _cut_at_stopped(b: TrackedPoint, forward: list) -> None:
    """A point tracked back from t = 1 that reaches t = 0 is a DV point of t = 0, so one that
    a forward track followed until it stopped before t = 1 (where DV points collapse, e.g. at
    an edge design, docs/design.md section 9, where they pass through one pose): the two are
    one DV point, and ``b`` keeps only its states after that stop (without the cut the two
    tracks of one point cross again and again in floats, each crossing a swap that no
    certificate holds).  Steering only: the events found are certified as the others."""
    if b.stopped is not None or b.ts[0] > 1e-12:
        return
    for f in forward:
        if f.stopped is None or f.ts[-1] >= 1 - 1e-12:
            continue
        scale = 1 + float(np.max(np.abs(np.asarray(f.zs[0][:5]))))
        if float(np.max(np.abs(np.asarray(f.zs[0][:5]) - np.asarray(b.zs[0][:5])))) > \
                1e-6 * scale:
            continue
        keep = [n for n, t in enumerate(b.ts) if t >= f.ts[-1]]
        if len(keep) >= 2:
            b.ts, b.zs, b.dets = ([x[n] for n in keep] for x in (b.ts, b.zs, b.dets))
            b.stopped = f.stopped
        return


PARTNER_DT = 1e-6      # how far from a fold, in t, its partner's track starts
PARTNER_ROUNDS = 4     # partners of partners: how many times the search is repeated
FOLD_WINDOW = 1e-3     # no swap of a fold's two points is looked for this near it (in t)


def _partners(seg: SegmentSystem, tr: Tracking, hmax: float, deadline) -> Tracking:
    """The partners of folds seen from one side: a tracked point stopped at a fold that no
    other tracked point reaches (a pair of DV points born inside the segment that dies there,
    or born with a point tracked from one end and dying with one tracked from the other).
    Near a fold the two branches are z* +- w sqrt|t - t*|: at PARTNER_DT from the fold point
    z* (float Newton on the fold system), on the tracked point's side, the reflection of the
    tracked point through z* is polished into the partner, which is tracked away from the fold
    to its own end; it is kept only when that end is another fold inside the segment (every DV
    point of t = 0 and t = 1 is tracked already) and it is none of the tracked points.  The
    fold becomes a candidate of the pair, with swap candidates between the partner and every
    other point.  Floats, steering: the events found are certified as the others."""
    tried = set()
    for _ in range(PARTNER_ROUNDS):
        singles = [c for c in pair_folds(tr) if c.kind == "fold" and len(c.labels) == 1
                   and c.labels not in tried]
        if not singles:
            break
        points, cands, steps, secs = list(tr.points), list(tr.candidates), tr.steps, tr.seconds
        for c in singles:
            tried.add(c.labels)
            p = points[c.labels[0]]
            side = -1.0 if abs(p.ts[-1] - c.t) <= abs(p.ts[0] - c.t) else 1.0
            u = fold_point(seg, p.k, c.u0)
            if u is None or not 0 < u[6] < 1:
                continue
            ts = u[6] + side * PARTNER_DT
            if not 0 < ts < 1:
                continue
            za = p.state_at(ts)
            fs = seg.floats(p.k)
            mine = polish(fs, za, ts)
            guess = polish(fs, 2 * u[:6] - (za if mine is None else mine[0]), ts)
            if guess is None or mine is None:
                continue
            zb, za = guess[0], mine[0]
            near = float(np.max(np.abs(za - u[:6])))
            scale = 1 + float(np.max(np.abs(zb[:4])))
            if float(np.max(np.abs(zb - za))) < 0.1 * near or any(
                    q.ts[0] <= ts <= q.ts[-1]
                    and float(np.max(np.abs(q.state_at(ts) - zb))) < 1e-6 * scale
                    for q in points if q is not p):
                continue
            time_left(deadline)
            away = track(seg, [(p.k, zb)], ts, 0.0 if side < 0 else 1.0, hmax=hmax,
                         deadline=deadline)
            q = away.points[0]
            if q.stopped not in ("fold", "collapse"):
                continue        # it reached an end, whose DV points are all tracked: a jump
            q.label = len(points)
            if side < 0:
                q.ts, q.zs, q.dets = q.ts[::-1], q.zs[::-1], q.dets[::-1]
            if any(_same_branch(seg, q, r) for r in points):
                # a point tracked already, from its other end (two one-sided folds of one
                # pair, partnered in one round): a second track of it would swap with the
                # first at every step (their rho1 equal to the noise)
                continue
            points.append(q)
            cands = [x for x in cands if not (x.kind == "fold" and x.labels == c.labels)]
            cands.append(EventGuess("fold", (p.label, q.label), float(u[6]), u, (p.k,)))
            cands += [EventGuess(x.kind, (q.label,), x.t, x.u0, x.minors)
                      for x in away.candidates if x.kind == "fold"]
            for other in points[:-1]:
                cands += _crossings(other, q)
            steps, secs = steps + away.steps, secs + away.seconds
        tr = Tracking(points, cands, steps, secs)
    # the two branches of a fold do not cross near it (their rho1 differ by ~ sqrt|t - t*|):
    # a crossing there is the interpolated states meeting at the fold itself, or noise (a pair
    # born from t = 1 included)
    folds = [(set(x.labels), x.t) for x in pair_folds(tr)
             if x.kind == "fold" and len(x.labels) == 2]
    cands = [x for x in tr.candidates if x.kind != "swap" or not any(
        set(x.labels) == pair and abs(x.t - tf) < FOLD_WINDOW for pair, tf in folds)]
    return Tracking(tr.points, cands, tr.steps, tr.seconds)


def _same_branch(seg: SegmentSystem, a: TrackedPoint, b: TrackedPoint) -> bool:
    """Whether two tracked points follow one DV point: at the middle of the t range both are
    tracked on (when longer than 10 PARTNER_DT), Newton from each lands on the same solution
    (within 1e-6, relative).  Floats, steering."""
    lo, hi = max(a.ts[0], b.ts[0]), min(a.ts[-1], b.ts[-1])
    if hi - lo <= 10 * PARTNER_DT:
        return False
    t = (lo + hi) / 2
    za = polish(seg.floats(a.k), a.state_at(t), t)
    zb = polish(seg.floats(b.k), b.state_at(t), t)
    if za is None or zb is None:
        return False
    scale = 1 + float(np.max(np.abs(za[0][:4])))
    return float(np.max(np.abs(za[0] - zb[0]))) < 1e-6 * scale


def _crossings(f: TrackedPoint, b: TrackedPoint) -> list[EventGuess]:
    """Swap candidates where the rho1 of two points tracked separately cross (on the union of
    their steps, where both are tracked)."""
    lo, hi = max(f.ts[0], b.ts[0]), min(f.ts[-1], b.ts[-1])
    grid = sorted({t for t in (*f.ts, *b.ts) if lo <= t <= hi})
    out = []
    diff = [float(np.hypot(*f.state_at(t)[:2]) - np.hypot(*b.state_at(t)[:2])) for t in grid]
    for (t0, d0), (t1, d1) in zip(zip(grid, diff), zip(grid[1:], diff[1:])):
        if d0 * d1 < 0:
            out.append(EventGuess("swap", (f.label, b.label), t0 + (t1 - t0) * d0 / (d0 - d1),
                                  None, (f.k, b.k)))
    return out


def _certified_events(seg: SegmentSystem, tr: Tracking, certify: bool) -> list[dict]:
    """The tracking's guesses, each with its Krawczyk certificate when one is found."""
    events = []
    for c in sorted(pair_folds(tr), key=lambda c: c.t):
        cert = None
        if c.kind == "swap" and certify:
            cert = _swap_certificate(seg, tr.points[c.labels[0]], tr.points[c.labels[1]], c.t)
        elif c.kind == "fold" and certify:
            cert = _fold_certificate(seg, c)
        if cert is not None:
            t_lo, t_hi = cert.t
            z = [float((lo + hi) / 2) for lo, hi in cert.box]
            rho = (float(np.hypot(z[0], z[1])),) if c.kind == "fold" else \
                (float(np.hypot(z[0], z[1])), float(np.hypot(z[4], z[5])))
        else:
            # a float bracket from the tracking (not proven)
            t_lo = Fraction(max(0.0, c.t - 1e-6)).limit_denominator(10 ** 9)
            t_hi = Fraction(min(1.0, c.t + 1e-6)).limit_denominator(10 ** 9)
            rho = tuple(float(np.hypot(*tr.points[l].state_at(c.t)[:2])) for l in c.labels)
        events.append(dict(kind=c.kind, labels=c.labels, rho1=rho, t_lo=t_lo, t_hi=t_hi,
                           certified=cert is not None, certificate=cert,
                           certified_by=_certified_by(c.kind, cert)))
    # in the order of their enclosures: two guesses interpolated over one step of the
    # tracking can come in the wrong order (two swaps 1.3e-4 apart in t on a seed line)
    events.sort(key=lambda e: (e["t_lo"], e["t_hi"]))
    return events


def _swap_certificate(seg: SegmentSystem, pi: TrackedPoint, pj: TrackedPoint,
                      t: float) -> EventCertificate | None:
    """The certificate of a swap guessed at t, seeded at the tracked states: in the tracked
    points' minors, else in minors chosen afresh at those states (a tracked minor's system can
    be nearly singular at the swap, where its Newton fails: found next to vertex designs)."""
    u0 = swap_guess(seg, pi, pj, t)
    cert = None if u0 is None else certify_swap(seg, pi.k, pj.k, u0)
    if cert is None:
        ci, cj = (choose_minor(seg, p.state_at(t), t) for p in (pi, pj))
        if ci is not None and cj is not None and (ci[0], cj[0]) != (pi.k, pj.k):
            zi, zj = ci[1], cj[1]
            cert = certify_swap(seg, ci[0], cj[0],
                                np.array([*zi[:4], *zj[:4], zi[4], zi[5], t]))
    return cert


def _fold_certificate(seg: SegmentSystem, c: EventGuess) -> EventCertificate | None:
    """The certificate of a fold guessed at ``c.u0``: in its minor, else in the others."""
    k = c.minors[0]
    return certify_fold(seg, k, c.u0) or certify_fold_near(
        seg, c.u0, tuple(m for m in range(4) if m != k))


def _certified_by(kind: str, cert: EventCertificate | None) -> str | None:
    if cert is None:
        return None
    if cert.singular:
        return (f"Krawczyk certificate of the {kind} system; the tangent of the cusp curve "
                "is not proven non-zero there (a singular point of the cusp curve, where a "
                "pair of DV points is born or dies as at a fold, or a degenerate critical "
                "point)")
    return f"Krawczyk certificate of the {kind} system"


def _fold_pair_order(seg: SegmentSystem, pair: list[TrackedPoint], t_fold: float,
                     t: float) -> tuple:
    """The labels of a fold's two tracked points ordered by rho1 at t (on one side of the
    fold at t_fold): at their accepted states there when they share one (tracked with one
    step), else at their states polished by Newton at t, moved away from the fold while the two
    land on one solution; interpolated states (up to 1/32 apart) can swap two points that
    close."""
    common = set(pair[0].ts) & set(pair[1].ts)
    if common:
        near = min(common, key=lambda s: abs(s - t))
        if abs(near - t) <= abs(t - t_fold):
            zs = [p.zs[p.ts.index(near)] for p in pair]
            return tuple(p.label for _, p in sorted(zip(zs, pair), key=lambda q: _rho(q[0])))
    zs = [p.state_at(t) for p in pair]
    for _ in range(6):
        found = [polish(seg.floats(p.k), p.state_at(t), t) for p in pair]
        if all(f is not None for f in found):
            za, zb = (f[0] for f in found)
            if np.max(np.abs(za - zb)) > 1e-6 * (1 + np.max(np.abs(za))):
                zs = [za, zb]
                break
        further = t_fold + 2 * (t - t_fold)
        if not all(p.ts[0] <= further <= p.ts[-1] or p.ts[-1] <= further <= p.ts[0]
                   for p in pair):
            break
        t = further
    return tuple(p.label for _, p in sorted(zip(zs, pair), key=lambda q: _rho(q[0])))


def _rho(z) -> float:
    return float(np.hypot(z[0], z[1]))


def _by_arithmetic(seg: SegmentSystem, tr: Tracking, events: list[dict], a0: Analysis,
                   a1: Analysis, origin: list[int], born: list[int], g1: Geometry, notes: list):
    """Events and segments with ladders by arithmetic from the exact ladder at t = 0 and the
    events (``cuspcore.family.ladders``), or None (and why, in ``notes``) when they do not
    reproduce the exact analysis at t = 1.  ``origin``: the DV point of t = 0 of each forward
    label; ``born``: the DV point of t = 1 of each born label (after the forward ones)."""
    if len(origin) != sum(len(b) for b in a0.dv.boxes) or any(p.solutions > 1
                                                              for p in a0.dv_points):
        notes.append("a DV point of t = 0 has no regular local system (or holds several "
                     "solutions): segments by exact analyses")
        return None
    if any(not e["certified"] for e in events) or any(
            e["kind"] == "fold" and len(e["labels"]) != 2 for e in events):
        notes.append("an event is not certified (or a fold is not a pair of tracked DV points "
                     "merging): segments by exact analyses")
        return None
    for a, b in zip(events, events[1:]):
        if b["t_lo"] <= a["t_hi"] and set(a["labels"]) & set(b["labels"]):
            notes.append("two events of one DV point overlap in t: segments by exact analyses")
            return None
    n0 = len(origin)
    steps = {n: a0.steps[origin[n]] for n in range(n0)}
    steps.update({n0 + i: a1.steps[d] for i, d in enumerate(born)})
    order = sorted(range(n0), key=lambda n: (origin[n], n))
    rho = lambda n, t: float(np.hypot(*tr.points[n].state_at(t)[:2]))  # noqa: E731
    changes = []
    for e in events:
        if e["kind"] == "swap":
            changes.append(Change("swap", tuple(e["labels"])))
            continue
        # a death when both points end at the fold, a birth when both start there
        t_mid = float((e["t_lo"] + e["t_hi"]) / 2)
        pairs = SINGULAR_PAIRS if e["certificate"].singular else FOLD_PAIRS
        ends = {abs(tr.points[n].ts[-1] - t_mid) < 10 * PARTNER_DT for n in e["labels"]}
        starts = {abs(tr.points[n].ts[0] - t_mid) < 10 * PARTNER_DT for n in e["labels"]}
        # the pair's order is read FOLD_WINDOW / 2 away from the fold (no swap of the two is
        # looked for nearer), where the interpolated states are apart
        pair = [tr.points[n] for n in e["labels"]]
        if ends == {True} and starts != {True}:
            t = max(float(e["t_lo"]) - FOLD_WINDOW / 2, *(q.ts[0] for q in pair))
            lo, hi = _fold_pair_order(seg, pair, t_mid, t)
            changes.append(Change("death", (lo, hi), pairs=pairs))
        elif starts == {True} and ends != {True}:
            t = min(float(e["t_hi"]) + FOLD_WINDOW / 2, *(q.ts[-1] for q in pair))
            lo, hi = _fold_pair_order(seg, pair, t_mid, t)
            # the points below the pair where it is born (at the fold's certified rho1)
            t = float(e["t_hi"]) + 1e-9
            alive = [p.label for p in tr.points if p.label not in (lo, hi)
                     and p.ts[0] <= t <= p.ts[-1]]
            below = [n for n in alive if rho(n, t) < e["rho1"][0]]
            changes.append(Change("birth", (lo, hi),
                                  after=max(below, key=lambda n: rho(n, t)) if below else None,
                                  pairs=pairs))
        else:
            notes.append("a fold whose two points neither both end nor both start there: "
                         "segments by exact analyses")
            return None
    try:
        ladders = replay(a0.intervals[0].cusps, order, steps, changes)
    except Inconsistent as exc:
        notes.append(f"the events do not fit the ladder ({exc}): segments by exact analyses")
        return None
    if ladders[-1] != _counts(a1):
        notes.append("the ladder by arithmetic at t = 1 differs from the exact analysis there "
                     "(an event the tracking did not see): segments by exact analyses")
        return None
    ends = _end_matching(tr, a1)
    if ends is None or len(ends) != sum(len(b) for b in a1.dv.boxes):
        notes.append("the tracked DV points do not end one to one at the DV points of t = 1 (a "
                     "birth not followed, or a lost track): segments by exact analyses")
        return None
    cuts = [Fraction(0)] + [x for e in events for x in (e["t_lo"], e["t_hi"])] + [Fraction(1)]
    segments = []
    for n, (lo, hi) in enumerate(zip(cuts[::2], cuts[1::2])):
        sample = Fraction(0) if lo == 0 else Fraction(1) if hi == 1 else _short(lo, hi)
        ladder = ladders[n]
        segments.append(Segment(lo, hi, sample, max(ladder), ladder, len(ladder) - 1,
                                counts_by="arithmetic"))
    evs = []
    for n, e in enumerate(events):
        before, after = segments[n], segments[n + 1]
        evs.append(Event(**e, t_before=before.sample, t_after=after.sample,
                         max_cusps_before=before.max_cusps, max_cusps_after=after.max_cusps,
                         counts_before=before.counts, counts_after=after.counts))
    return evs, segments


def _by_exact_analyses(tr: Tracking, events: list[dict], analysis, outside: str,
                       window: Fraction, certify: bool = True):
    """Events and segments with an exact analysis at each segment's sample (and just outside
    the events that change max_cusps): the way of ``exact_segments``."""
    cuts = [Fraction(0)] + [x for e in events for x in (e["t_lo"], e["t_hi"])] + [Fraction(1)]
    segments = []
    for lo, hi in zip(cuts[::2], cuts[1::2]):
        if lo == 0 or hi == 1:
            s = Fraction(0) if lo == 0 else Fraction(1)
        else:   # overlapping brackets (uncertified events): the common end is analysed
            # (the shortest rational of the overlap: an end of a certificate has ~70 bits)
            s = _short(lo, hi) if lo < hi else _short(hi, lo) if hi < lo else lo
        a = analysis(s)
        segments.append(Segment(lo, hi, s, a.max_cusps, _counts(a), len(a.dv_points),
                                counts_by=f"exact analysis at t={to_str(s)}"))

    def event(e: dict, before: Segment, after: Segment, left: Fraction, right: Fraction):
        tb, ta = before.sample, after.sample
        tight = outside == "all" or (outside == "changes" and before.max_cusps != after.max_cusps)
        if tight:
            lo_gap = min(window, (e["t_lo"] - left) / 2)
            hi_gap = min(window, (right - e["t_hi"]) / 2)
            if lo_gap > 0:
                tb = _short(e["t_lo"] - lo_gap, e["t_lo"])
            if hi_gap > 0:
                ta = _short(e["t_hi"], e["t_hi"] + hi_gap)
        ab, aa = analysis(tb), analysis(ta)
        return Event(**e, t_before=tb, t_after=ta, max_cusps_before=ab.max_cusps,
                     max_cusps_after=aa.max_cusps, counts_before=_counts(ab),
                     counts_after=_counts(aa))

    out_events = [event(e, segments[n], segments[n + 1], cuts[2 * n], cuts[2 * n + 3])
                  for n, e in enumerate(events)]
    # births and deaths not seen by the tracking: DV numbers that differ from the tracked ones
    # (a change of dv_points - tracked points between two samples: a birth or death that the
    # tracking did not follow, or a lost track; located and certified from the exact analyses
    # when their numbers of DV solutions differ by two, ``locate_fold``; else reported
    # uncertified, bracketed by the samples, or by the narrower pair of exact analyses that
    # ``locate_fold`` reached)
    # (a point born along the segment, tracked from t = 1 or a partner, is alive from its
    # first state on only)
    alive = lambda t: sum(1 for p in tr.points if p.ts[0] <= t <= p.ts[-1])  # noqa: E731
    delta = [s.dv_points - alive(float(s.sample)) for s in segments]
    for i in range(1, len(segments)):
        if delta[i] != delta[i - 1]:
            a, b = segments[i - 1], segments[i]
            found = locate_fold(analysis.seg, analysis, a.sample, b.sample) if certify else None
            lo, hi, cert = found or (a.sample, b.sample, None)
            if cert is None:
                before, after = analysis(lo), analysis(hi)
                out_events.append(Event("fold", (), (), lo, hi, False, lo, hi,
                                        before.max_cusps, after.max_cusps, _counts(before),
                                        _counts(after)))
                continue
            x, y = (float((u + v) / 2) for u, v in cert.box[:2])
            e = dict(kind="fold", labels=(), rho1=(float(np.hypot(x, y)),), t_lo=cert.t[0],
                     t_hi=cert.t[1], certified=True, certificate=cert,
                     certified_by=_certified_by("fold", cert) + ", located between the exact "
                     f"analyses at t = {to_str(lo)} and t = {to_str(hi)}, whose numbers of DV "
                     "solutions differ by two (a fold the tracking did not follow)")
            out_events.append(event(e, a, b, lo, hi))
    out_events.sort(key=lambda e: e.t_lo)
    return out_events, segments


# -- views ------------------------------------------------------------------------------------

def family_table(fam: Family) -> str:
    """A text table of the events and segments (exact t as fractions, floats for reading)."""
    lines = [f"Family from {fam.g0}", f"         to {fam.g1}", "",
             f"{len(fam.events)} events ({sum(e.certified for e in fam.events)} certified), "
             f"{len(fam.segments)} segments", "",
             "  #  kind   t*                   width     points     max before -> after  certified"]
    for n, e in enumerate(fam.events, 1):
        lines.append(f"{n:3d}  {e.kind:5s}  {float((e.t_lo + e.t_hi) / 2):.15f}  "
                     f"{float(e.t_hi - e.t_lo):.1e}  {str(e.labels):10s} "
                     f"{e.max_cusps_before!s:>6} -> {e.max_cusps_after!s:<6}      {e.certified}")
    lines += ["", "  segment t                          sample        DV  max  order  ladder"]
    for s in fam.segments:
        lines.append(f"  [{float(s.t_lo):.10f}, {float(s.t_hi):.10f}]  {to_str(s.sample):>12}  "
                     f"{s.dv_points:3d}  {s.max_cusps:3d}  "
                     f"{'proven' if s.order_certified else '-':6s} {' '.join(map(str, s.counts))}")
    ways = sorted({"by arithmetic" if s.counts_by == "arithmetic" else "by exact analyses"
                   for s in fam.segments})
    lines += ["", f"ladders: {' and '.join(ways)}"] + [f"note: {n}" for n in fam.notes]
    lines += ["", "guarantee: " + GUARANTEE]
    return "\n".join(lines)
