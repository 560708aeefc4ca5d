"""The search objective: certified max_cusps first, then a continuous tie-break in [0, 1).

A design's value is ``max_cusps + tiebreak`` (lexicographic: a tie-break never outweighs one
more pair of cusps), the best over the orientations evaluated; a design without any ok row
(invalid, error, timeout) is worth ``FAILED_VALUE``.  Floats steer the search only: what is
reported is each row's certified count.

Tie-breaks, from the row's intervals (counts on ]lo, hi[ between DV points):

* ``width``: the design's width (``cuspcore.ladder``: the relative width (hi - lo) / hi of its
  widest max-count interval), on a log scale: a wide max-count interval is robust; a narrow
  one is about to vanish.
* ``gap``: how far the maximum is from max + 2.  A DV point is a birth (the count rises by
  2, a minimum of rho1 on the cusp curve) or a death (it falls by 2, a maximum).  If the last
  death below a max-count interval ]lo, hi[ moved right past lo, or the first birth above it
  moved left past hi, max + 2 cusps would appear there; the smallest such distance, relative
  to rho1 and on a log scale, is the near miss (smaller is better).  A "dip" (max, max - 2,
  max) is the case where that death and birth are adjacent.  Designs with neither score 0.
* ``width+gap``: the mean of the two.
"""
from __future__ import annotations

import math

from cuspcore import ladder

__all__ = ["TIEBREAKS", "FAILED_VALUE", "objective", "tiebreak", "near_miss"]

TIEBREAKS = ("width", "gap", "width+gap")
FAILED_VALUE = -1.0
DECADES = 12.0          # relative widths from 1e-12 to 1 map onto [0, 1)
_TOP = 0.999


def _log_score(rel: float) -> float:
    """log10(rel) from -DECADES..0 onto 0..1."""
    if rel <= 0:
        return 0.0
    return min(max(1 + math.log10(rel) / DECADES, 0.0), 1.0)


def near_miss(intervals) -> float | None:
    """The smallest relative distance from a max-count interval to a death below it or a
    birth above it (see the module docstring), or None when there is none."""
    counts = [iv["cusps"] for iv in intervals]
    top = max(counts)
    # DV point i sits between intervals i and i+1
    points = [(ladder.upper(intervals[i]["hi"]), counts[i + 1] - counts[i])
              for i in range(len(intervals) - 1)]
    best = None
    for iv in intervals:
        if iv["cusps"] != top:
            continue
        lo, hi = iv["lo"], ladder.upper(iv["hi"])
        deaths = [x for x, d in points if d < 0 and x < lo]
        births = [x for x, d in points if d > 0 and x > hi]
        gaps = ([(lo - max(deaths)) / lo] if deaths else []) + \
            ([(min(births) - hi) / min(births)] if births else [])
        if gaps and (best is None or min(gaps) < best):
            best = min(gaps)
    return best


def tiebreak(intervals, kind: str = "width+gap") -> float:
    """The tie-break in [0, 1) of one analysis' intervals (dicts lo, hi, cusps)."""
    if kind not in TIEBREAKS:
        raise ValueError(f"tiebreak: one of {', '.join(TIEBREAKS)}, got {kind!r}")
    width = _log_score(ladder.design_width(intervals))
    miss = near_miss(intervals)
    gap = 0.0 if miss is None else 1 - _log_score(miss)
    score = {"width": width, "gap": gap, "width+gap": (width + gap) / 2}[kind]
    return _TOP * score


def objective(rows, kind: str = "width+gap") -> float:
    """The value of a design from its rows (one per orientation evaluated)."""
    values = [r["max_cusps"] + tiebreak(r["intervals"], kind) for r in rows
              if r.get("status") == "ok"]
    return max(values, default=FAILED_VALUE)
