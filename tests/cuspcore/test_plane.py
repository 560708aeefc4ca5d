"""The event curves of a plane of designs (cuspcore.family.plane), on the plane (d1, d2) of the
14-cusp design (studies/map_record14.toml: d1 in [10.2, 11.0], d2 in [3.6, 4.2]).

The start is a swap event of the seed line d1 = 10.6 (t = 1/2) of that plane, as its family
certified it (the centre of its Krawczyk box, in floats); the tracer polishes it.  Its curve
comes down to a hairpin at (d1, d2) ~ (10.396, 3.650), where one of its two DV points reaches
its fold: the curve touches the fold curve there (docs/design.md section 18).
"""
from fractions import Fraction

from cuspcore import Geometry
from cuspcore.family.events import certify_fold
from cuspcore.family.plane import PlaneSystem, certify_crossing, trace_curve

BASE = Geometry("24.47", "17.26", "21.73", "10.63", "3.9", "8.02", sigma=1)
W0 = (10.234240665927404, 30.032316616230382, 0.0830437483982053, -0.9965459025313262,
      9.847848001982646, -30.161226982261116, 0.2855173800881792, 0.9583735313892919,
      2.4708644487976934, 7.629890489100592, 0.5, 0.4391859455876893)
LINES = [(i, i / 16) for i in range(17)]


def test_a_swap_curve_that_touches_a_fold_curve_has_a_junction_there():
    """One junction, at the hairpin, where det F_X of one of the swap's DV points changes sign;
    the point is on the fold curve: a Krawczyk certificate of the fold on the horizontal line
    through it (a route that shares nothing with the swap's tracking) encloses its t; the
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
    line = plane.line("u", Fraction(u).limit_denominator(10 ** 12))
    fold = certify_fold(line, 0, (*j.w[a:a + 4], *j.w[8:10], t))
    assert fold is not None
    lo, hi = fold.t
    assert hi - lo < 1e-9 and abs(float((lo + hi) / 2) - t) < 1e-8
    for c in curve.crossings[j.after - 1:j.after + 1]:
        value = Fraction(c.index, 16)
        assert certify_crossing(plane.line(c.axis, value), "swap", (0, 0), c) is not None
