"""The search objective: certified max_cusps first, then a continuous tie-break in [0, 1).

A design's value is ``max_cusps + tiebreak`` (lexicographic: a tie-break never outweighs one
more pair of cusps), the best over the orientations evaluated; a design without any ok row
(invalid, error, timeout) is worth ``FAILED_VALUE``.  Floats steer the search only: what is
reported is each row's certified count.

Tie-breaks, from the row's intervals (counts on ]lo, hi[ between DV points):

* ``width``: the relative width (hi - lo) / hi of the widest interval at the maximal count,
  on a log scale: a wide max-count interval is robust; a narrow one is about to vanish.
* ``dip``: the narrowest "dip", an interval at max - 2 between two intervals at the maximum,
  on a log scale (narrower is better).  A dip is a pair of cusps dying (the fold of the cusp
  curve at its left end) then born again (at its right end): when the birth moves left of the
  death, the dip becomes an interval with max + 2 cusps, so a narrow dip is a near miss of a
  higher count.  Designs without a dip score 0.
* ``width+dip``: the mean of the two.
"""
from __future__ import annotations

import math

__all__ = ["TIEBREAKS", "FAILED_VALUE", "objective", "tiebreak"]

TIEBREAKS = ("width", "dip", "width+dip")
FAILED_VALUE = -1.0
DECADES = 12.0          # relative widths from 1e-12 to 1 map onto [0, 1)
_TOP = 0.999


def _relative(iv) -> float:
    hi = iv["hi"]
    if hi is None or (isinstance(hi, float) and math.isnan(hi)):
        return 1.0
    return max(hi - iv["lo"], 0.0) / hi if hi > 0 else 0.0


def _log_score(rel: float) -> float:
    """log10(rel) from -DECADES..0 onto 0..1."""
    if rel <= 0:
        return 0.0
    return min(max(1 + math.log10(rel) / DECADES, 0.0), 1.0)


def tiebreak(intervals, kind: str = "width") -> float:
    """The tie-break in [0, 1) of one analysis' intervals (dicts lo, hi, cusps)."""
    if kind not in TIEBREAKS:
        raise ValueError(f"tiebreak: one of {', '.join(TIEBREAKS)}, got {kind!r}")
    counts = [iv["cusps"] for iv in intervals]
    top = max(counts)
    width = _log_score(max(_relative(iv) for iv in intervals if iv["cusps"] == top))
    dips = [_relative(intervals[i]) for i in range(1, len(intervals) - 1)
            if counts[i] == top - 2 and counts[i - 1] == counts[i + 1] == top]
    dip = 1 - _log_score(min(dips)) if dips else 0.0
    score = {"width": width, "dip": dip, "width+dip": (width + dip) / 2}[kind]
    return _TOP * score


def objective(rows, kind: str = "width") -> float:
    """The value of a design from its rows (one per orientation evaluated)."""
    values = [r["max_cusps"] + tiebreak(r["intervals"], kind) for r in rows
              if r.get("status") == "ok"]
    return max(values, default=FAILED_VALUE)
