"""Folds the tracking did not follow, located from exact analyses and certified.

Between two exact analyses whose numbers of real DV solutions differ by 2, a pair of DV points
was born or died (or more happened: then nothing here is claimed).  The fuller side's two
solutions that the other side's do not match (nearest first) lie near the fold; their
midpoint seeds Newton on the fold system, and its Krawczyk certificate (``certify_fold``)
proves a fold at a t* inside the bracket.  While no certificate is found the bracket is cut by
exact analyses, within a budget (an uncertified bracket so narrowed is still exact: the two
analyses at its ends differ).  Floats only steer: what is returned is proven as
``certify_fold`` says, and that t* lies between the two analyses is checked exactly.
"""
from __future__ import annotations

from fractions import Fraction

import numpy as np

from ..arith.exact import simplest_between
from .events import EventCertificate, certify_fold_near
from .local import box_points
from .system import SegmentSystem

__all__ = ["locate_fold"]


def locate_fold(seg: SegmentSystem, analysis, lo: Fraction, hi: Fraction, budget: int = 8
                ) -> tuple[Fraction, Fraction, EventCertificate | None] | None:
    """(lo', hi', certificate) with lo <= lo' < hi' <= hi, where the exact analyses
    ``analysis(lo')`` and ``analysis(hi')`` differ by two real DV solutions, and the
    certificate of a fold of the segment with lo' < t_lo <= t_hi < hi' (None when none was
    found within ``budget`` further exact analyses, each cutting the bracket to the side whose
    numbers still differ by two); None when the numbers at ``lo`` and ``hi`` do not differ by
    two."""
    n_lo, n_hi = _solutions(analysis, lo), _solutions(analysis, hi)
    if abs(n_hi - n_lo) != 2:
        return None
    for step in range(budget + 1):
        fuller, other = (hi, lo) if n_hi > n_lo else (lo, hi)
        cert = _certified(seg, analysis, fuller, other, lo, hi)
        if cert is not None or step == budget:
            return lo, hi, cert
        mid = simplest_between(lo + (hi - lo) / 3, hi - (hi - lo) / 3)
        n_mid = _solutions(analysis, mid)
        if abs(n_hi - n_mid) == 2:
            lo, n_lo = mid, n_mid
        elif abs(n_mid - n_lo) == 2:
            hi, n_hi = mid, n_mid
        else:       # more than one event inside: the bracket as it is
            return lo, hi, None


def _solutions(analysis, t: Fraction) -> int:
    return sum(len(boxes) for boxes in analysis(t).dv.boxes)


def _certified(seg: SegmentSystem, analysis, fuller: Fraction, other: Fraction,
               lo: Fraction, hi: Fraction) -> EventCertificate | None:
    """The certificate of a fold with t* in ]lo, hi[, seeded at the midpoint of the two DV
    solutions of ``fuller`` that ``other``'s do not match; None when there are not two or no
    minor's fold system certifies there."""
    full = [z for _, z in box_points(seg.geometry(fuller), analysis(fuller).dv)]
    rest = [z for _, z in box_points(seg.geometry(other), analysis(other).dv)]
    left = _unmatched(rest, full)
    if len(left) != 2:
        return None
    u0 = np.append((full[left[0]] + full[left[1]]) / 2, float(fuller))
    return certify_fold_near(seg, u0, accept=lambda cert: lo < cert.t[0] and cert.t[1] < hi)


def _unmatched(rest: list, full: list) -> list[int]:
    """The indices of ``full`` left when each point of ``rest`` takes its nearest free one,
    the nearest pairs first (max-norm)."""
    if not rest:
        return list(range(len(full)))
    dist = np.array([[np.max(np.abs(a - b)) for b in full] for a in rest])
    taken_rest, taken_full = set(), set()
    for i, j in sorted(np.ndindex(dist.shape), key=lambda ij: dist[ij]):
        if i not in taken_rest and j not in taken_full:
            taken_rest.add(i)
            taken_full.add(j)
    return [j for j in range(len(full)) if j not in taken_full]
