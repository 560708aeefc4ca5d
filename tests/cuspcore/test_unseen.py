"""Events the tracking misses or cannot certify, proven from exact analyses (docs/design.md
section 9): a fold located between two exact analyses, and a swap certified in minors chosen
afresh.  The line is d1 = 18 of the paper's plane (d2 from 14.5 to 18.5), where the tracking
loses points next to a vertex design; the references are exact analyses the tests make at
their own rationals."""
from fractions import Fraction

import numpy as np
import pytest

from cuspcore import Geometry, analyze
from cuspcore.arith.exact import simplest_between
from cuspcore.family.assemble import _swap_certificate
from cuspcore.family.local import box_points
from cuspcore.family.system import SegmentSystem
from cuspcore.family.tracking import TrackedPoint, swap_guess
from cuspcore.family.unseen import _unmatched, locate_fold

LINE = SegmentSystem.between(Geometry("15.91", "0", "10", "18", "14.5", "20.84", 1),
                             Geometry("15.91", "0", "10", "18", "18.5", "20.84", 1))
EPS = Fraction(1, 2 ** 30)


def _analysis():
    done = {}

    def analysis(t):
        if t not in done:
            done[t] = analyze(LINE.geometry(t), keep_dv=True)
        return done[t]
    return analysis


def _outside(lo: Fraction, hi: Fraction):
    """Exact analyses at rationals just below lo and just above hi (the tests' own)."""
    return (analyze(LINE.geometry(simplest_between(lo - EPS, lo))),
            analyze(LINE.geometry(simplest_between(hi, hi + EPS))))


def test_the_unmatched_points_are_the_two_the_other_side_lacks():
    rng = np.random.default_rng(7)
    rest = [rng.normal(size=6) * 10 for _ in range(9)]
    extra = [rest[3] + 0.01, rest[5] - 0.02]     # a new pair next to two old points
    full = [z + 1e-7 for z in rest] + extra
    order = rng.permutation(len(full))
    shuffled = [full[i] for i in order]
    left = _unmatched(rest, shuffled)
    assert sorted(order[j] for j in left) == [9, 10]
    assert _unmatched([], extra) == [0, 1]


def test_a_birth_between_two_samples_is_located_and_certified():
    """The tracking of the whole line does not follow this birth (22 -> 24 DV points between
    its samples t = 1/2 and 23/36); from those two analyses alone a fold is certified inside,
    and the analyses just outside its enclosure have 22 and 24 DV points."""
    analysis = _analysis()
    found = locate_fold(LINE, analysis, Fraction(1, 2), Fraction(23, 36))
    assert found is not None
    lo, hi, cert = found
    t_lo, t_hi = cert.t
    assert Fraction(1, 2) <= lo < t_lo <= t_hi < hi <= Fraction(23, 36)
    assert cert.kind == "fold" and not cert.singular and t_hi - t_lo < Fraction(1, 10 ** 20)
    before, after = _outside(t_lo, t_hi)
    assert (len(before.dv_points), len(after.dv_points)) == (22, 24)


def test_no_fold_is_claimed_where_the_numbers_of_solutions_do_not_differ_by_two():
    """A stand-in analysis with 22 DV solutions at both ends: nothing is claimed and nothing
    else is analysed."""
    from types import SimpleNamespace
    same = SimpleNamespace(dv=SimpleNamespace(boxes=[[None]] * 22))
    asked = []

    def analysis(t):
        asked.append(t)
        return same
    assert locate_fold(LINE, analysis, Fraction(0), Fraction(1, 50)) is None
    assert set(asked) <= {Fraction(0), Fraction(1, 50)}


def test_a_swap_whose_tracked_minor_fails_is_certified_in_chosen_minors():
    """Two DV points 1e-6 apart in rho1 next to the vertex design's rho1 (10.84): in the
    tracked minor of one (k = 1) Newton fails there, so no swap was certified before; in the
    minors chosen at the points (2 and 0) it is, and it is the change 8 -> 10 of max_cusps
    (exact analyses just outside its enclosure)."""
    t = Fraction(16234, 70243)
    a = analyze(LINE.geometry(t), keep_dv=True)
    near = sorted((z for _, z in box_points(LINE.geometry(t), a.dv)
                   if abs(np.hypot(z[0], z[1]) - 10.84097) < 1e-4),
                  key=lambda z: np.hypot(z[0], z[1]))
    assert len(near) == 4
    pi = TrackedPoint(0, 1, [float(t)], [near[1]])
    pj = TrackedPoint(1, 0, [float(t)], [near[2]])
    assert swap_guess(LINE, pi, pj, float(t)) is None
    cert = _swap_certificate(LINE, pi, pj, float(t))
    assert cert is not None and cert.minors == (2, 0)
    before, after = _outside(*cert.t)
    assert (before.max_cusps, after.max_cusps) == (8, 10)


@pytest.mark.slow
def test_every_change_of_max_cusps_on_the_line_is_certified():
    """The whole line (about 100 s): its events that change max_cusps are all certified, each
    changing it between exact analyses just outside its enclosure (before the retries, 15 of
    its 43 events were certified and 3 that change max_cusps were not), and the births and
    deaths the tracking missed are located: two DV solutions more on one side."""
    from cuspcore.family import family
    fam = family(LINE.geometry(Fraction(0)), LINE.geometry(Fraction(1)))
    changes = [e for e in fam.events if e.max_cusps_before != e.max_cusps_after]
    assert changes and all(e.certified for e in changes)
    for e in changes:
        before, after = _outside(e.t_lo, e.t_hi)
        assert (before.max_cusps, after.max_cusps) == (e.max_cusps_before, e.max_cusps_after)
    located = [e for e in fam.events if e.certified and not e.labels]
    assert len(located) >= 2
    for e in located:
        before, after = _outside(e.t_lo, e.t_hi)
        assert abs(len(before.dv_points) - len(after.dv_points)) == 2
