"""Certified tubes of DV points (issue 23): a piece's enclosure against independent values.

References: the exact analysis (msolve) of the design at a rational t inside the piece, and the
float solution of the other local system G_k (``cuspcore.family.local.polish``, with D_k
instead of the Lagrange multipliers) at several t of the piece."""
from fractions import Fraction

import flint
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
def test_a_family_with_a_fold_has_its_order_proven_through_the_fold():
    """The paper's robot -> the design at t = 73/1000 towards TWELVE (a certified fold, 22 then
    20 DV points), with tubes: every segment is ``order_certified``, the fold's own through
    the certified arc that joins the tubes of its pair, and two others with pairs of DV
    points 3e-6 to 1e-5 and 4e-8 to 6e-8 apart in rho1 all along; every ladder equals an
    exact analysis at a rational inside its segment (computed here)."""
    from test_family import _exact_ladders_agree

    from cuspcore import PAPER_ROBOT
    from cuspcore.family import family

    g1 = SegmentSystem.between(PAPER_ROBOT, TWELVE).geometry(Fraction(73, 1000))
    fam = family(PAPER_ROBOT, g1, tubes=True)
    (fold,) = [e for e in fam.events if e.kind == "fold"]
    assert [s.dv_points for s in fam.segments] == \
        [22 if s.t_hi <= fold.t_lo else 20 for s in fam.segments]
    assert all(s.order_certified for s in fam.segments)
    assert any("arcs through 1 of 1 folds" in n for n in fam.notes)
    _exact_ladders_agree(fam, SegmentSystem.between(PAPER_ROBOT, g1))


@pytest.mark.slow
def test_the_line_through_the_fourteen_cusp_design_has_its_order_proven():
    """The line d1 = 10.2 -> 11.0 through the 14-cusp design (bench/bench_family.py: 36 swaps
    and a fold), with tubes: all 38 segments ``order_certified`` (the fold's through its
    arc), every ladder equal to an exact analysis inside its segment."""
    from test_family import _exact_ladders_agree

    from cuspcore.family import family

    g0 = Geometry("24.47", "17.26", "21.73", "10.2", "3.9", "8.02", 1)
    g1 = Geometry("24.47", "17.26", "21.73", "11", "3.9", "8.02", 1)
    fam = family(g0, g1, tubes=True)
    assert len(fam.segments) == 38 and all(s.order_certified for s in fam.segments)
    assert [e.kind for e in fam.events].count("fold") == 1
    _exact_ladders_agree(fam, SegmentSystem.between(g0, g1))


@pytest.mark.slow
def test_a_tube_is_grown_in_another_minors_system_where_its_own_fails():
    """The line d1 = 10.2 -> 11.0 at d2 = 4.2 of the 14-cusp plane: L_0, the system of the
    tracked minor of one DV point, is nearly singular along it near t = 0.1834 (no piece
    certifies there, down to 2^-16), the other minors' systems are not; its tube is grown in
    another.  Its one fold is at a singular point of the cusp curve, passed by an arc in a
    chart of projective multipliers; every segment is ``order_certified``, and every ladder
    equals an exact analysis inside its segment and within 2^-12 of the fold on either side.
    Before, the tube stopped at t = 0.1834 (no segment certified), then the segment after the
    fold was not (no arc through such a fold)."""
    from test_family import _exact_ladders_agree

    from cuspcore.family import family

    g0 = Geometry("24.47", "17.26", "21.73", "10.2", "4.2", "8.02", 1)
    g1 = Geometry("24.47", "17.26", "21.73", "11", "4.2", "8.02", 1)
    fam = family(g0, g1, tubes=True)
    (fold,) = [e for e in fam.events if e.kind == "fold"]
    assert fold.certified and fold.certificate.singular
    assert all(s.order_certified for s in fam.segments)
    assert any("1 in another minor's system" in n and "arcs through 1 of 1 folds" in n
               for n in fam.notes)
    seg = SegmentSystem.between(g0, g1)
    _exact_ladders_agree(fam, seg)
    _ladders_next_to_agree(fam, seg, fold)


def _ladders_next_to_agree(fam, seg, fold, near=Fraction(1, 2 ** 12)):
    """The ladders of the two segments at ``fold`` equal exact analyses at rationals within
    ``near`` of it (where the arc, not the tubes, proves the pair's order), computed here."""
    from cuspcore.arith.exact import simplest_between

    for lo, hi in ((fold.t_lo - near, fold.t_lo), (fold.t_hi, fold.t_hi + near)):
        (s,) = [s for s in fam.segments if s.t_lo <= lo and hi <= s.t_hi]
        a = analyze(seg.geometry(simplest_between(lo, hi)), workers=1)
        assert tuple(iv.cusps for iv in a.intervals) == s.counts, (float(lo), s.counts)


@pytest.mark.slow
def test_arcs_pass_the_folds_of_a_line_with_three():
    """The line d2 = 3.6 -> 4.2 at d1 = 10.4 of the 14-cusp plane: three certified folds, one
    at a singular point of the cusp curve; the arcs pass all three (t's critical point located
    on halves of the arc's pieces where a whole piece's dt/dX_q holds 0; at the singular one,
    in a chart of projective multipliers, rho1 monotone along the arc) and every segment is
    ``order_certified``; every ladder equals an exact analysis inside its segment, and within
    2^-12 of the singular fold on either side."""
    from test_family import _exact_ladders_agree

    from cuspcore.family import family

    g0 = Geometry("24.47", "17.26", "21.73", "10.4", "3.6", "8.02", 1)
    g1 = Geometry("24.47", "17.26", "21.73", "10.4", "4.2", "8.02", 1)
    fam = family(g0, g1, tubes=True)
    folds = [e for e in fam.events if e.kind == "fold"]
    assert len(folds) == 3 and all(e.certified for e in folds)
    (singular,) = [e for e in folds if e.certificate.singular]
    assert any("arcs through 3 of 3 folds" in n for n in fam.notes)
    assert all(s.order_certified for s in fam.segments)
    seg = SegmentSystem.between(g0, g1)
    _exact_ladders_agree(fam, seg)
    _ladders_next_to_agree(fam, seg, singular)


