"""Enclosures of polynomials over boxes (cuspcore.arith.enclosure): the majorants of a
polynomial and of its derivatives against exact sums of their terms and exact values, and the
enclosures made in floats (``box_point(..., floats=True)``, ``FloatTerms.variation``) against
exact values."""
from fractions import Fraction
from itertools import product
import random

import flint
from hypothesis import given, settings, strategies as st

from cuspcore import Geometry
from cuspcore.arith.enclosure import FloatBox, FloatTerms, Majorant, box_point, float_up
from cuspcore.family.system import SEG_VARIABLES, SegmentSystem

G0 = Geometry("24.47", "17.26", "21.73", "10.63", "3.9", "8.02", sigma=1)
G1 = Geometry("24.47", "17.26", "21.73", "11", "3.9", "8.02", sigma=1)
POLYS = SegmentSystem.between(G0, G1).local(1)[2:4]     # M_2 and D_2 (2699 terms, degree 13)
coordinate = st.fractions(-12, 12, max_denominator=64)


def _exact_sums(p) -> dict:
    """{degree d: [sum of |c_a| a_i over the terms of degree d, for each variable i]}."""
    out = {}
    for exps, c in zip(p.monoms(), p.coeffs()):
        d = sum(int(e) for e in exps)
        if d:
            row = out.setdefault(d, [Fraction(0)] * len(exps))
            for i, e in enumerate(exps):
                row[i] += abs(Fraction(int(c.p), int(c.q))) * int(e)
    return out


def _pairs():
    """(polynomial, its majorant) for p, dp/dv and d2p/dv dw (the majorants derived)."""
    for p in POLYS:
        m = Majorant(p)
        yield p, m
        for i, v in enumerate(SEG_VARIABLES[:4]):
            dm, dp = m.derivative(i), p.derivative(v)
            yield dp, dm
            yield dp.derivative("t"), dm.derivative(SEG_VARIABLES.index("t"))


PAIRS = list(_pairs())


def test_the_bounds_hold_the_exact_sums_of_the_terms():
    """Every per-degree, per-variable weight (floats made upper bounds, or derived for a
    derivative from its polynomial's terms) is at least the exact sum, and within 1e-9 of it;
    a derivative's degree and zero-ness are its polynomial's."""
    for p, m in PAIRS:
        exact = _exact_sums(p)
        got = {j + 1: ws for j, ws in m.per_variable}
        assert set(got) == set(exact)
        for d, ws in exact.items():
            for w_exact, w in zip(ws, got[d]):
                w = Fraction(int(w.p), int(w.q))
                assert w_exact <= w <= w_exact * (1 + Fraction(1, 10 ** 9))
        assert m.zero == p.is_zero()


@settings(max_examples=10, deadline=None)
@given(st.lists(coordinate, min_size=7, max_size=7), st.integers(4, 30))
def test_an_enclosure_holds_the_values_at_the_corners_of_its_box(centre, bits):
    """For p and its derivatives, the exact value at the centre is flint's, and the enclosure
    over the box (one radius) holds the exact values at 16 of its corners."""
    rho = Fraction(1, 2 ** bits)
    pt = box_point(centre, rho, 20)
    corners = [[c + s * rho for c, s in zip(centre, signs + (1, 1, -1))]
               for signs in product((-1, 1), repeat=4)]
    q = lambda z: [flint.fmpq(v.numerator, v.denominator) for v in z]   # noqa: E731
    for p, m in PAIRS:
        assert m.exact(pt) == p(*q(centre))
        ball = m.enclose(pt)
        for z in corners:
            assert ball.contains(p(*q(z)))


def test_coefficients_beyond_the_floats_are_summed_exactly():
    ctx = flint.fmpq_mpoly_ctx.get(("x", "y"), "degrevlex")
    x, y = ctx.gens()
    p = flint.fmpq(10 ** 400) * x ** 2 * y + flint.fmpq(1, 10 ** 400) * y
    m = Majorant(p)
    assert dict((j + 1, ws) for j, ws in m.per_variable) == {
        3: [flint.fmpq(2 * 10 ** 400), flint.fmpq(10 ** 400)], 1: [0, flint.fmpq(1, 10 ** 400)]}
    assert [ws for _, ws in m.derivative(0).per_variable] == [[flint.fmpq(2 * 10 ** 400),
                                                               flint.fmpq(2 * 10 ** 400)]]


def _q(z):
    return [flint.fmpq(v.numerator, v.denominator) for v in z]


def _same(a: flint.arb, b: flint.arb) -> bool:
    return a.mid() == b.mid() and a.rad() == b.rad()


radius = st.one_of(st.just(Fraction(0)), st.integers(8, 60).map(lambda b: Fraction(1, 2 ** b)))


@settings(max_examples=10, deadline=None)
@given(st.lists(coordinate, min_size=7, max_size=7), st.lists(radius, min_size=7, max_size=7),
       st.integers(0, 2 ** 32))
