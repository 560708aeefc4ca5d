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
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from fractions import Fraction
from math import floor

from .cusp import parse_rho1, slice_boxes
from .crossing import CrossingAnalyzer
from .discriminant import DVPoint, dv_solutions
from .errors import DegenerateGeometry
from .exact import simplest_between, to_str
from .model import Geometry

__all__ = ["Interval", "Analysis", "analyze", "count_cusps", "default_workers"]


def default_workers() -> int:
    return max(1, min(len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
                      else (os.cpu_count() or 1), 8))


def count_cusps(g: Geometry, rho1, *, threads: int = 1, timeout: float | None = None) -> int:
    """The number of real cusps of the robot at rho1 (certified)."""
    return len(slice_boxes(g, parse_rho1(rho1), threads=threads, timeout=timeout))


@dataclass(frozen=True)
class Interval:
    """An open interval ]lo, hi[ of rho1 between DV points (lo None: 0; hi None: +infinity)
    with its constant number of cusps, which is the count at the exact rational ``sample``."""
    lo: DVPoint | None
    hi: DVPoint | None
    sample: Fraction
    cusps: int
    solved: bool = True  # True: counted at ``sample``; False: from a certified DV crossing

    @property
    def lo_float(self) -> float:
        return 0.0 if self.lo is None else self.lo.value

    @property
    def hi_float(self) -> float | None:
        return None if self.hi is None else self.hi.value

    def contains(self, v: Fraction) -> bool:
        """True if v is certainly inside (strictly between the isolating intervals)."""
        return (v > 0 if self.lo is None else v > self.lo.hi) and (self.hi is None or v < self.hi.lo)

    def to_dict(self) -> dict:
        return {"lo": self.lo_float, "hi": self.hi_float, "sample": to_str(self.sample),
                "cusps": self.cusps, "counted": "solved" if self.solved else "crossing"}


@dataclass(frozen=True)
class Analysis:
    """The DV of one robot with respect to rho1 and the cusp count on each interval."""
    geometry: Geometry
    boundaries: tuple[DVPoint, ...]
    intervals: tuple[Interval, ...]

    @property
    def max_cusps(self) -> int:
        return max(iv.cusps for iv in self.intervals)

    def count_at(self, rho1, **solve) -> int:
        """Cusps at rho1: the interval's count when rho1 is certainly inside one, else a direct
        certified solve of that slice (rho1 may then be a DV point itself)."""
        v = parse_rho1(rho1)
        for iv in self.intervals:
            if iv.contains(v):
                return iv.cusps
        return count_cusps(self.geometry, v, **solve)

    def to_dict(self) -> dict:
        """The JSON object of DESIGN.md section 5."""
        return {"geometry": self.geometry.as_strings(),
                "boundaries": [p.value for p in self.boundaries],
                "boundaries_exact": [p.exact() for p in self.boundaries],
                "intervals": [iv.to_dict() for iv in self.intervals],
                "max_cusps": self.max_cusps}


def samples(points: tuple[DVPoint, ...]) -> list[Fraction]:
    """One short rational strictly inside each open interval cut out by the DV points."""
    cuts = [Fraction(0)]
    for p in points:
        cuts.append(p.lo)
        cuts.append(p.hi)
    out = [simplest_between(a, b) for a, b in zip(cuts[::2], cuts[1::2])]
    out.append(Fraction(floor(cuts[-1]) + 1))
    return out


def _plan(changes: list[int | None]) -> list[int]:
    """Intervals to solve: the first and last of each run of intervals joined by decided DV
    points (the first fixes the run's counts, the last cross-checks them)."""
    starts = [0] + [i + 1 for i, ch in enumerate(changes) if ch is None]
    ends = [i for i, ch in enumerate(changes) if ch is None] + [len(changes)]
    return sorted({i for pair in zip(starts, ends) for i in pair})


def analyze(g: Geometry, *, workers: int | None = None, timeout: float | None = None,
            method: str = "auto") -> Analysis:
    """DV points and certified counts for the robot ``g``.

    ``method="auto"`` decides the change across each DV point locally (module ``crossing``)
    and solves the slice system only where needed (at least the first and last intervals, as a
    cross-check; any disagreement falls back to solving every interval); ``method="sample"``
    solves the slice system inside every interval.  ``workers`` msolve processes run at once
    (default: the available cores; use 1 inside a study).  Raises ``DegenerateGeometry`` when an
    assumption of the method fails, in particular an odd count (for generic designs every count
    off the DV is even)."""
    if method not in ("auto", "sample"):
        raise ValueError(f"method: expected 'auto' or 'sample', got {method!r}")
    workers = default_workers() if workers is None else max(1, int(workers))
    dv = dv_solutions(g, threads=workers, timeout=timeout)
    vs = samples(dv.points)
    if method == "auto":
        analyzer = CrossingAnalyzer(g, dv.vanishing)
        changes = [_cluster_change([analyzer.change(box) for box in boxes]) for boxes in dv.boxes]
    else:
        changes = [None] * len(dv.points)
    todo = _plan(changes)
    solved = dict(zip(todo, _solve_counts(g, [vs[i] for i in todo], workers, timeout)))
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
        solved.update(zip(rest, _solve_counts(g, [vs[i] for i in rest], workers, timeout)))
        counts = [solved[i] for i in range(len(vs))]
    bounds = (None, *dv.points, None)
    intervals = tuple(Interval(bounds[i], bounds[i + 1], v, n, i in solved)
                      for i, (v, n) in enumerate(zip(vs, counts)))
    odd = [iv for iv in intervals if iv.cusps % 2]
    if odd:
        raise DegenerateGeometry(f"{odd[0].cusps} cusps at rho1={to_str(odd[0].sample)}: an odd "
                                 "count means the cusps are not simple; this design is degenerate "
                                 "(e.g. platform similar to base) and no table is given")
    return Analysis(g, dv.points, intervals)


def _cluster_change(changes: list[int | None]) -> int | None:
    """Crossing a boundary changes the count by the sum of its solutions' changes."""
    return None if None in changes else sum(changes)


def _solve_counts(g: Geometry, vs: list[Fraction], workers: int, timeout: float | None) -> list[int]:
    if workers == 1 or len(vs) == 1:
        return [count_cusps(g, v, timeout=timeout) for v in vs]
    with ThreadPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(lambda v: count_cusps(g, v, timeout=timeout), vs))
