"""The number of cusps on every open interval of rho1 between consecutive DV points.

Between consecutive DV points the count is constant.  It is known either by certified real
solving of the slice system at the shortest rational strictly inside the interval (short
samples keep msolve fast), or from the neighbouring interval's count and the certified change
across the DV point between them (module ``crossing``).  Slices are solved concurrently, one
single-threaded msolve process each.
"""
from __future__ import annotations

import os
import warnings
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from fractions import Fraction
from math import floor

from ..arith.exact import check_timeout, simplest_between, to_str
from ..errors import CertificationError, DegenerateGeometry, MsolveError
from ..model import Geometry
from .crossing import CrossingAnalyzer
from .cusp import own_boxes, parse_rho1, slice_boxes, slice_solutions
from .discriminant import DVPoint, DVSolutions, SharedDV

__all__ = ["Interval", "Analysis", "analyze", "analyze_both", "analyze_orientations",
           "count_cusps", "default_workers"]


def default_workers() -> int:
    """The msolve threads (and slices solved at once) used when none is given: the idle cores,
    i.e. the cores available to this process (``os.sched_getaffinity``) minus the current
    1-minute load average (``os.getloadavg()``), rounded, at least 1 and at most 8.  Threads
    beyond the idle cores only slow msolve down: on 2 cores at load 3.6, ``cuspcore analyze
    --robot paper`` took 5.9 s with 2 threads and 3.3 s with 1 (about 1.1 s when idle)."""
    cores = (len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
             else (os.cpu_count() or 1))
    try:
        load = os.getloadavg()[0]
    except (AttributeError, OSError):      # no load average on this platform
        load = 0.0
    return max(1, min(round(cores - load), 8))


def count_cusps(g: Geometry, rho1, *, workers: int = 1, timeout: float | None = None) -> int:
    """The number of real cusps of the robot at rho1 (certified)."""
    return len(slice_boxes(g, parse_rho1(rho1), workers=workers, timeout=check_timeout(timeout)))


def certainly_inside(lo: DVPoint | None, hi: DVPoint | None, v: Fraction) -> bool:
    """v strictly between the isolating intervals of ``lo`` and ``hi`` (None: 0 below,
    +infinity above)."""
    return (v > 0 if lo is None else v > lo.hi) and (hi is None or v < hi.lo)


@dataclass(frozen=True)
class Interval:
    """An open interval ]lo, hi[ of rho1 between DV points (lo None: 0; hi None: +infinity)
    with its constant number of cusps, which is the count at the exact rational ``sample``."""
    lo: DVPoint | None
    hi: DVPoint | None
    sample: Fraction
    cusps: int
    counted: str = "solved"   # how ``cusps`` is known: one of COUNTED

    COUNTED = {"solved": "a certified slice solve at ``sample``",
               "crossing": "the neighbouring count and the certified change across the DV point",
               "empty": "no real point of the cusp curve over rho1 = 0 (first interval only)"}

    @property
    def solved(self) -> bool:
        """True when the count comes from a slice solve at ``sample``."""
        return self.counted == "solved"

    @property
    def lo_float(self) -> float:
        return 0.0 if self.lo is None else self.lo.value

    @property
    def hi_float(self) -> float | None:
        return None if self.hi is None else self.hi.value

    def contains(self, v: Fraction) -> bool:
        """True if v is certainly inside (strictly between the isolating intervals)."""
        return certainly_inside(self.lo, self.hi, v)

    def exact_ends(self) -> tuple[str, str]:
        """The certified interior ]lo.hi, hi.lo[ as exact text ("0" and "inf" at the open
        ends): every rho1 strictly between them is inside the interval."""
        return ("0" if self.lo is None else to_str(self.lo.hi),
                "inf" if self.hi is None else to_str(self.hi.lo))

    def to_dict(self) -> dict:
        return {"lo": self.lo_float, "hi": self.hi_float, "sample": to_str(self.sample),
                "cusps": self.cusps, "counted": self.counted}


