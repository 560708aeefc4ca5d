"""Families of designs (issue 14): the parametric DV system, sensitivities, certified events.

References are independent of the code under test: the polynomials of ``PoseEquations`` and
``dv_polynomials`` (exact, flint), finite differences of exact ``analyze`` runs, and the
bisection bracket of the reference family found with exact ``analyze`` (docs/design.md
section 9)."""
from dataclasses import replace
from fractions import Fraction

import flint
import pytest

from cuspcore import PAPER_ROBOT, Geometry, analyze
from cuspcore.discriminant import dv_polynomials
from cuspcore.events import (SegmentSystem, _krawczyk, _refine, _SwapSystem, certify_swap)
from cuspcore.family import analysis_with_dv, family, sensitivities

TWELVE = Geometry("24.5", "17.4", "21.7", "10.4", "4", "8", 1)
FOURTEEN = Geometry("24.47", "17.26", "21.73", "10.63", "3.9", "8.02", 1)
# the bisection with exact analyze (docs/design.md section 9): the change lies in this bracket
BRACKET = (Fraction(16449043, 16777216), Fraction(4112261, 4194304))
# a float guess of the swap near t ~ 0.98040 of the reference family, as the tracking gave it
# (x_i, y_i, c_i, s_i, x_j, y_j, c_j, s_j, b, b3x, t): steering only
SWAP_GUESS = [11.14799415, -29.5854586, 0.06170673, 0.99809432, 8.64008511, 30.41271422,
              0.31818945, -0.94802715, 2.49169336, 7.62270145, 0.98040231]


def _fmpq(q: Fraction) -> flint.fmpq:
    return flint.fmpq(q.numerator, q.denominator)


@pytest.mark.parametrize("t", [Fraction(0), Fraction(1), Fraction(1, 3)])
def test_segment_polynomials_are_those_of_the_design(t):
    seg = SegmentSystem.between(TWELVE, FOURTEEN)
    g = {Fraction(0): TWELVE, Fraction(1): FOURTEEN}.get(t) or seg.geometry(t)
    assert seg.geometry(t) == g
    sub = {"t": _fmpq(t), "b3x": _fmpq(g.b3x)}

    def on_design(p):
        d = p.subs(sub).to_dict()
        assert all(m[5] == 0 and m[6] == 0 for m in d)   # no b3x, no t left
        return {tuple(m[:5]): c for m, c in d.items()}

    eq = g.equations
    for mine, theirs in zip((*seg.E, seg.J, *seg.M), (*eq.E, eq.J, *eq.M)):
        assert on_design(mine) == theirs.to_dict()
    for mine, theirs in zip(seg.D, dv_polynomials(g, minors=(0, 1, 2, 3))):
        assert on_design(mine) == theirs.to_dict()
    assert seg.BX.subs(sub).is_zero()
    b = g.equations.ctx.gens()[4]
    assert on_design(seg.B) == (b ** 2 - _fmpq(g.beta)).to_dict()


def test_sensitivities_agree_with_finite_differences_of_exact_analyses():
    """d rho1*/dp of every DV point of the paper's robot against central differences of exact
    analyses at p +- h, h = 1e-6 p (exact rationals), for two parameters."""
    a, dv = analysis_with_dv(PAPER_ROBOT)
    S = sensitivities(PAPER_ROBOT, a, dv)
    assert len(S) == len(a.boundaries) == 22
    assert all(s.minor is not None for s in S)
    checked = 0
    for p in ("A2x", "d3"):
        v = getattr(PAPER_ROBOT, p)
        h = v / 10 ** 6
        up = analyze(replace(PAPER_ROBOT, **{p: v + h}), workers=1)
        down = analyze(replace(PAPER_ROBOT, **{p: v - h}), workers=1)
        assert len(up.boundaries) == len(down.boundaries) == 22
        for s in S:
            hi, lo = up.boundaries[s.index], down.boundaries[s.index]
            fd = float(((hi.lo + hi.hi) - (lo.lo + lo.hi)) / (4 * h))
            assert abs(s.gradient[p] - fd) <= 1e-4 * abs(fd), (p, s.index, s.gradient[p], fd)
            checked += 1
    assert checked == 44