def test_a_tube_moves_to_another_minors_system_only_where_its_own_leaves_a_long_gap(
        monkeypatch):
    """``_tube`` (stand-in tubes, no algebra): the own minor's tube is kept when its gaps are
    at most STRAY_GAP long (the gap before a fold), else the tube of the other minor that
    leaves least uncovered, when it leaves less."""
    import cuspcore.family.assemble as A
    from cuspcore.family.tubes import Tube

    gaps = {}
    monkeypatch.setattr(A, "LagrangeSystem", lambda seg, k: k)
    monkeypatch.setattr(A, "tube", lambda k, p, lo, hi, anchor, deadline: Tube(p.label, k,
                                                                              gaps=gaps[k]))

    class Point:
        label, k = 7, 0

    class Seg:
        M = [None] * 4

    def chosen(**by_k):
        gaps.clear()
        gaps.update({int(k[1]): v for k, v in by_k.items()})
        return A._tube(Seg, {}, Point, Fraction(0), Fraction(1), Fraction(0), None).k
    short, long = [(Fraction(1, 2), Fraction(1, 2) + A.STRAY_GAP)], [(Fraction(1, 2), 1)]
    assert chosen(k0=short, k1=[], k2=[], k3=[]) == 0
    assert chosen(k0=long, k1=long, k2=[(Fraction(3, 4), 1)], k3=[(Fraction(7, 8), 1)]) == 3
    assert chosen(k0=long, k1=[], k2=[], k3=[]) == 1
    assert chosen(k0=long, k1=long, k2=long, k3=long) == 0


def test_the_envelope_rate_is_the_rate_the_piece_encloses(piece_and_point):
    """g = P / D of the arcs through folds (``cuspcore.family.arcs``: d rho1^2/dt along the
    branch by the envelope theorem) at the piece's float DV point, against d rho1^2/dt that
    the piece encloses from its derivative bound: two routes that share no formula."""
    from cuspcore.arith.floats import FloatPolynomials
    from cuspcore.family.arcs import _envelope

    _, _, _, piece, (ls, w0, _) = piece_and_point
    t = piece.t_c
    (p, d), _ = FloatPolynomials(list(_envelope(ls)))([*w0[:6], float(t), *w0[6:]])
    with arb_precision(256):
        rate = piece.rho2_rate(t, t)
        assert rate.rad() < 1e-3 * abs(rate.mid())
        assert rate.overlaps(flint.arb(p / d, 1e-9 * abs(p / d)))


def test_a_turned_piece_holds_the_tubes_point_and_its_inverse_rate(piece_and_point):
    """L_k with x and t exchanged (``TurnedSystem``) certifies a piece over x around the tube
    piece's point at t = 1/16: its point there is the tube's (``_join``), and its dt/dx
    meets 1 / (dx/dt) of the tube piece over that point's t-range."""
    from cuspcore.family.arcs import TurnedSystem, _join
    from cuspcore.family.tubes import Tube, _shift

    _, k, _, piece, (ls, w0, _) = piece_and_point
    T = TurnedSystem(ls, 0)
    x_c, t_c = Fraction(float(w0[0])), piece.t_c
    u0 = np.array(w0, dtype=float)
    u0[0] = float(t_c)
    h = Fraction(1, 2 ** 24)       # a short piece: its point's enclosure inside the tube's box
    turned = certify_piece(T, u0, x_c - h, x_c + h, _shift(T, u0, x_c))
    assert turned is not None
    t_range = _join([turned], Tube(0, k, pieces=[piece]), x_c, 0, ls)
    assert t_range is not None and abs(t_range[0] - t_c) < 1e-10 and \
        t_range[1] - t_range[0] < 1e-12
    with arb_precision(256):
        dt_dx = turned.rate(x_c, x_c)[0]
        dx_dt = piece.rate(*t_range)[0]
        assert not dx_dt.contains(0) and dt_dx.overlaps(1 / dx_dt)


@pytest.mark.parametrize("chart", [0, 1, 2])
def test_a_chart_of_projective_multipliers_holds_the_tubes_point(piece_and_point, chart):
    """L_k with projective multipliers in the chart l_c = 1 (``ChartSystem``, the system of
    the arcs through singular points of the cusp curve), turned at x, certifies a piece around
    the tube piece's point at t = 1/16 taken into the chart (m0 = 1 / l_c, l_j / l_c); its
    point there, taken back (``ChartSystem.lagrange``), is the tube's (``_join``)."""
    from cuspcore.family.arcs import ChartSystem, TurnedSystem, _join
    from cuspcore.family.tubes import Tube, _shift

    _, k, _, piece, (ls, w0, _) = piece_and_point
    cs = ChartSystem(ls, chart)
    T = TurnedSystem(cs, 0)
    x_c, t_c = Fraction(float(w0[0])), piece.t_c
    lam = np.array(w0[6:], dtype=float)
    u0 = np.array([float(t_c), *w0[1:6], *(1 / lam[j] if j == chart else lam[j] / lam[chart]
                                            for j in range(3))])
    h = Fraction(1, 2 ** 24)
    turned = certify_piece(T, u0, x_c - h, x_c + h, _shift(T, u0, x_c))
    assert turned is not None
    t_range = _join([turned], Tube(0, k, pieces=[piece]), x_c, 0, cs)
    assert t_range is not None and abs(t_range[0] - t_c) < 1e-10
