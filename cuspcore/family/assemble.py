"""Families of designs: how the DV points move with the design, and where the ladder changes.

Three layers (docs/design.md section 9; the polynomials are in ``cuspcore.family.system``):

* ``sensitivities(g)``: d rho1*/dp for every DV point of ``analyze(g)`` and each design
  parameter (or one direction), by the implicit function theorem on the local DV system
  G_k = (E4, J, M_k, D_k, BX, B) at the DV point's certified msolve box (no msolve call beyond
  the analysis).  Floats: the value is the derivative of the smooth function rho1*(p) at the
  float-polished point (measured against finite differences of exact analyses: ~1e-11
  relative), not an enclosure.
* ``track(...)``: predictor-corrector continuation in t of every real DV point along a segment
  of designs, with step control, recording candidate events (swaps: two tracked rho1 cross;
  folds: a tracked point cannot be continued / det G_Z changes sign).  Floats, steering only.
* ``family(g0, g1)``: the ordered events, each certified by a Krawczyk test of its augmented
  square system (``cuspcore.family.events``), with exact analyses at rationals just outside its
  enclosure, and the sub-segments between them, each with the exact ``analyze`` at a short
  rational sample inside it.

What is proven and what is not (also in ``Family.to_dict()['guarantee']``): every count and
every ladder is an exact analysis of an exact design; every event with ``certified=True`` is
proven (a solution of its event system lies in its box, so t* lies in [t_lo, t_hi]); that the
counts hold on the whole of a sub-segment, i.e. that no other event lies between the samples,
rests on the float tracking and on the numbers of DV points of the exact analyses, and is not
a proof (no segment is ``complete``).
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from ..analysis.counting import Analysis, analyze
from ..arith.exact import check_timeout, simplest_between, to_str
from ..errors import DegenerateGeometry, MsolveTimeout, TimeLimit
from ..model import Geometry
from .events import EventCertificate, certify_fold, certify_swap
from .local import box_points, choose_minor
from .system import SegmentSystem
from .tracking import Tracking, pair_folds, swap_guess, time_left, track

__all__ = ["Event", "Segment", "Family", "family", "family_table", "GUARANTEE"]


@dataclass(frozen=True)
class Event:
    """One event of a family: ``kind`` ("swap", "fold" or "degenerate"), the tracked points
    involved (labels, and their rho1 at t*, floats), the exact enclosure [t_lo, t_hi] of t*
    (proven when ``certified``; else a float bracket from the tracking), the exact analyses at
    ``t_before`` < t_lo and ``t_after`` > t_hi (rationals just outside), and the certificate."""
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
                "certified": self.certified,
                "certificate": None if self.certificate is None else self.certificate.to_dict()}


@dataclass(frozen=True)
class Segment:
    """A sub-segment ]t_lo, t_hi[ between events, with the exact analysis at ``sample``
    (its ladder ``counts``, ``max_cusps`` and number of DV points).  ``complete`` is False:
    the absence of events inside is not proven."""
    t_lo: Fraction
    t_hi: Fraction
    sample: Fraction
    max_cusps: int
    counts: tuple
    dv_points: int
    complete: bool = False

    def to_dict(self) -> dict:
        return {"t_lo": to_str(self.t_lo), "t_hi": to_str(self.t_hi),
                "sample": to_str(self.sample), "max_cusps": self.max_cusps,
                "counts": list(self.counts), "dv_points": self.dv_points,
                "complete": self.complete}


GUARANTEE = ("counts and ladders: exact analyses at the rational t shown; events with "
             "certified=true: a Krawczyk proof that the event system has exactly one solution "
             "in the box, so t* lies in [t_lo, t_hi] (swap: two distinct DV points of p(t*) "
             "with equal rho1; fold: a degenerate critical point of rho1 on the cusp curve); "
             "that these are the tracked DV points, and that no other event lies in a "
             "segment, rests on float tracking and on the numbers of DV points of the exact "
             "analyses, and is not proven (complete=false)")


@dataclass
class Family:
    """The result of ``family``: the two ends, the ordered events, the sub-segments, the
    tracking (floats, for display) and the exact analyses made (t -> Analysis)."""
    g0: Geometry
    g1: Geometry
    events: list
    segments: list
    tracking: Tracking
    analyses: dict
    seconds: dict

    def to_dict(self) -> dict:
        """The JSON object of issue 14's contract."""
        return {"from": self.g0.as_strings(), "to": self.g1.as_strings(),
                "sigma": self.g0.sigma,
                "events": [e.to_dict() for e in self.events],
                "segments": [s.to_dict() for s in self.segments],
                "guarantee": GUARANTEE,
                "seconds": dict(self.seconds)}


def _counts(a: Analysis) -> tuple:
    return tuple(iv.cusps for iv in a.intervals)


def _short(lo: Fraction, hi: Fraction) -> Fraction:
    return simplest_between(lo, hi)


def family(g0: Geometry, g1: Geometry, *, workers: int = 1, hmax: float = 1 / 32,
           outside: str = "changes", window: Fraction = Fraction(1, 2 ** 30),
           certify: bool = True, timeout: float | None = None) -> Family:
    """The family p(t) = (1 - t) g0 + t g1, t in [0, 1] (exact, same sigma).

    1. exact analyses (with DV boxes) at t = 0 and t = 1;
    2. float tracking of every DV point of t = 0 (``track``), giving candidate events;
    3. each candidate certified (``certify_swap`` / ``certify_fold``); a candidate that is not
       certified is still reported (``certified=False``, its t bracket from the tracking);
    4. an exact analysis at a short rational inside each sub-segment between events (t = 0
       and t = 1 for the first and last), giving its ladder and max_cusps; an event's counts
       before / after are exact analyses at rationals just outside its enclosure (within
       ``window`` of it, at most halfway to the neighbouring events) when ``outside`` is
       "all", or "changes" (the default) and the max_cusps of the two segments around it
       differ; otherwise those of the two segments' samples (``t_before`` / ``t_after`` say
       which t was analysed).

    Births (DV points that appear between t = 0 and 1) are detected by the number of DV points
    of the exact analyses (t = 1 and the samples): when it differs from the number of tracked
    points, an event of kind "fold" is reported uncertified on the sub-segment where it does.

    Both ends are analysed first: a degenerate end (or a degenerate design at a sample) raises
    ``DegenerateGeometry`` naming its t at once.  ``timeout`` (seconds) bounds the whole family:
    every msolve call gets the time left, the tracking stops at the deadline, and
    ``TimeLimit`` is raised when it passes.
    """
    seconds = {}
    clock = time.perf_counter()
    deadline = None if timeout is None else time.monotonic() + check_timeout(timeout)
    seg = SegmentSystem.between(g0, g1)
    analyses = {}

    def analysis(t: Fraction):
        if t not in analyses:
            g = g0 if t == 0 else g1 if t == 1 else seg.geometry(t)
            left = time_left(deadline)
            try:
                analyses[t] = analyze(g, workers=workers, timeout=left, keep_dv=True)
            except MsolveTimeout:
                if deadline is None:
                    raise
                raise TimeLimit(f"the family exceeded its time limit of {timeout:g} s (in the "
                                f"exact analysis at t = {to_str(t)})") from None
            except DegenerateGeometry as exc:
                where = {0: "the start design (t = 0)", 1: "the end design (t = 1)"}.get(
                    t, f"the design at t = {to_str(t)} of the segment")
                raise DegenerateGeometry(f"{where} is degenerate: {exc}") from None
        return analyses[t]

    analysis(Fraction(0))
    analysis(Fraction(1))
    dv0 = analyses[Fraction(0)].dv
    starts = []
    for n, z0 in box_points(g0, dv0):
        chosen = choose_minor(seg, z0, 0.0, dv0.vanishing or (0, 1))
        if chosen is not None:
            starts.append(chosen)
    seconds["analyses_ends"] = time.perf_counter() - clock
    clock = time.perf_counter()
    tr = track(seg, starts, 0.0, 1.0, hmax=hmax, deadline=deadline)
    seconds["tracking"] = tr.seconds
    clock = time.perf_counter()
    events = []
    for c in sorted(pair_folds(tr), key=lambda c: c.t):
        cert = None
        if c.kind == "swap":
            pi, pj = tr.points[c.labels[0]], tr.points[c.labels[1]]
            u0 = swap_guess(seg, pi, pj, c.t)
            if certify and u0 is not None:
                cert = certify_swap(seg, pi.k, pj.k, u0)
        elif c.kind == "fold" and certify:
            cert = certify_fold(seg, c.minors[0], c.u0)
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
                           certified=cert is not None, certificate=cert))
    seconds["certification"] = time.perf_counter() - clock
    clock = time.perf_counter()
    # exact analyses inside each segment, then just outside the events where they matter
    cuts = [Fraction(0)] + [x for e in events for x in (e["t_lo"], e["t_hi"])] + [Fraction(1)]
    segments = []
    for lo, hi in zip(cuts[::2], cuts[1::2]):
        if lo == 0 or hi == 1:
            s = Fraction(0) if lo == 0 else Fraction(1)
        else:   # overlapping brackets (uncertified events): the common end is analysed
            s = _short(lo, hi) if lo < hi else lo
        a = analysis(s)
        segments.append(Segment(lo, hi, s, a.max_cusps, _counts(a), len(a.dv_points)))
    out_events = []
    for n, e in enumerate(events):
        before, after = segments[n], segments[n + 1]
        tb, ta = before.sample, after.sample
        tight = outside == "all" or (outside == "changes" and before.max_cusps != after.max_cusps)
        if tight:
            left, right = cuts[2 * n], cuts[2 * n + 3]
            lo_gap = min(window, (e["t_lo"] - left) / 2)
            hi_gap = min(window, (right - e["t_hi"]) / 2)
            if lo_gap > 0:
                tb = _short(e["t_lo"] - lo_gap, e["t_lo"])
            if hi_gap > 0:
                ta = _short(e["t_hi"], e["t_hi"] + hi_gap)
        ab, aa = analysis(tb), analysis(ta)
        out_events.append(Event(**e, t_before=tb, t_after=ta,
                                max_cusps_before=ab.max_cusps, max_cusps_after=aa.max_cusps,
                                counts_before=_counts(ab), counts_after=_counts(aa)))
    # births and deaths not seen by the tracking: DV numbers that differ from the tracked ones
    # (a change of dv_points - tracked points between two samples: a birth or death that the
    # tracking did not follow, or a lost track; reported uncertified, bracketed by the samples)
    alive = lambda t: sum(1 for p in tr.points if p.stopped is None or p.ts[-1] >= t)  # noqa: E731
    delta = [s.dv_points - alive(float(s.sample)) for s in segments]
    for i in range(1, len(segments)):
        if delta[i] != delta[i - 1]:
            a, b = segments[i - 1], segments[i]
            out_events.append(Event("fold", (), (), a.sample, b.sample, False, a.sample,
                                    b.sample, a.max_cusps, b.max_cusps, a.counts, b.counts))
    out_events.sort(key=lambda e: e.t_lo)
    seconds["analyses_events"] = time.perf_counter() - clock
    return Family(g0, g1, out_events, segments, tr, analyses, seconds)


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
    lines += ["", "  segment t                          sample        DV  max  ladder"]
    for s in fam.segments:
        lines.append(f"  [{float(s.t_lo):.10f}, {float(s.t_hi):.10f}]  {to_str(s.sample):>12}  "
                     f"{s.dv_points:3d}  {s.max_cusps:3d}  {' '.join(map(str, s.counts))}")
    lines += ["", "guarantee: " + GUARANTEE]
    return "\n".join(lines)
