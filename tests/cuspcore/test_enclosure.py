"""Enclosures of polynomials over boxes (cuspcore.arith.enclosure): the majorants of a
polynomial and of its derivatives against exact sums of their terms and exact values."""
from fractions import Fraction
from itertools import product

import flint
from hypothesis import given, settings, strategies as st

from cuspcore import Geometry
from cuspcore.arith.enclosure import Majorant, box_point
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
