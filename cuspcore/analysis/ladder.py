"""The count ladder of one robot as other code reads it: the open intervals ]lo, hi[ of rho1
between consecutive DV points, each with its constant number of cusps.

Intervals come as ``Analysis.intervals`` or as the dicts {lo, hi, cusps} of the JSON output and
of stored rows, where the last interval's ``hi`` is None (JSON, pandas) or NaN (some readers):
both mean +infinity, here and only here.  One meaning per word (docs/design.md section 14):

* the *width* of an interval is relative, (hi - lo) / hi, in [0, 1] (1 for the unbounded interval): counts do
  not change when every length is scaled, and neither does a width;
* a *max-count interval* is one whose count is the ladder's maximum; the *widest* is the one of
  largest width (the lowest on ties), and a design's width is the width of its widest
  max-count interval.

Floats: these serve ranking and display; every count is the certified one of the analysis.
"""
from __future__ import annotations

import math

__all__ = ["upper", "ends", "max_count", "max_intervals", "width", "widest",
           "design_width"]


def upper(hi) -> float:
    """An interval's upper end as a float: None and NaN are +infinity."""
    if hi is None or (isinstance(hi, float) and math.isnan(hi)):
        return math.inf
    return float(hi)


def ends(iv) -> tuple[float, float, int]:
    """(lo, hi, cusps) of an ``Interval`` or a {lo, hi, cusps} dict; hi is +infinity for the
    last interval."""
    if isinstance(iv, dict):
        return float(iv["lo"]), upper(iv["hi"]), int(iv["cusps"])
    return iv.lo_float, upper(iv.hi_float), iv.cusps


def max_count(ivs) -> int:
    """The largest count of the ladder."""
    return max(ends(iv)[2] for iv in ivs)


def max_intervals(ivs) -> list:
    """The max-count intervals, in increasing rho1."""
    top = max_count(ivs)
    return [iv for iv in ivs if ends(iv)[2] == top]


def width(iv) -> float:
    """The relative width (hi - lo) / hi in [0, 1]; 1 for the unbounded interval."""
    lo, hi, _ = ends(iv)
    if math.isinf(hi):
        return 1.0
    return max(hi - lo, 0.0) / hi if hi > 0 else 0.0


def widest(ivs):
    """The max-count interval of largest width (the lowest on ties)."""
    cands = max_intervals(ivs)
    return max(cands, key=width)     # max keeps the first of equal keys


def design_width(ivs) -> float:
    """The width of the widest max-count interval; NaN without intervals (a failed row)."""
    if ivs is None or len(ivs) == 0:
        return math.nan
    return width(widest(ivs))
