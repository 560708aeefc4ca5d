"""The two certified counting routes agree, and degenerate designs are refused."""
import pytest

from cuspcore import DegenerateGeometry, Geometry, analyze
from cuspcore.analysis.counting import _plan

GEOMETRIES = [Geometry("10", "3", "8", "9", "7", "6", 1),
              Geometry("10", "3", "8", "9", "7", "6", -1),
              Geometry("12.5", "-4", "9.5", "11", "14", "8.5", 1),
              Geometry("20", "15", "-7", "6", "19", "16", -1)]


@pytest.mark.parametrize("g", GEOMETRIES, ids=str)
def test_local_crossings_agree_with_solving_every_interval(g):
    auto, sample = analyze(g), analyze(g, method="sample")
    assert auto.dv_points == sample.dv_points
    assert [iv.cusps for iv in auto.intervals] == [iv.cusps for iv in sample.intervals]
    assert all(iv.cusps % 2 == 0 for iv in auto.intervals)
    assert auto.intervals[0].counted in ("solved", "empty") and auto.intervals[-1].solved


def test_plan_solves_both_sides_of_undecided_points():
    assert _plan([2, 2, -2]) == [0, 3]
    assert _plan([2, None, -2, 2]) == [0, 1, 2, 4]
    assert _plan([None, None]) == [0, 1, 2]
    assert _plan([]) == [0]


@pytest.mark.parametrize("g", [Geometry("8", "0", "6", "4", "5", "3", 1),
                               Geometry("8", "0", "-6", "4", "5", "3", -1)], ids=str)
def test_platform_similar_to_base_is_refused(g):
    """Base sides 8, 10, 6 and a directly similar platform 4, 5, 3 (and its full mirror): the
    cusps are not simple (3 at rho1 = 5, docs/design.md section 4).  The inversely similar platform
    (sigma = -1 here) is a generic robot: see tests/cuspcore/test_regressions.py."""
    with pytest.raises(DegenerateGeometry, match="degenerate"):
        analyze(g)


def test_symmetric_design_with_coinciding_dv_values():
    """Isosceles right base and equilateral platform: the reflection in y = x (legs 2 and 3
    swapped) is a symmetry of the robot, so DV solutions come in pairs sharing rho1.  Such pairs
    form one boundary holding 2 solutions, and the counts still agree with solving every
    interval (found by the hypothesis property tests)."""
    g = Geometry("5", "0", "5", "5", "5", "5", 1)
    auto, sample = analyze(g), analyze(g, method="sample")
    assert any(p.solutions == 2 for p in auto.dv_points)
    assert [iv.cusps for iv in auto.intervals] == [iv.cusps for iv in sample.intervals]
    assert all(iv.cusps % 2 == 0 for iv in auto.intervals)


def test_a_wrong_crossing_is_caught_by_the_solved_counts(monkeypatch):
    """Safety net: if a local decision were wrong, the solved last interval disagrees and every
    interval is solved instead (with a warning), so the table stays right."""
    from cuspcore.analysis import crossing
    g = GEOMETRIES[0]
    expected = [iv.cusps for iv in analyze(g, method="sample").intervals]
    monkeypatch.setattr(crossing.CrossingAnalyzer, "change", lambda self, box: 2)
    with pytest.warns(RuntimeWarning, match="disagree"):
        a = analyze(g)
    assert [iv.cusps for iv in a.intervals] == expected
    assert all(iv.solved for iv in a.intervals[1:]) and a.intervals[0].counted in ("solved", "empty")


def test_first_interval_is_empty_when_the_cusp_curve_misses_rho1_zero():
    """No real point of the cusp curve has B1 = A1 (the DV system, which holds every such
    point, has none), so the first interval holds no cusp without a slice solve: a direct
    solve at its sample and just above 0 agree, and so does Table 3 (first count 0)."""
    from cuspcore import PAPER_ROBOT, count_cusps
    a = analyze(PAPER_ROBOT)
    first = a.intervals[0]
    assert first.counted == "empty" and first.cusps == 0
    assert count_cusps(PAPER_ROBOT, first.sample) == 0 == count_cusps(PAPER_ROBOT, "1/1000")


def test_first_interval_is_solved_when_the_curve_may_reach_rho1_zero(monkeypatch):
    from dataclasses import replace
    from cuspcore import PAPER_ROBOT
    from cuspcore.analysis import discriminant
    real = discriminant.SharedDV.solutions
    monkeypatch.setattr(discriminant.SharedDV, "solutions",
                        lambda self, sigma: replace(real(self, sigma), origin=1))
    a = analyze(PAPER_ROBOT)
    assert a.intervals[0].counted == "solved" and a.intervals[0].cusps == 0