@dataclass(frozen=True)
class Analysis:
    """The DV of one robot with respect to rho1 (``dv_points``, increasing) and the cusp count
    on each interval between them (``intervals``, one more than the DV points).  ``dv``: the
    msolve boxes the DV points come from (``analyze(..., keep_dv=True)``; None otherwise)."""
    geometry: Geometry
    dv_points: tuple[DVPoint, ...]
    intervals: tuple[Interval, ...]
    dv: DVSolutions | None = field(default=None, compare=False, repr=False)

    @property
    def boundaries(self) -> tuple[DVPoint, ...]:
        """The DV points: the name they have in the JSON output and in datasets."""
        return self.dv_points

    @property
    def max_cusps(self) -> int:
        return max(iv.cusps for iv in self.intervals)

    @property
    def steps(self) -> list[int]:
        """The change of the count across each DV point (+2: a birth, a minimum of rho1 on the
        cusp curve; -2: a death, a maximum; 0), from the certified ladder."""
        c = [iv.cusps for iv in self.intervals]
        return [c[i + 1] - c[i] for i in range(len(c) - 1)]

    def count_at(self, rho1, **solve) -> int:
        """Cusps at rho1: the interval's count when rho1 is certainly inside one, else a direct
        certified solve of that slice (rho1 may then be a DV point itself)."""
        v = parse_rho1(rho1)
        for iv in self.intervals:
            if iv.contains(v):
                return iv.cusps
        return count_cusps(self.geometry, v, **solve)

    def to_dict(self) -> dict:
        """The JSON object of docs/design.md section 5."""
        return {"geometry": self.geometry.as_strings(),
                "boundaries": [p.value for p in self.dv_points],
                "boundaries_exact": [p.exact() for p in self.dv_points],
                "intervals": [iv.to_dict() for iv in self.intervals],
                "max_cusps": self.max_cusps}


def _between(lo: Fraction, hi: Fraction) -> Fraction:
    """``simplest_between``, or ``CertificationError`` when the interval is empty (a DV point
    that could not be separated from its neighbour or from rho1 = 0)."""
    if not lo < hi:
        raise CertificationError(f"no rational strictly between {to_str(lo)} and {to_str(hi)}: a "
                                 "DV point could not be separated from its neighbour or from "
                                 "rho1 = 0")
    return simplest_between(lo, hi)


def samples(points: tuple[DVPoint, ...]) -> list[Fraction]:
    """One short rational strictly inside each open interval cut out by the DV points."""
    cuts = [Fraction(0)]
    for p in points:
        cuts.append(p.lo)
        cuts.append(p.hi)
    out = [_between(a, b) for a, b in zip(cuts[::2], cuts[1::2])]
    out.append(Fraction(floor(cuts[-1]) + 1))
    return out


def _plan(changes: list[int | None]) -> list[int]:
    """Intervals to solve: the first and last of each run of intervals joined by decided DV
    points (the first fixes the run's counts, the last cross-checks them)."""
    starts = [0] + [i + 1 for i, ch in enumerate(changes) if ch is None]
    ends = [i for i, ch in enumerate(changes) if ch is None] + [len(changes)]
    return sorted({i for pair in zip(starts, ends) for i in pair})


_FAILURES = (ArithmeticError, MsolveError)  # what one orientation may yield instead of a result


def analyze(g: Geometry, *, workers: int | None = None, timeout: float | None = None,
            method: str = "auto", keep_dv: bool = False) -> Analysis:
    """DV points and certified counts for the robot ``g``.

    ``method="auto"`` decides the change across each DV point locally (module ``crossing``)
    and solves the slice system only where needed (at least the first and last intervals, as a
    cross-check; any disagreement falls back to solving every interval); ``method="sample"``
    solves the slice system inside every interval.  ``workers`` msolve processes run at once
    (default: ``default_workers()``, the idle cores; use 1 inside a study).  Raises ``DegenerateGeometry`` when an
    assumption of the method fails, in particular an odd count (for generic designs every count
    off the DV is even).  ``keep_dv``: the result keeps the DV solutions' boxes (``Analysis.dv``,
    for the families that follow them)."""
    ((_, result),) = analyze_orientations(g, (g.sigma,), workers=workers, timeout=timeout,
                                          method=method, keep_dv=keep_dv)
    if isinstance(result, BaseException):
        raise result
    return result


