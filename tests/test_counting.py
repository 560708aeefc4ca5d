"""The two certified counting routes agree, and degenerate designs are refused."""
import pytest

from cuspcore import DegenerateGeometry, Geometry, analyze
from cuspcore.counting import _plan

GEOMETRIES = [Geometry("10", "3", "8", "9", "7", "6", 1),
              Geometry("10", "3", "8", "9", "7", "6", -1),
              Geometry("12.5", "-4", "9.5", "11", "14", "8.5", 1),
              Geometry("20", "15", "-7", "6", "19", "16", -1)]


@pytest.mark.parametrize("g", GEOMETRIES, ids=str)
def test_local_crossings_agree_with_solving_every_interval(g):
    auto, sample = analyze(g), analyze(g, method="sample")
    assert auto.boundaries == sample.boundaries
    assert [iv.cusps for iv in auto.intervals] == [iv.cusps for iv in sample.intervals]
    assert all(iv.cusps % 2 == 0 for iv in auto.intervals)
    assert auto.intervals[0].solved and auto.intervals[-1].solved


def test_plan_solves_both_sides_of_undecided_points():
    assert _plan([2, 2, -2]) == [0, 3]
    assert _plan([2, None, -2, 2]) == [0, 1, 2, 4]
    assert _plan([None, None]) == [0, 1, 2]
    assert _plan([]) == [0]


@pytest.mark.parametrize("g", [Geometry("8", "0", "6", "4", "5", "3", 1),
                               Geometry("8", "0", "-6", "4", "5", "3", -1)], ids=str)
def test_platform_similar_to_base_is_refused(g):
    """Base sides 8, 10, 6 and a directly similar platform 4, 5, 3 (and its full mirror): the
    cusps are not simple (3 at rho1 = 5, DESIGN.md section 4).  The inversely similar platform
    (sigma = -1 here) is a generic robot: see tests/test_regressions.py."""
    with pytest.raises(DegenerateGeometry, match="degenerate"):
        analyze(g)


def test_symmetric_design_with_coinciding_dv_values():
    """Isosceles right base and equilateral platform: the reflection in y = x (legs 2 and 3
    swapped) is a symmetry of the robot, so DV solutions come in pairs sharing rho1.  Such pairs
    form one boundary holding 2 solutions, and the counts still agree with solving every
    interval (found by the hypothesis property tests)."""
    g = Geometry("5", "0", "5", "5", "5", "5", 1)
    auto, sample = analyze(g), analyze(g, method="sample")
    assert any(p.solutions == 2 for p in auto.boundaries)
    assert [iv.cusps for iv in auto.intervals] == [iv.cusps for iv in sample.intervals]
    assert all(iv.cusps % 2 == 0 for iv in auto.intervals)


def test_a_wrong_crossing_is_caught_by_the_solved_counts(monkeypatch):
    """Safety net: if a local decision were wrong, the solved last interval disagrees and every
    interval is solved instead (with a warning), so the table stays right."""
    from cuspcore import crossing
    g = GEOMETRIES[0]
    expected = [iv.cusps for iv in analyze(g, method="sample").intervals]
    monkeypatch.setattr(crossing.CrossingAnalyzer, "change", lambda self, box: 2)
    with pytest.warns(RuntimeWarning, match="disagree"):
        a = analyze(g)
    assert [iv.cusps for iv in a.intervals] == expected and all(iv.solved for iv in a.intervals)