def test_a_float_enclosure_holds_the_values_in_its_box(centre, radii, seed):
    """In floats (centres such as 1/3 that no float is, radii 0 in some variables), the ball of
    p and of its derivatives holds the exact values at 16 corners and 4 random points of the
    exact box, and it is the float route's ball (not the exact route's)."""
    pt = box_point(centre, radii, 20, floats=True)
    rng = random.Random(seed)
    inside = [[c + s * r for c, s, r in zip(centre, signs + (1, 1, -1), radii)]
              for signs in product((-1, 1), repeat=4)]
    inside += [[c + r * Fraction(rng.randint(-2 ** 20, 2 ** 20), 2 ** 20)
                for c, r in zip(centre, radii)] for _ in range(4)]
    for p, m in PAIRS:
        ball = m.enclose(pt)
        assert _same(ball, m._floats.enclose(pt.floats))
        for z in inside:
            assert ball.contains(p(*_q(z)))


def test_a_float_enclosure_covers_its_rounding_where_the_terms_cancel():
    """(x - 1)^16 (x + y)^3 expanded, at x = 1 + 2^-20 and around it: the value (~2^-320)
    is lost in the floats' rounding of terms ~10^5; the ball still holds it, and its radius
    stays within 10^-10 of the exact sum of |terms| at the centre."""
    ctx = flint.fmpq_mpoly_ctx.get(("x", "y"), "degrevlex")
    x, y = ctx.gens()
    p = (x - 1) ** 16 * (x + y) ** 3
    m = Majorant(p)
    for centre, rho in (([1 + Fraction(1, 2 ** 20), Fraction(1, 3)], Fraction(0)),
                        ([1 + Fraction(1, 2 ** 20), Fraction(1, 3)], Fraction(1, 2 ** 40)),
                        ([Fraction(7, 5), Fraction(-2)], Fraction(1, 2 ** 10))):
        pt = box_point(centre, rho, 19, floats=True)
        ball = m.enclose(pt)
        assert _same(ball, m._floats.enclose(pt.floats))
        for sx, sy in product((-1, 0, 1), repeat=2):
            assert ball.contains(p(*_q([centre[0] + sx * rho, centre[1] + sy * rho])))
        if rho == 0:
            terms = sum(abs(Fraction(int(c.p), int(c.q))) * centre[0] ** int(e[0])
                        * abs(centre[1]) ** int(e[1]) for e, c in zip(p.monoms(), p.coeffs()))
            assert Fraction(float(ball.rad())) <= terms * Fraction(1, 10 ** 10)


def test_out_of_the_floats_range_the_exact_route_is_taken():
    """Coefficients of 10^+-400 (no float route at all) and a coordinate of 10^-300 (powers
    below the floats' range): the exact route's ball, which holds the exact values."""
    ctx = flint.fmpq_mpoly_ctx.get(("x", "y"), "degrevlex")
    x, y = ctx.gens()
    wide = Majorant(flint.fmpq(10 ** 400) * x ** 2 * y + flint.fmpq(1, 10 ** 400) * y)
    assert wide._floats is None
    tiny = Majorant(x ** 5 * y + 3 * x * y ** 2 - 1)
    for m, centre in ((wide, [Fraction(3, 2), Fraction(1, 3)]),
                      (tiny, [Fraction(1, 10 ** 300), Fraction(1, 3)])):
        rho = Fraction(1, 2 ** 30)
        floats, exact = box_point(centre, rho, 6, floats=True), box_point(centre, rho, 6)
        assert _same(m.enclose(floats), m.enclose(exact))
    assert tiny._floats.enclose(box_point([Fraction(1, 10 ** 300), Fraction(1, 3)], rho, 6,
                                          floats=True).floats) is None


def _absolute(p):
    return p.context().from_dict(dict(zip(p.monoms(), map(abs, p.coeffs()))))


@settings(max_examples=5, deadline=None)
@given(st.lists(st.fractions(Fraction(1, 10), 12, max_denominator=64), min_size=7, max_size=7),
       st.integers(10, 40), st.lists(st.fractions(0, 3, max_denominator=16), min_size=6,
                                     max_size=6))
def test_a_float_variation_bounds_the_growth_of_absolute_polynomials(K0, bits, weights):
    """For |P| of M_2 and D_2, of their derivatives in x and of those in t (side by side,
    with weights w_i): the float bound from K0 to Kr = K0 (1 + 2^-bits) is at least
    sum_i w_i (|P_i|(Kr) - |P_i|(K0)), computed exactly, and within 1% of it (a mean value
    bound at Kr, for Kr close to K0)."""
    polys = [_absolute(PAIRS[i][0]) for i in (0, 1, 2, 9, 10, 11)]
    d = [k / 2 ** bits for k in K0]
    box = FloatBox.around(K0, d, 20)
    bound = FloatTerms.side_by_side([FloatTerms.of_poly(p) for p in polys]).variation(
        box, [float_up(w) for w in weights])
    Kr = [a + b for a, b in zip(K0, d)]
    growth = [p(*_q(Kr)) - p(*_q(K0)) for p in polys]
    exact = sum(w * Fraction(int(g.p), int(g.q)) for g, w in zip(growth, weights))
    assert exact <= Fraction(bound) <= exact * Fraction(101, 100) + Fraction(1, 10 ** 300)