def analyze_orientations(g: Geometry, sigmas=(1, -1), *, workers: int | None = 1,
                         timeout: float | None = None, method: str = "auto",
                         keep_dv: bool = False
                         ) -> Iterator[tuple[Geometry, Analysis | Exception]]:
    """``(replace(g, sigma=s), analysis)`` for each s of ``sigmas``, in that order, each yielded
    as soon as it is certified.  ``analysis`` is what ``analyze`` returns for that robot, or the
    exception it raises (an ArithmeticError: DegenerateGeometry, CertificationError; or an
    MsolveError: MsolveTimeout, ...; other exceptions are bugs and propagate): a failure belongs
    to its orientation only, except that a failed msolve call shared by several orientations
    (the DV call, a shared slice) is yielded for each of them.

    What is shared when b3y is irrational (one system, b^2 = beta, holds both orientations):
    the DV msolve call (at 128 bits; at 512 bits only if some orientation needs it, and only
    that orientation uses it: the precision is decided per orientation as in ``analyze``, so
    each orientation gets exactly ``analyze``'s DV points), the crossing majorants, and the
    slice solves: the first and last intervals are sampled at one rational below every
    orientation's first DV point and one above every last one, and any solved slice is reused
    for every interval that certainly contains its sample.  Counts are certified exactly as in
    ``analyze``; an interval's ``sample`` may then differ from ``analyze``'s (it is still a short
    rational strictly inside it).  With a rational b3y each orientation is its own system and
    is analysed alone.  ``workers``, ``timeout``, ``method`` and ``keep_dv`` are as for
    ``analyze``."""
    if method not in ("auto", "sample"):
        raise ValueError(f"method: expected 'auto' or 'sample', got {method!r}")
    timeout = check_timeout(timeout)
    sigmas = tuple(sigmas)
    if not sigmas or len(set(sigmas)) != len(sigmas) or \
            any(isinstance(s, bool) or s not in (1, -1) for s in sigmas):
        raise ValueError(f"sigmas: expected distinct values among 1 and -1, got {sigmas!r}")
    workers = default_workers() if workers is None else max(1, int(workers))
    systems = [sigmas] if g.b3y_rational is None else [(s,) for s in sigmas]
    return (item for held in systems
            for item in _Orientations(g if held[0] == g.sigma else replace(g, sigma=held[0]),
                                      held, workers, timeout, method, keep_dv).results())


def analyze_both(g: Geometry, *, workers: int | None = 1, timeout: float | None = None,
                 method: str = "auto") -> tuple[Analysis, Analysis]:
    """``(analyze(g), analyze(g.platform_mirror()))`` computed together (see
    ``analyze_orientations`` for what is shared); raises the first failure."""
    out = [result for _, result in analyze_orientations(g, (g.sigma, -g.sigma), workers=workers,
                                                        timeout=timeout, method=method)]
    for result in out:
        if isinstance(result, BaseException):
            raise result
    return out[0], out[1]


def _inside(bounds, i: int, v: Fraction) -> bool:
    """v certainly inside the i-th interval between ``bounds`` (None: 0 or +infinity)."""
    return certainly_inside(bounds[i], bounds[i + 1], v)


