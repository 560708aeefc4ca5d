"""Hypothesis strategies for valid 3-RPR geometries, in the ranges of a design study.

Every length is an exact decimal with 1 or 2 decimals, drawn as an integer number of tenths or
hundredths between explicit bounds (so hypothesis shrinks towards short, small values):
A2x in [5, 25], A3x in [-10, 20], A3y in [5, 20] or [-20, -5], d1, d2, d3 in [5, 25], sigma
+1 or -1.  The platform is a triangle with a margin: each side is at least MARGIN shorter than
the sum of the two others, and every altitude is at least MIN_ALTITUDE (no near-flat platform).
"""
from __future__ import annotations

from decimal import Decimal
from fractions import Fraction

from hypothesis import assume, strategies as st

from cuspcore import Geometry

MARGIN = Fraction(1)          # d_i <= d_j + d_k - MARGIN
MIN_ALTITUDE = Fraction(1)    # smallest altitude of the platform triangle


@st.composite
def decimals(draw, lo: int, hi: int, *, lo_gap: Fraction | None = None,
             hi_gap: Fraction | None = None) -> Decimal:
    """An exact decimal with 1 or 2 decimals in [lo, hi], further restricted to
    [lo_gap, hi_gap] when given (bounds are rounded inwards to the grid)."""
    places = draw(st.sampled_from((1, 2)))
    unit = 10 ** places
    low = Fraction(lo) if lo_gap is None else max(Fraction(lo), lo_gap)
    high = Fraction(hi) if hi_gap is None else min(Fraction(hi), hi_gap)
    n_lo, n_hi = -((-low * unit) // 1), (high * unit) // 1     # ceil, floor
    n = draw(st.integers(min_value=int(n_lo), max_value=int(n_hi)))
    return Decimal(n).scaleb(-places)


def min_altitude_squared(d1: Fraction, d2: Fraction, d3: Fraction) -> Fraction:
    """The smallest altitude squared of the triangle (Heron: 16 area^2 / (4 max side^2))."""
    s16 = (d1 + d2 + d3) * (-d1 + d2 + d3) * (d1 - d2 + d3) * (d1 + d2 - d3)
    return s16 / (4 * max(d1, d2, d3) ** 2)


@st.composite
def geometries(draw, sigma=None) -> Geometry:
    """A valid ``Geometry`` (see the module docstring); ``sigma`` fixes the orientation."""
    A2x = draw(decimals(5, 25))
    A3x = draw(decimals(-10, 20))
    A3y = draw(decimals(5, 20)) * draw(st.sampled_from((1, -1)))
    d1 = draw(decimals(5, 25))
    d2 = draw(decimals(5, 25))
    f1, f2 = Fraction(d1), Fraction(d2)
    d3 = draw(decimals(5, 25, lo_gap=abs(f1 - f2) + MARGIN, hi_gap=f1 + f2 - MARGIN))
    assume(min_altitude_squared(f1, f2, Fraction(d3)) >= MIN_ALTITUDE ** 2)
    s = draw(st.sampled_from((1, -1))) if sigma is None else sigma
    return Geometry(str(A2x), str(A3x), str(A3y), str(d1), str(d2), str(d3), s)


def similar_to_base(g: Geometry) -> bool:
    """True if the platform B1B2B3 is similar to the base A1A2A3 with B_i <-> A_i (either
    orientation): the known degenerate family of docs/design.md section 4."""
    base = (g.A2x ** 2, (g.A3x - g.A2x) ** 2 + g.A3y ** 2, g.A3x ** 2 + g.A3y ** 2)
    plat = (g.d1 ** 2, g.d2 ** 2, g.d3 ** 2)
    return base[0] * plat[1] == base[1] * plat[0] and base[0] * plat[2] == base[2] * plat[0]
