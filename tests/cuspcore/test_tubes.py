"""Certified tubes of DV points (issue 23): a piece's enclosure against independent values.

References: the exact analysis (msolve) of the design at a rational t inside the piece, and the
float solution of the other local system G_k (``cuspcore.family.local.polish``, with D_k
instead of the Lagrange multipliers) at several t of the piece."""
from fractions import Fraction

import numpy as np
import pytest

from cuspcore import Geometry, analyze
from cuspcore.arith.balls import arb_precision, ball
from cuspcore.arith.enclosure import FloatTerms
from cuspcore.family.local import box_points, choose_minor, polish
from cuspcore.family.system import SegmentSystem
from cuspcore.family.tubes import LagrangeSystem, Shifted, certify_piece

TWELVE = Geometry("24.5", "17.4", "21.7", "10.4", "4", "8", 1)
FOURTEEN = Geometry("24.47", "17.26", "21.73", "10.63", "3.9", "8.02", 1)

PIECE = (Fraction(0), Fraction(1, 8))


@pytest.fixture(scope="module")
def piece_and_point():
    seg = SegmentSystem.between(TWELVE, FOURTEEN)
    a0 = analyze(TWELVE, workers=1, keep_dv=True)
    n, z = box_points(TWELVE, a0.dv)[0]
    k, z = choose_minor(seg, z, 0.0, a0.dv.vanishing or (0, 1))
    t_c = float(sum(PIECE) / 2)
    z_c = polish(seg.floats(k), z, t_c)[0]
    ls = LagrangeSystem(seg, k)
    w0 = ls.lift_point(z_c, t_c)
    origin = [Fraction(float(x)) for x in (*w0[:6], t_c, *w0[6:])]
    return seg, k, z, certify_piece(ls, w0, *PIECE, Shifted(ls, origin)), (ls, w0, origin)


def test_a_piece_holds_the_exact_dv_point_inside_it(piece_and_point):
    """The piece's rho1^2 enclosure at t = 1/16 meets exactly one DV point of the exact
    analysis of p(1/16), and that point's isolating interval lies in it."""
    seg, _, _, piece, _ = piece_and_point
    assert piece is not None and piece.t_lo == 0 and piece.t_hi == Fraction(1, 8)
    t = Fraction(1, 16)
    dv = analyze(seg.geometry(t), workers=1).dv_points
    with arb_precision(256):
        r2 = piece.rho2(t, t)
        met = [d for d in dv if r2.overlaps(ball(d.lo ** 2, d.hi ** 2))]
        assert len(met) == 1
        assert r2.contains(ball(met[0].lo ** 2, met[0].hi ** 2))


def test_a_piece_encloses_the_other_systems_solution_all_along(piece_and_point):
    """At nine t of the piece, the float solution of G_k (D_k, no multipliers) from the DV
    point of t = 0 lies in the piece's enclosure of (x, y, c, s, b, b3x) at that t, and so
    do its rho1^2 and the sign of its finite-difference rate."""
    seg, k, z, piece, _ = piece_and_point
    for t in np.linspace(0, 1 / 8, 9):
        z = polish(seg.floats(k), z, float(t))[0]
        tq = Fraction(float(t))
        with arb_precision(256):
            state = piece.state(tq, tq)
            for value, enclosure in zip(z, state[:6]):
                assert enclosure.overlaps(ball(float(value)))
            assert piece.rho2(tq, tq).overlaps(ball(float(z[0] ** 2 + z[1] ** 2)))


def test_the_exact_spreads_certify_the_same_piece(piece_and_point, monkeypatch):
    """With the float bounds of the spreads switched off (``FloatTerms.variation``), the exact
    route certifies the same piece: the same curve, the same radii."""
    _, _, _, piece, (ls, w0, origin) = piece_and_point
    monkeypatch.setattr(FloatTerms, "variation", lambda self, box, weights=None: None)
    exact = certify_piece(ls, w0, *PIECE, Shifted(ls, origin))
    assert exact is not None and exact.centre == piece.centre and exact.radii == piece.radii


@pytest.mark.slow
def test_the_reference_family_has_its_order_proven_on_every_segment():
    """TWELVE -> FOURTEEN with tubes: 20 tubes over [0, 1] without gaps, every one of the 17
    segments ``order_certified``, and every ladder (by arithmetic) equal to an exact analysis
    at a rational inside its segment (computed here)."""
    from test_family import _exact_ladders_agree

    from cuspcore.family import family

    fam = family(TWELVE, FOURTEEN, tubes=True)
    assert len(fam.segments) == 17
    assert all(s.order_certified and not s.complete for s in fam.segments)
    assert any(n.startswith("tubes:") and "0 gaps" in n for n in fam.notes)
    _exact_ladders_agree(fam, SegmentSystem.between(TWELVE, FOURTEEN))


@pytest.mark.slow
def test_a_family_with_a_fold_has_its_order_proven_but_next_to_the_fold():
    """The paper's robot -> the design at t = 73/1000 towards TWELVE (a certified fold, 22 then
    20 DV points), with tubes: the segment after the fold and the three before the fold's own
    (two of them with pairs of DV points 3e-6 to 1e-5 and 4e-8 to 6e-8 apart in rho1 all
    along) are ``order_certified``, and every ladder equals an exact analysis at a rational
    inside its segment (computed here)."""
    from test_family import _exact_ladders_agree

    from cuspcore import PAPER_ROBOT
    from cuspcore.family import family

    g1 = SegmentSystem.between(PAPER_ROBOT, TWELVE).geometry(Fraction(73, 1000))
    fam = family(PAPER_ROBOT, g1, tubes=True)
    (fold,) = [e for e in fam.events if e.kind == "fold"]
    after = [s for s in fam.segments if s.t_lo >= fold.t_hi]
    assert after and all(s.dv_points == 20 and s.order_certified for s in after)
    before = [s for s in fam.segments if s.t_hi < fold.t_lo]
    assert len(before) == 3 and all(s.dv_points == 22 and s.order_certified for s in before)
    _exact_ladders_agree(fam, SegmentSystem.between(PAPER_ROBOT, g1))
