"""cuspcore.checks.verify: the paper's robot and other geometries pass, and every check can fail.

The negative controls matter as much as the passes: a check that cannot fail proves nothing."""
from dataclasses import replace
from fractions import Fraction

import flint
import pytest

from cuspcore import PAPER_ROBOT, CuspPoint, Geometry, cusps
from cuspcore.arith.exact import sqrt_interval
from cuspcore.checks.verify import (Check, VerifyReport, direct_count, dk_multiplicity,
                                    full_cusp_system, rational_b3y, same_dv, verify)
from cuspcore.kinematics import dk_polynomial

# Three geometries from a design study's ranges (not hand-tuned), each in both orientations.
OTHERS = [Geometry("12.77", "1.28", "5.95", "20.3", "10.63", "18.4", s) for s in (1, -1)] + \
         [Geometry("6.65", "1.92", "-15.9", "13.9", "23.6", "10.9", s) for s in (1, -1)] + \
         [Geometry("5.01", "-8.6", "7.75", "21.5", "24.9", "11.2", s) for s in (1, -1)]


@pytest.fixture(scope="module")
def paper_report(paper_analysis):
    return verify(PAPER_ROBOT, analysis=paper_analysis, workers=2)


def test_paper_robot_passes(paper_report):
    assert paper_report.ok, paper_report.table()
    # 2 parity + full mirror + 2 scalings + 3 x (direct solve, multiplicity) + large rho1
    assert len(paper_report.checks) == 2 + 1 + 2 + 2 * 3 + 1


def test_table_names_what_was_compared(paper_report):
    table = paper_report.table()
    assert table.splitlines()[0].startswith("verify Geometry(A2x=15.91") and "PASS" in table
    for phrase in ("parity sigma=+1", "parity sigma=-1 (platform mirror)", "full mirror",
                   "scaling k=2", "scaling k=1.5", "direct solve rho1=", "DK multiplicity 3",
                   "last interval vs large rho1",
                   "full 9-equation system", "P''' excludes 0", "23 interval counts even",
                   "22 DV points", "overlaps"):
        assert phrase in table, phrase
    assert all(c.detail for c in paper_report.checks)


@pytest.mark.parametrize("g", OTHERS[:2] + [pytest.param(g, marks=pytest.mark.slow)
                                             for g in OTHERS[2:]], ids=str)
def test_other_geometries_pass(g):
    report = verify(g, n_random=2, seed=7, workers=2)
    assert report.ok, report.table()


# ---- the checks can fail ------------------------------------------------------------------

def test_tampered_analysis_is_caught(paper_analysis):
    """Counts shifted by 2 stay even (parity passes) but the mirror, the direct solves and the
    large-rho1 check must all see the lie."""
    wrong = replace(paper_analysis, intervals=tuple(replace(iv, cusps=iv.cusps + 2)
                                                    for iv in paper_analysis.intervals))
    report = verify(PAPER_ROBOT, analysis=wrong, scales=(), workers=2)
    assert not report.ok
    failed = {c.name.split(" rho1")[0] for c in report.failures}
    assert {"full mirror (A3y,sigma negated)", "direct solve", "last interval vs large"} <= failed
    assert report.checks[0].passed      # parity of the shifted counts still holds
    assert "FAIL" in report.table()


def test_same_dv_detects_a_moved_point_and_a_changed_count(paper_analysis):
    a = paper_analysis
    assert same_dv(a, a)[0]
    p = a.dv_points[5]
    moved = replace(a, dv_points=a.dv_points[:5] + (replace(p, lo=p.lo + Fraction(1, 10 ** 6),
                                                              hi=p.hi + Fraction(1, 10 ** 6)),)
                    + a.dv_points[6:])
    assert not same_dv(a, moved)[0]
    changed = replace(a, intervals=a.intervals[:-1] + (replace(a.intervals[-1], cusps=6),))
    assert not same_dv(a, changed)[0]
    assert not same_dv(a, a, Fraction(2))[0]


def test_multiplicity_check_rejects_a_perturbed_cusp():
    v = Fraction(1498, 100)
    point = cusps(PAPER_ROBOT, v)[0]
    assert dk_multiplicity(PAPER_ROBOT, v, point).passed
    shift = Fraction(1, 10 ** 9)
    off = replace(point, rho2_box=(point.rho2_box[0] + shift, point.rho2_box[1] + shift))
    m = dk_multiplicity(PAPER_ROBOT, v, off)
    assert not m.passed and "disjoint" in m.reason


def test_multiplicity_check_rejects_a_simple_assembly_mode():
    """A genuine DK solution that is not a cusp (exact rational pose, b3y = 3 rational): P
    vanishes there but P' does not, and the check must say so."""
    g = Geometry("15.91", "2", "10", "4", "5", "3", 1)
    x, y, t = Fraction(3), Fraction(-4), Fraction(1, 3)          # rho1 = 5
    c, s = (1 - t * t) / (1 + t * t), 2 * t / (1 + t * t)
    R2 = (x + 4 * c - g.A2x) ** 2 + (y + 4 * s) ** 2
    R3 = (x - 3 * s - g.A3x) ** 2 + (y + 3 * c - g.A3y) ** 2    # b3x = 0, b3y = 3
    point = CuspPoint((x, x), (y, y), (c, c), (s, s), sqrt_interval((R2, R2), 64),
                      sqrt_interval((R3, R3), 64))
    m = dk_multiplicity(g, Fraction(5), point)
    assert not m.passed and "excludes 0" in m.reason


def test_dk_polynomial_vanishes_at_an_exact_pose():
    """Independent of the cusp code: with b3y rational (platform 4-5-3: B3 = B1 + 3 e_perp),
    a rational pose gives rational R_i, and the DK sextic must vanish exactly at its t."""
    g = Geometry("15.91", "2", "10", "4", "5", "3", 1)
    assert rational_b3y(g) == 3
    x, y, t = Fraction(3), Fraction(-2), Fraction(1, 3)
    for rotated in (False, True):
        sgn = -1 if rotated else 1
        c, s = sgn * (1 - t * t) / (1 + t * t), sgn * 2 * t / (1 + t * t)
        B2 = (x + 4 * c, y + 4 * s)
        B3 = (x + g.b3x * c - 3 * s, y + g.b3x * s + 3 * c)
        R = (x * x + y * y, (B2[0] - g.A2x) ** 2 + B2[1] ** 2,
             (B3[0] - g.A3x) ** 2 + (B3[1] - g.A3y) ** 2)
        dk = dk_polynomial(g, rotated)
        assert dk.degree == 6
        args = [flint.fmpq(q.numerator, q.denominator) for q in (t, Fraction(3), *R)]
        assert dk.P(*args) == 0
        assert dk.P(flint.fmpq(1, 2), *args[1:]) != 0


def test_direct_count_matches_the_paper_table2():
    """Table 2 of the paper: 6 cusps at rho1 = 14.98 (typed in from the paper)."""
    assert direct_count(PAPER_ROBOT, Fraction(1498, 100)) == 6
    assert len(full_cusp_system(PAPER_ROBOT, Fraction(1))) == 10


def test_report_is_false_without_checks():
    assert not VerifyReport(PAPER_ROBOT, (), 0.0).ok
    assert VerifyReport(PAPER_ROBOT, (Check("x", True, "y"),), 0.0).ok
