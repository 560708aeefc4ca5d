"""The float evaluator of the continuations (cuspcore.arith.floats): values and Jacobians
against flint's exact evaluation of the polynomials and of their derivatives."""
from fractions import Fraction

import flint
import numpy as np
from hypothesis import given, settings, strategies as st

from cuspcore import Geometry
from cuspcore.arith.floats import FloatPolynomials
from cuspcore.family.system import SEG_VARIABLES, SegmentSystem

G0 = Geometry("24.47", "17.26", "21.73", "10.63", "3.9", "8.02", sigma=1)
G1 = Geometry("24.47", "17.26", "21.73", "11", "3.9", "8.02", sigma=1)
POLYS = SegmentSystem.between(G0, G1).local(1)          # G_2: up to 2699 terms, degree 13
FLOATS = FloatPolynomials(POLYS)
coordinate = st.one_of(st.just(Fraction(0)), st.fractions(-12, 12, max_denominator=64))


def _abs_sum(p, z) -> float:
    """sum |c_a z^a|: the size the float rounding is relative to."""
    return sum(abs(float(c)) * float(np.prod([abs(float(v)) ** int(e) for v, e in zip(z, exps)]))
               for exps, c in zip(p.monoms(), p.coeffs()))


@settings(max_examples=12, deadline=None)
@given(st.lists(coordinate, min_size=7, max_size=7))
def test_values_and_jacobians_are_the_exact_ones_rounded(z):
    """At a rational point (zero coordinates included: the Jacobian then takes its other
    route), every value (with the Jacobian, and alone) and every partial derivative is within
    1e-12 of the exact one, relative to the sum of the absolute values of its terms."""
    zf = [float(v) for v in z]
    values, jac = FLOATS(zf)
    alone = FLOATS.values(zf)                       # long double, without the Jacobian
    q = [flint.fmpq(v.numerator, v.denominator) for v in z]
    for n, p in enumerate(POLYS):
        size = 1 + _abs_sum(p, z)
        assert abs(values[n] - float(p(*q))) <= 1e-12 * size
        assert abs(alone[n] - float(p(*q))) <= 1e-12 * size
        for a, v in enumerate(SEG_VARIABLES):
            d = p.derivative(v)
            assert abs(jac[n, a] - float(d(*q))) <= 1e-12 * (1 + _abs_sum(d, z)), (n, v)
