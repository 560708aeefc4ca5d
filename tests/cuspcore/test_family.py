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
from cuspcore.analysis.discriminant import dv_polynomials
from cuspcore.family.events import (_FoldSystem, _krawczyk, _refine, _SwapSystem, certify_fold,
                                    certify_swap)
from cuspcore.family.system import SegmentSystem
from cuspcore.arith.exact import simplest_between
from cuspcore.family import family, sensitivities

TWELVE = Geometry("24.5", "17.4", "21.7", "10.4", "4", "8", 1)
FOURTEEN = Geometry("24.47", "17.26", "21.73", "10.63", "3.9", "8.02", 1)
# the bisection with exact analyze (docs/design.md section 9): the change lies in this bracket
BRACKET = (Fraction(16449043, 16777216), Fraction(4112261, 4194304))
# a float guess of the swap near t ~ 0.98040 of the reference family, as the tracking gave it
# (x_i, y_i, c_i, s_i, x_j, y_j, c_j, s_j, b, b3x, t): steering only
SWAP_GUESS = [11.14799415, -29.5854586, 0.06170673, 0.99809432, 8.64008511, 30.41271422,
              0.31818945, -0.94802715, 2.49169336, 7.62270145, 0.98040231]

# a fold on the segment from the paper's robot (22 DV points) to TWELVE (20): two DV points
# (a minimum and a maximum of rho1 near 30.58) merge and vanish near t ~ 0.0716890; the float
# guess (x, y, c, s, b, b3x, t) is the midpoint of the two tracked points where the tracking
# stopped (steering only)
FOLD_GUESS = [-1.5865736778604367, 30.54037961039191, -0.6015589156505232, -0.798828436307508,
              15.199681962332043, 12.874652536087112, 0.07168899616353062]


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


@pytest.fixture(scope="module")
def paper(paper_analysis):
    a = paper_analysis
    return a, a.dv, sensitivities(PAPER_ROBOT, a)


# A2x in the default run (~15 s), d3 and d2 with the slow ones (~15 s each)
@pytest.mark.parametrize("p", ["A2x", pytest.param("d3", marks=pytest.mark.slow),
                               pytest.param("d2", marks=pytest.mark.slow)])
def test_sensitivities_agree_with_finite_differences_of_exact_analyses(paper, p):
    """d rho1*/dp of every DV point of the paper's robot (all 22, well separated at h)
    against central differences of exact analyses at p +- h, h = 1e-6 p (exact rationals):
    relative agreement 1e-4 (measured: ~1e-11)."""
    a, _, S = paper
    assert len(S) == len(a.dv_points) == 22
    assert all(s.minor is not None for s in S)
    v = getattr(PAPER_ROBOT, p)
    h = v / 10 ** 6
    up = analyze(replace(PAPER_ROBOT, **{p: v + h}), workers=1)
    down = analyze(replace(PAPER_ROBOT, **{p: v - h}), workers=1)
    assert len(up.dv_points) == len(down.dv_points) == 22
    for s in S:
        hi, lo = up.dv_points[s.index], down.dv_points[s.index]
        fd = float(((hi.lo + hi.hi) - (lo.lo + lo.hi)) / (4 * h))
        assert abs(s.gradient[p] - fd) <= 1e-4 * abs(fd), (p, s.index, s.gradient[p], fd)


def test_a_direction_is_the_combination_of_the_partial_derivatives(paper):
    a, dv, S = paper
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
    assert e.t_before < e.t_lo and e.t_hi < e.t_after
    assert e.t_lo - e.t_before <= Fraction(1, 2 ** 30)
    assert e.t_after - e.t_hi <= Fraction(1, 2 ** 30)
    seg = SegmentSystem.between(TWELVE, FOURTEEN)
    assert analyze(seg.geometry(e.t_before), workers=1).max_cusps == 12     # independently
    assert analyze(seg.geometry(e.t_after), workers=1).max_cusps == 14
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
    # the figure: both panels, every event numbered, the max-count regions shaded in the zoom
    pytest.importorskip("matplotlib")
    from cuspcore.display.family_plots import plot_family
    ax = plot_family(fam)
    top, zoom = ax.figure.axes
    for a in (top, zoom):
        numbers = [t.get_text() for t in a.texts if t.get_gid() == "event-number"]
        assert numbers == [str(n) for n, ev in enumerate(fam.events, 1) if ev.rho1]
        assert {t.get_text() for t in a.texts if t.get_gid() == "segment-max"} == \
            {"max 12", "max 14"}
    lo, hi = zoom.get_ylim()
    assert lo < e.rho1[0] < hi and hi - lo < 0.1 * (top.get_ylim()[1] - top.get_ylim()[0])
    assert any(c.get_gid() == "max-region" for c in zoom.collections)