def test_a_direction_is_the_combination_of_the_partial_derivatives():
    a, dv = analysis_with_dv(PAPER_ROBOT)
    S = sensitivities(PAPER_ROBOT, a, dv)
    D = sensitivities(PAPER_ROBOT, a, dv, direction={"A2x": 2, "d2": -1})
    for s, d in zip(S, D):
        expected = 2 * s.gradient["A2x"] - s.gradient["d2"]
        assert abs(d.gradient["direction"] - expected) <= 1e-7 * (1 + abs(expected))


def test_the_reference_swap_is_certified_inside_the_bisection_bracket():
    seg = SegmentSystem.between(TWELVE, FOURTEEN)
    cert = certify_swap(seg, 0, 0, SWAP_GUESS)
    assert cert is not None and cert.kind == "swap"
    t_lo, t_hi = cert.t
    assert BRACKET[0] < t_lo <= t_hi < BRACKET[1]
    assert t_hi - t_lo < Fraction(1, 10 ** 12)


def test_a_box_without_an_event_is_refused():
    """Negative controls: the certified centre moved in t (by 2^-40, then 1e-3) holds no
    solution of the swap system, and the Krawczyk test refuses both boxes."""
    seg = SegmentSystem.between(TWELVE, FOURTEEN)
    system = _SwapSystem(seg, 0, 0)
    centre = _refine(system, SWAP_GUESS)
    r = Fraction(1, 2 ** 80)
    assert _krawczyk(system, centre, r)                       # the true box passes
    for shift in (Fraction(1, 2 ** 40), Fraction(1, 1000)):
        moved = list(centre)
        moved[-1] += shift
        assert not _krawczyk(system, moved, r)
        assert not _krawczyk(system, moved, shift / 4)        # a wider box, still without it
    # a guess far from any event: refinement or Krawczyk fails, nothing is certified
    far = list(SWAP_GUESS)
    far[-1] = 0.5
    assert certify_swap(seg, 0, 0, far) is None or not (
        BRACKET[0] < certify_swap(seg, 0, 0, far).t[0] < BRACKET[1])


@pytest.mark.slow
def test_the_reference_family_from_twelve_to_fourteen():
    """Issue 14's reference: 12 before the event, 14 after, 20 DV points throughout; the
    certified event lies in the bisection bracket and is a swap."""
    fam = family(TWELVE, FOURTEEN)
    assert all(s.dv_points == 20 for s in fam.segments)
    change = [e for e in fam.events if e.max_cusps_before != e.max_cusps_after]
    assert len(change) == 1
    e = change[0]
    assert e.kind == "swap" and e.certified
    assert BRACKET[0] < e.t_lo <= e.t_hi < BRACKET[1]
    assert (e.max_cusps_before, e.max_cusps_after) == (12, 14)
    # the counts on both sides are those of exact analyses at rationals just outside
    assert analyze(fam.g0.__class__(*[a + e.t_before * (b - a) for a, b in zip(
        (TWELVE.A2x, TWELVE.A3x, TWELVE.A3y, TWELVE.d1, TWELVE.d2, TWELVE.d3),
        (FOURTEEN.A2x, FOURTEEN.A3x, FOURTEEN.A3y, FOURTEEN.d1, FOURTEEN.d2, FOURTEEN.d3))],
        1), workers=1).max_cusps == 12
    assert e.t_before < e.t_lo and e.t_hi < e.t_after
    maxes = [(s.t_lo, s.max_cusps) for s in fam.segments]
    assert all(m == (14 if lo >= e.t_hi else 12) for lo, m in maxes)
    assert fam.segments[0].t_lo == 0 and fam.segments[-1].t_hi == 1
    assert all(ev.certified for ev in fam.events)
    ts = [ev.t_lo for ev in fam.events]
    assert ts == sorted(ts)
    d = fam.to_dict()
    assert d["from"] == TWELVE.as_strings() and d["to"] == FOURTEEN.as_strings()
    for ev in d["events"]:
        assert {"kind", "t_lo", "t_hi", "max_cusps_before", "max_cusps_after",
                "certified"} <= set(ev)
        assert Fraction(ev["t_lo"]) <= Fraction(ev["t_hi"])
    for s in d["segments"]:
        assert {"t_lo", "t_hi", "max_cusps", "sample", "counts"} <= set(s)
        assert Fraction(s["t_lo"]) <= Fraction(s["sample"]) <= Fraction(s["t_hi"])
