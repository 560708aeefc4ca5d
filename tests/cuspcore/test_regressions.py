"""Geometries on which a property failed, kept as explicit regression tests.

Bugs still open in cuspcore are marked ``xfail(strict=True, raises=...)``: once fixed the test
passes, strict xfail turns that into a failure, and the marker must be removed.  Bugs already
fixed are plain tests.
"""
from fractions import Fraction

import pytest

from cuspcore import DegenerateGeometry, Geometry, analyze, cusps
from cuspcore.checks.verify import direct_count, dk_multiplicity, verify

# Found by test_properties.test_invariants (the strategy's first, minimal example) and checked
# by hand: |A1A2| = |A1A3| and d1 = d3, so the reflection in the bisector of the base angle at
# A1 maps the robot onto itself (legs 2 and 3 swapped, sigma kept) and keeps rho1.  Critical
# points of rho1 on the cusp curve then come in mirror pairs with the SAME rho1, and
# discriminant.dv_solutions refuses the design (CertificationError "two DV points could not be
# separated") although nothing is degenerate: the coinciding values are one DV point.
# Fixed in cuspcore by commit 85da46d (solutions sharing rho1 form one boundary).
SYMMETRIC = [Geometry(5, 0, 5, 5, 5, 5, 1),
             Geometry(10, 6, 8, 7, 9, 7, 1),        # |A3| = 10 = A2x, d1 = d3 = 7
             Geometry("12.5", "3.5", "-12", "8.25", "11.1", "8.25", -1)]   # |A3| = 12.5

# The platform mirror of the degenerate design of docs/design.md section 4: the platform (4, 5, 3) is
# similar to the base (8, 10, 6) but with the opposite orientation.  b3y = -3 is rational, and
# with b fixed to -3 the DV system and the slice systems are zero-dimensional (checked with
# msolve by hand: 14 real DV solutions, even counts).  The pipeline kept b as an unknown with
# b^2 = 9, so its systems also contained the positive-dimensional component b = +3 of the directly
# similar robot, and analyze raised DegenerateGeometry for a robot that is not degenerate.
# Fixed in cuspcore.model: a rational b3y is fixed by the equation b = b3y.
INVERSELY_SIMILAR = [Geometry(8, 0, 6, 4, 5, 3, -1), Geometry(8, 0, -6, 4, 5, 3, 1)]


def _verified(g):
    report = verify(g, n_random=2, workers=2)
    assert report.ok, report.table()
    return report


# the first in the fast suite; the other two (~10 s each) in the slow one
@pytest.mark.parametrize("g", SYMMETRIC[:1] + [pytest.param(g, marks=pytest.mark.slow)
                                                for g in SYMMETRIC[1:]], ids=str)
def test_symmetric_design(g):
    a = analyze(g)
    assert all(iv.cusps % 2 == 0 for iv in a.intervals)
    _verified(g)


@pytest.mark.parametrize("g", INVERSELY_SIMILAR, ids=str)
def test_inversely_similar_platform_is_not_degenerate(g):
    a = analyze(g)
    assert all(iv.cusps % 2 == 0 for iv in a.intervals)
    with pytest.raises(DegenerateGeometry):  # its platform mirror is the degenerate design
        analyze(g.platform_mirror())
    report = verify(g, n_random=2, workers=2)
    assert [c.name for c in report.failures] == [c.name for c in report.checks
                                                 if c.name.startswith("parity") and "mirror" in c.name]
    assert all("DegenerateGeometry" in c.detail for c in report.failures)


def test_cusps_about_to_merge():
    """Found by the thorough profile (shrunk): a DV interval only 1.7e-16 wide near rho1 = 5.188,
    where cusps are about to merge and |P'''| of the DK is only ~1e-9 relative.  verify's
    multiplicity check used a fixed threshold for |P'''| and the rho boxes alone (R to 1e-19);
    it now intersects them with the inverse kinematics of the pose box and compares |P'''| with
    the size of P, P', P''.  The cusps are counted independently by the full 9-equation solve."""
    g = Geometry("5.1", "0", "5.11", "5", "5.2", "7.4", 1)
    v = Fraction(2039873928, 393162055)
    points = cusps(g, v)
    assert len(points) == direct_count(g, v) == analyze(g).count_at(v)
    for p in points:
        m = dk_multiplicity(g, v, p)
        assert m.passed, m.reason