def test_the_family_figure_zooms_only_on_a_thin_band():
    """The zoom panel is drawn when the max-count regions are a thin band of the view, and not
    when it would show (most of) the whole view again, nor when there is no bounded region."""
    from types import SimpleNamespace

    import numpy as np
    from cuspcore.display.family_plots import _zoom_band
    fam = SimpleNamespace(tracking=SimpleNamespace(points=[
        SimpleNamespace(rho=np.array([1.0, 1.5])), SimpleNamespace(rho=np.array([30.0, 31.0]))]))
    grid = np.linspace(0, 1, 3)
    thin = [(grid, np.full(3, 20.0), np.full(3, 20.5))]
    lo, hi = _zoom_band(fam, thin)
    assert lo < 20.0 < 20.5 < hi and hi - lo <= 0.5 * 30
    wide = [(grid, np.full(3, 2.0), np.full(3, 29.0))]
    assert _zoom_band(fam, wide) is None and _zoom_band(fam, []) is None


def test_a_fold_is_certified_and_the_dv_points_vanish_across_it():
    """On the segment PAPER_ROBOT -> TWELVE a pair of DV points merges and vanishes: the fold
    system is certified, and exact analyses just outside its enclosure have 22 and 20 DV
    points."""
    seg = SegmentSystem.between(PAPER_ROBOT, TWELVE)
    cert = certify_fold(seg, 0, FOLD_GUESS)
    assert cert is not None and cert.kind == "fold"
    t_lo, t_hi = cert.t
    assert t_hi - t_lo < Fraction(1, 10 ** 12)
    assert Fraction(716889, 10 ** 7) < t_lo < Fraction(716891, 10 ** 7)
    before = simplest_between(t_lo - Fraction(1, 10 ** 9), t_lo)
    after = simplest_between(t_hi, t_hi + Fraction(1, 10 ** 9))
    assert len(analyze(seg.geometry(before), workers=1).boundaries) == 22
    assert len(analyze(seg.geometry(after), workers=1).boundaries) == 20


def test_a_box_without_a_fold_is_refused():
    seg = SegmentSystem.between(PAPER_ROBOT, TWELVE)
    system = _FoldSystem(seg, 0)
    centre = _refine(system, FOLD_GUESS)
    r = Fraction(1, 2 ** 90)
    assert _krawczyk(system, centre, r)
    for shift in (Fraction(1, 2 ** 40), Fraction(1, 1000)):
        moved = list(centre)
        moved[-1] += shift
        assert not _krawczyk(system, moved, r)
        assert not _krawczyk(system, moved, shift / 4)


@pytest.mark.slow
def test_a_family_with_a_fold_and_swaps():
    """PAPER_ROBOT -> the design at t = 1/8 of the segment to TWELVE: 22 DV points, then 20
    after a certified fold (t ~ 8 * 0.0716890), and certified swaps."""
    g1 = SegmentSystem.between(PAPER_ROBOT, TWELVE).geometry(Fraction(1, 8))
    fam = family(PAPER_ROBOT, g1)
    # (the tracking also stops where two DV points reach rho1 ~ 0 near t ~ 0.5936, B1 -> A1:
    # an uncertified candidate; only the certified fold is checked here)
    folds = [e for e in fam.events if e.kind == "fold" and e.certified]
    assert len(folds) == 1 and len(folds[0].labels) == 2
    f = folds[0]
    assert Fraction(716889, 10 ** 7) < f.t_lo / 8 < Fraction(716891, 10 ** 7)
    assert len(fam.analyses[f.t_before].boundaries) == 22
    assert len(fam.analyses[f.t_after].boundaries) == 20
    assert [s.dv_points for s in fam.segments] == \
        [22 if s.t_hi <= f.t_lo else 20 for s in fam.segments]
    swaps = [e for e in fam.events if e.kind == "swap"]
    assert len(swaps) >= 8 and all(e.certified for e in swaps)