class _Orientations:
    """The orientations of one design that one system holds (both when b3y is irrational),
    with what they share: the DV calls, the crossing majorants and the solved slices."""

    def __init__(self, g: Geometry, sigmas: tuple, workers: int, timeout: float | None,
                 method: str, keep_dv: bool = False):
        self.g, self.sigmas, self.workers, self.timeout, self.method = g, sigmas, workers, timeout, method
        self.keep_dv = keep_dv
        self.dv = SharedDV(g, workers=workers, timeout=timeout)
        self.slices: dict = {}     # sample -> all real solutions of its slice, or the exception
        self.analyzers: dict = {}  # vanishing minors -> CrossingAnalyzer
        self.ends = None           # the shared first and last samples

    def results(self):
        for s in self.sigmas:
            g = self.g if s == self.g.sigma else replace(self.g, sigma=s)
            try:
                result = self.analyze(g)
            except _FAILURES as exc:
                result = exc
            yield g, result

    def analyze(self, g: Geometry) -> Analysis:
        dv = self.dv.solutions(g.sigma)
        bounds = (None, *dv.points, None)
        vs = samples(dv.points)
        first, last = self._ends()
        if first is not None and _inside(bounds, 0, first):
            vs[0] = first
        if last is not None and _inside(bounds, len(vs) - 1, last):
            vs[-1] = last
        if self.method == "auto":
            analyzer = self.analyzers.setdefault(dv.vanishing, CrossingAnalyzer(self.g, dv.vanishing))
            changes = [_cluster_change([analyzer.change(box) for box in boxes]) for boxes in dv.boxes]
        else:
            changes = [None] * len(dv.points)
        # The first interval holds no cusp when the cusp curve has no real point over rho1 = 0:
        # then its minimum of rho1 > 0 is a DV point, and the first one is at most that.  Solved
        # anyway when it is the only interval (no later count would cross-check the crossings).
        empty = self.method == "auto" and dv.origin == 0 and len(vs) > 1
        todo = [i for i in _plan(changes) if not (empty and i == 0)]
        solved = dict(zip(todo, self._counts(g, vs, todo, bounds)))
        if empty:
            solved[0] = 0
        counts, ok = [], True
        for i in range(len(vs)):
            if i in solved and (i == 0 or changes[i - 1] is None):
                counts.append(solved[i])
            else:
                counts.append(counts[-1] + changes[i - 1])
                ok = ok and counts[-1] >= 0 and (i not in solved or solved[i] == counts[-1])
        if not ok:  # a local decision disagrees with a solved count: trust only solved counts
            warnings.warn(f"{g}: the certified crossings disagree with a solved count; every "
                          "interval is solved instead (please report this geometry)", RuntimeWarning)
            rest = [i for i in range(len(vs)) if i not in solved]
            solved.update(zip(rest, self._counts(g, vs, rest, bounds)))
            counts = [solved[i] for i in range(len(vs))]
        how = ["empty" if empty and i == 0 else "solved" if i in solved else "crossing"
               for i in range(len(vs))]
        intervals = tuple(Interval(bounds[i], bounds[i + 1], v, n, h)
                          for i, (v, n, h) in enumerate(zip(vs, counts, how)))
        odd = [iv for iv in intervals if iv.cusps % 2]
        if odd:
            raise DegenerateGeometry(f"{odd[0].cusps} cusps at rho1={to_str(odd[0].sample)}: an odd "
                                     "count means the cusps are not simple; this design is degenerate "
                                     "(e.g. platform similar to base) and no table is given")
        return Analysis(g, dv.points, intervals, dv if self.keep_dv else None)

    def _ends(self):
        """One rational below every orientation's first DV point and one above every last one,
        from the DV calls made so far (they hold the true values, whatever the precision)."""
        if self.ends is None:
            spans = [sp for sp in (self.dv.span(s) for s in self.sigmas) if sp is not None]
            self.ends = (None, None) if not spans else \
                (_between(Fraction(0), min(lo for lo, _ in spans)),
                 Fraction(floor(max(hi for _, hi in spans)) + 1))
        return self.ends

    def _counts(self, g: Geometry, vs: list, todo: list, bounds) -> list[int]:
        """Counts at the samples of the intervals ``todo``; a slice already solved for this
        system replaces an interval's sample when it is certainly inside (``vs`` is updated)."""
        known = [v for v, r in self.slices.items() if not isinstance(r, BaseException)]
        for i in todo:
            if vs[i] not in self.slices:
                vs[i] = next((v for v in known if _inside(bounds, i, v)), vs[i])
        missing = list(dict.fromkeys(vs[i] for i in todo if vs[i] not in self.slices))
        self.slices.update(zip(missing, self._solve(missing)))
        out = []
        for i in todo:
            result = self.slices[vs[i]]
            if isinstance(result, BaseException):
                raise result
            out.append(len(own_boxes(g, result)))
        return out

    def _solve(self, vs: list) -> list:
        def one(v):
            try:
                return slice_solutions(self.g, v, timeout=self.timeout)
            except _FAILURES as exc:
                return exc
        if self.workers == 1 or len(vs) <= 1:
            return [one(v) for v in vs]
        with ThreadPoolExecutor(max_workers=self.workers) as pool:
            return list(pool.map(one, vs))


def _cluster_change(changes: list[int | None]) -> int | None:
    """Crossing a boundary changes the count by the sum of its solutions' changes."""
    return None if None in changes else sum(changes)
