"""The event curves of a plane of designs (cuspcore.family.plane), on the plane (d1, d2) of the
14-cusp design (studies/map_record14.toml: d1 in [10.2, 11.0], d2 in [3.6, 4.2]).

The start is a swap event of the seed line d1 = 10.6 (t = 1/2) of that plane, as its family
certified it (the centre of its Krawczyk box, in floats); the tracer polishes it.  Its curve
comes down to a hairpin at (d1, d2) ~ (10.396, 3.650), where one of its two DV points reaches
its fold: the curve touches the fold curve there (docs/design.md section 18).
"""
from fractions import Fraction

from cuspcore import Geometry
from cuspcore.family.events import certify_fold, certify_swap
from cuspcore.family.plane import (PlaneLine, PlaneSystem, certify_crossing, certify_junction,
                                   trace_curve)
from cuspcore.family.system import SegmentSystem

BASE = Geometry("24.47", "17.26", "21.73", "10.63", "3.9", "8.02", sigma=1)
W0 = (10.234240665927404, 30.032316616230382, 0.0830437483982053, -0.9965459025313262,
      9.847848001982646, -30.161226982261116, 0.2855173800881792, 0.9583735313892919,
      2.4708644487976934, 7.629890489100592, 0.5, 0.4391859455876893)
LINES = [(i, i / 16) for i in range(17)]


def test_a_swap_curve_that_touches_a_fold_curve_has_a_junction_there():
    """One junction, at the hairpin, where det F_X of one of the swap's DV points changes sign;
    the point is on the fold curve: a Krawczyk certificate of the fold on the horizontal line
    through it (the line's own polynomials: a route that shares nothing with the swap's
    tracking) encloses its t; the junction's own certificate (the swap and the fold's det in
    12 unknowns) holds a point within 1e-9 of it; the
    crossings on either side of it along the curve (here both arms of the hairpin on the line
    d1 = 10.4) are certified events of their lattice lines."""
    plane = PlaneSystem.frame(BASE, "d1", ("10.2", "11.0"), "d2", ("3.6", "4.2"))
    curve = trace_curve(plane, "swap", (0, 0), W0, None, LINES, LINES, h=1 / 16)
    assert curve.ends == ("frame", "frame")
    assert len(curve.junctions) == 1
    j = curve.junctions[0]
    t, u = j.tu
    d1, d2 = 10.2 + 0.8 * t, 3.6 + 0.6 * u
    assert abs(d1 - 10.396) < 1e-3 and abs(d2 - 3.650) < 1e-3
    a = 4 * j.point
    line = plane.segment("u", Fraction(u).limit_denominator(10 ** 12))
    fold = certify_fold(line, 0, (*j.w[a:a + 4], *j.w[8:10], t))
    assert fold is not None
    lo, hi = fold.t
    assert hi - lo < 1e-9 and abs(float((lo + hi) / 2) - t) < 1e-8
    # the junction itself: one solution of the swap system with the fold's det in its box
    cert = certify_junction(plane, (0, 0), j.point, j.w)
    assert cert is not None and cert.kind == "junction"
    (t_lo, t_hi), (u_lo, u_hi) = cert.box[-2:]
    assert t_hi - t_lo < 1e-20 and u_hi - u_lo < 1e-20
    assert abs(float(t_lo) - t) < 1e-9 and abs(float(u_lo) - u) < 1e-9
    assert abs(float((lo + hi) / 2 - t_lo)) < 1e-8
    for c in curve.crossings[j.after - 1:j.after + 1]:
        value = Fraction(c.index, 16)
        assert certify_crossing(plane.line(c.axis, value), "swap", (0, 0), c) is not None


def test_a_line_of_the_plane_is_the_segment_of_its_designs():
    """``PlaneLine`` (the plane's polynomials, the other parameter fixed) against
    ``PlaneSystem.segment`` (the line's own polynomials, built from its designs): the same
    exact values of G_k, of its Jacobian in the line's unknowns and of the rows dE_i at a
    rational point, on a horizontal and a vertical line; the plane's enclosures over a box hold
    the line's exact values at its corners; the swap the tracer starts from certified on its
    seed line by both, the two enclosures of t* overlapping."""
    import itertools

    plane = PlaneSystem.frame(BASE, "d1", ("10.2", "11.0"), "d2", ("3.6", "4.2"))
    z = [Fraction(v).limit_denominator(10 ** 6) for v in (*W0[:4], *W0[8:10])]
    for axis, value, own in (("u", Fraction(7, 16), Fraction(1, 3)),
                             ("t", Fraction(1, 2), Fraction(2, 5))):
        view, seg = PlaneLine(plane, axis, value), plane.segment(axis, value)
        pt = [*z, own]
        for k in range(4):
            a, b = view.exact(k), seg.exact(k)
            pa, pb = a.point(pt, Fraction(0)), b.point(pt, Fraction(0))
            assert [m.exact(pa) for m in a.G] == [m.exact(pb) for m in b.G]
            assert [[m.exact(pa) for m in r] for r in a.dG] == \
                [[m.exact(pb) for m in r] for r in b.dG]
            assert [[m.exact(pa) for m in r] for r in a.rows] == \
                [[m.exact(pb) for m in r] for r in b.rows]
        rho = Fraction(1, 1000)
        wide = view.exact(0).point(pt, rho)
        for corner in itertools.islice(itertools.product((-rho, rho), repeat=7), 0, 128, 9):
            at = seg.exact(0).point([c + d for c, d in zip(pt, corner)], Fraction(0))
            for m_view, m_seg in zip(view.exact(0).G, seg.exact(0).G):
                assert m_view.enclose(wide).contains(m_seg.exact(at))
    u0 = (*W0[:10], W0[11])                       # the seed line t = 1/2: its own parameter u
    both = [certify_swap(line, 0, 0, u0) for line in (PlaneLine(plane, "t", Fraction(1, 2)),
                                                     plane.segment("t", Fraction(1, 2)))]
    assert all(c is not None for c in both)
    (lo1, hi1), (lo2, hi2) = (c.t for c in both)
    assert max(lo1, lo2) <= min(hi1, hi2) and hi1 - lo1 < 1e-20
    # what ``line`` picks: d2 (u) enters only BX, B; d1 (t) enters the pose polynomials
    assert isinstance(plane.line("u", Fraction(1, 4)), PlaneLine)
    assert isinstance(plane.line("t", Fraction(1, 4)), SegmentSystem)
