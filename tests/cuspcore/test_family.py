"""Families of designs (issue 14): the parametric DV system, sensitivities, certified events.

References are independent of the code under test: the polynomials of ``PoseEquations`` and
``dv_polynomials`` (exact, flint), finite differences of exact ``analyze`` runs, and the
bisection bracket of the reference family found with exact ``analyze`` (docs/design.md
section 9)."""
from dataclasses import replace
from fractions import Fraction

import flint
import pytest

from cuspcore import PAPER_ROBOT, Geometry, analyze
from cuspcore.analysis.discriminant import dv_polynomials
from cuspcore.family.events import (FoldSystem, _krawczyk, _refined, SwapSystem, certify_fold,
                                    certify_swap)
from cuspcore.family.system import SegmentSystem
from cuspcore.arith.enclosure import FloatTerms
from cuspcore.arith.exact import simplest_between
from cuspcore.family import family, sensitivities

TWELVE = Geometry("24.5", "17.4", "21.7", "10.4", "4", "8", 1)
FOURTEEN = Geometry("24.47", "17.26", "21.73", "10.63", "3.9", "8.02", 1)
# the bisection with exact analyze (docs/design.md section 9): the change lies in this bracket
BRACKET = (Fraction(16449043, 16777216), Fraction(4112261, 4194304))
# a float guess of the swap near t ~ 0.98040 of the reference family, as the tracking gave it
# (x_i, y_i, c_i, s_i, x_j, y_j, c_j, s_j, b, b3x, t): steering only
SWAP_GUESS = [11.14799415, -29.5854586, 0.06170673, 0.99809432, 8.64008511, 30.41271422,
              0.31818945, -0.94802715, 2.49169336, 7.62270145, 0.98040231]

# a fold on the segment from the paper's robot (22 DV points) to TWELVE (20): two DV points
# (a minimum and a maximum of rho1 near 30.58) merge and vanish near t ~ 0.0716890; the float
# guess (x, y, c, s, b, b3x, t) is the midpoint of the two tracked points where the tracking
# stopped (steering only)
FOLD_GUESS = [-1.5865736778604367, 30.54037961039191, -0.6015589156505232, -0.798828436307508,
              15.199681962332043, 12.874652536087112, 0.07168899616353062]


def _fmpq(q: Fraction) -> flint.fmpq:
    return flint.fmpq(q.numerator, q.denominator)


@pytest.mark.parametrize("t", [Fraction(0), Fraction(1), Fraction(1, 3)])
def test_segment_polynomials_are_those_of_the_design(t):
    seg = SegmentSystem.between(TWELVE, FOURTEEN)
    g = {Fraction(0): TWELVE, Fraction(1): FOURTEEN}.get(t) or seg.geometry(t)
    assert seg.geometry(t) == g
    sub = {"t": _fmpq(t), "b3x": _fmpq(g.b3x)}

    def on_design(p):
        d = p.subs(sub).to_dict()
        assert all(m[5] == 0 and m[6] == 0 for m in d)   # no b3x, no t left
        return {tuple(m[:5]): c for m, c in d.items()}

    eq = g.equations
    for mine, theirs in zip((*seg.E, seg.J, *seg.M), (*eq.E, eq.J, *eq.M)):
        assert on_design(mine) == theirs.to_dict()
    for mine, theirs in zip(seg.D, dv_polynomials(g, minors=(0, 1, 2, 3))):
        assert on_design(mine) == theirs.to_dict()
    assert seg.BX.subs(sub).is_zero()
    b = g.equations.ctx.gens()[4]
    assert on_design(seg.B) == (b ** 2 - _fmpq(g.beta)).to_dict()


@pytest.fixture(scope="module")
def paper(paper_analysis):
    a = paper_analysis
    return a, a.dv, sensitivities(PAPER_ROBOT, a)


# A2x in the default run (~15 s), d3 and d2 with the slow ones (~15 s each)
@pytest.mark.parametrize("p", ["A2x", pytest.param("d3", marks=pytest.mark.slow),
                               pytest.param("d2", marks=pytest.mark.slow)])
def test_sensitivities_agree_with_finite_differences_of_exact_analyses(paper, p):
    """d rho1*/dp of every DV point of the paper's robot (all 22, well separated at h)
    against central differences of exact analyses at p +- h, h = 1e-6 p (exact rationals):
    relative agreement 1e-4 (measured: ~1e-11)."""
    a, _, S = paper
    assert len(S) == len(a.dv_points) == 22
    assert all(s.minor is not None for s in S)
    v = getattr(PAPER_ROBOT, p)
    h = v / 10 ** 6
    up = analyze(replace(PAPER_ROBOT, **{p: v + h}), workers=1)
    down = analyze(replace(PAPER_ROBOT, **{p: v - h}), workers=1)
    assert len(up.dv_points) == len(down.dv_points) == 22
    # the certified enclosures (an interval solve over each DV point's msolve box) are tight
    # and agree with the same finite differences
    C = sensitivities(PAPER_ROBOT, a, direction={p: 1}, certified=True)
    for s, c in zip(S, C):
        hi, lo = up.dv_points[s.index], down.dv_points[s.index]
        fd = float(((hi.lo + hi.hi) - (lo.lo + lo.hi)) / (4 * h))
        assert abs(s.gradient[p] - fd) <= 1e-4 * abs(fd), (p, s.index, s.gradient[p], fd)
        e_lo, e_hi = c.enclosure["direction"]
        assert e_hi - e_lo <= 1e-20 * (1 + abs(fd))
        assert abs(float(e_lo) - fd) <= 1e-4 * abs(fd)
        assert abs(float(e_lo) - s.gradient[p]) <= 1e-9 * (1 + abs(fd))   # floats: steering


def test_a_direction_is_the_combination_of_the_partial_derivatives(paper):
    a, dv, S = paper
    D = sensitivities(PAPER_ROBOT, a, dv, direction={"A2x": 2, "d2": -1})
    for s, d in zip(S, D):
        expected = 2 * s.gradient["A2x"] - s.gradient["d2"]
        assert abs(d.gradient["direction"] - expected) <= 1e-7 * (1 + abs(expected))


def test_the_reference_swap_is_certified_inside_the_bisection_bracket():
    seg = SegmentSystem.between(TWELVE, FOURTEEN)
    cert = certify_swap(seg, 0, 0, SWAP_GUESS)
    assert cert is not None and cert.kind == "swap"
    t_lo, t_hi = cert.t
    assert BRACKET[0] < t_lo <= t_hi < BRACKET[1]
    assert t_hi - t_lo < Fraction(1, 10 ** 12)


def test_the_float_and_the_exact_routes_certify_the_same_box(monkeypatch):
    """The reference swap: its Krawczyk test passes with the Jacobian in floats (bounded
    rounding), and with the float route switched off the exact route certifies the same box."""
    seg = SegmentSystem.between(TWELVE, FOURTEEN)
    system = SwapSystem(seg, 0, 0)
    centre, _ = _refined(system, SWAP_GUESS)
    assert _krawczyk(system, centre, Fraction(1, 2 ** 90))[2] is True      # floats
    floats = certify_swap(seg, 0, 0, SWAP_GUESS)
    monkeypatch.setattr(FloatTerms, "enclose", lambda self, box: None)
    exact = certify_swap(SegmentSystem.between(TWELVE, FOURTEEN), 0, 0, SWAP_GUESS)
    assert floats is not None and exact is not None and floats.box == exact.box


def test_a_box_without_an_event_is_refused():
    """Negative controls: the certified centre moved in t (by 2^-40, then 1e-3) holds no
    solution of the swap system, and the Krawczyk test refuses both boxes."""
    seg = SegmentSystem.between(TWELVE, FOURTEEN)
    system = SwapSystem(seg, 0, 0)
    centre, _ = _refined(system, SWAP_GUESS)
    r = Fraction(1, 2 ** 80)
    assert _krawczyk(system, centre, r)                       # the true box passes
    for shift in (Fraction(1, 2 ** 40), Fraction(1, 1000)):
        moved = list(centre)
        moved[-1] += shift
        assert not _krawczyk(system, moved, r)
        assert not _krawczyk(system, moved, shift / 4)        # a wider box, still without it


def _exact_ladders_agree(fam, seg):
    """Every segment's ladder (by arithmetic) equals an exact analysis of the design at a
    rational inside it, computed here."""
    for s in fam.segments:
        # overlapping brackets (t_hi <= t_lo): a point of the overlap, short (an end of a
        # certificate has ~120 bits, more than the pipeline's input takes)
        inside = simplest_between(*sorted((s.t_lo, s.t_hi))) if s.t_lo != s.t_hi else s.sample
        a = analyze(seg.geometry(inside), workers=1)
        assert tuple(iv.cusps for iv in a.intervals) == s.counts, (float(inside), s.counts)


@pytest.mark.slow
def test_the_reference_family_from_twelve_to_fourteen():
    """Issue 14's reference: 12 before the event, 14 after, 20 DV points throughout; the
    certified event lies in the bisection bracket and is a swap; every segment's ladder is
    by arithmetic and equals an exact analysis inside it (computed by the test)."""
    fam = family(TWELVE, FOURTEEN)
    assert fam.notes == [] and {s.counts_by for s in fam.segments} == {"arithmetic"}
    assert set(fam.analyses) == {0, 1}              # two exact analyses: the ends
    assert all(s.dv_points == 20 for s in fam.segments)
    assert not any(s.complete for s in fam.segments)
    change = [e for e in fam.events if e.max_cusps_before != e.max_cusps_after]
    assert len(change) == 1 and len(fam.events) == 16 and all(e.certified for e in fam.events)
    e = change[0]
    assert e.kind == "swap" and e.certified
    assert BRACKET[0] < e.t_lo <= e.t_hi < BRACKET[1]
    assert (e.max_cusps_before, e.max_cusps_after) == (12, 14)
    seg = SegmentSystem.between(TWELVE, FOURTEEN)
    just = Fraction(1, 2 ** 30)
    assert analyze(seg.geometry(simplest_between(e.t_lo - just, e.t_lo)),
                   workers=1).max_cusps == 12
    assert analyze(seg.geometry(simplest_between(e.t_hi, e.t_hi + just)),
                   workers=1).max_cusps == 14
    _exact_ladders_agree(fam, seg)
@pytest.mark.slow
def test_events_come_in_the_order_of_their_enclosures():
    """On the seed line d2 = 4.125 of studies/map_record14.toml two swaps of disjoint pairs lie
    1.3e-4 apart in t (with longer tracking steps their float guesses came in the wrong order
    and the family failed on an empty segment): the events are ordered by their certified
    enclosures, no segment is empty, and the ladder between those two swaps (by arithmetic)
    is the exact analysis there (computed by the test)."""
    g0 = Geometry("24.47", "17.26", "21.73", "10.2", "4.125", "8.02", 1)
    fam = family(g0, replace(g0, d1=Fraction(11)))
    assert fam.notes == [] and {s.counts_by for s in fam.segments} == {"arithmetic"}
    assert all(a.t_hi < b.t_lo for a, b in zip(fam.events, fam.events[1:]))
    assert all(s.t_lo < s.t_hi for s in fam.segments)
    close = [n for n, (a, b) in enumerate(zip(fam.events, fam.events[1:]))
             if b.t_lo - a.t_hi < 2e-4 and not set(a.labels) & set(b.labels)]
    assert close
    between = fam.segments[close[0] + 1]
    seg = SegmentSystem.between(g0, replace(g0, d1=Fraction(11)))
    exact = analyze(seg.geometry(simplest_between(between.t_lo, between.t_hi)), workers=1)
    assert tuple(iv.cusps for iv in exact.intervals) == between.counts


def test_a_fold_is_certified_and_the_dv_points_vanish_across_it():
    """On the segment PAPER_ROBOT -> TWELVE a pair of DV points merges and vanishes: the fold
    system is certified, and exact analyses just outside its enclosure have 22 and 20 DV
    points."""
    seg = SegmentSystem.between(PAPER_ROBOT, TWELVE)
    cert = certify_fold(seg, 0, FOLD_GUESS)
    assert cert is not None and cert.kind == "fold"
    t_lo, t_hi = cert.t
    assert t_hi - t_lo < Fraction(1, 10 ** 12)
    assert Fraction(716889, 10 ** 7) < t_lo < Fraction(716891, 10 ** 7)
    before = simplest_between(t_lo - Fraction(1, 10 ** 9), t_lo)
    after = simplest_between(t_hi, t_hi + Fraction(1, 10 ** 9))
    assert len(analyze(seg.geometry(before), workers=1).dv_points) == 22
    assert len(analyze(seg.geometry(after), workers=1).dv_points) == 20


def test_a_box_without_a_fold_is_refused():
    seg = SegmentSystem.between(PAPER_ROBOT, TWELVE)
    system = FoldSystem(seg, 0)
    centre, _ = _refined(system, FOLD_GUESS)
    r = Fraction(1, 2 ** 90)
    assert _krawczyk(system, centre, r)
    for shift in (Fraction(1, 2 ** 40), Fraction(1, 1000)):
        moved = list(centre)
        moved[-1] += shift
        assert not _krawczyk(system, moved, r)
        assert not _krawczyk(system, moved, shift / 4)


@pytest.mark.slow
def test_a_family_with_a_fold_and_swaps():
    """PAPER_ROBOT -> the design at t = 73/1000 of the segment to TWELVE: 22 DV points, then 20
    after a certified fold (t ~ 0.0716890 of the whole segment), certified swaps, and the
    ladders by arithmetic (the fold removes an adjacent (+2, -2) pair) equal to exact analyses
    inside every segment."""
    g1 = SegmentSystem.between(PAPER_ROBOT, TWELVE).geometry(Fraction(73, 1000))
    fam = family(PAPER_ROBOT, g1)
    assert fam.notes == [] and {s.counts_by for s in fam.segments} == {"arithmetic"}
    folds = [e for e in fam.events if e.kind == "fold"]
    assert len(folds) == 1 and folds[0].certified and len(folds[0].labels) == 2
    f = folds[0]
    assert Fraction(716889, 10 ** 7) < f.t_lo * Fraction(73, 1000) < Fraction(716891, 10 ** 7)
    assert [s.dv_points for s in fam.segments] == \
        [22 if s.t_hi <= f.t_lo else 20 for s in fam.segments]
    assert all(e.certified for e in fam.events)
    _exact_ladders_agree(fam, SegmentSystem.between(PAPER_ROBOT, g1))


@pytest.mark.slow
def test_a_pair_that_lives_inside_the_segment_is_followed_from_its_folds():
    """A line of the 14-cusp design's plane (d2 = 3.75, d1 from 10.2 to 11.0): a pair of DV
    points is born at t ~ 0.6346 with a point tracked back from t = 1, and its other point dies
    at t ~ 0.7415 with a point tracked from t = 0, so neither end's tracking reaches it.  From
    each fold seen from one side, its partner is tracked to its other fold: both folds
    certified as pairs, every ladder by arithmetic (no exact analysis but the ends), each equal
    to an exact analysis inside its segment (computed here), the DV count 18 -> 20 -> 18
    there."""
    g0 = Geometry("24.47", "17.26", "21.73", "10.2", "3.75", "8.02", 1)
    g1 = Geometry("24.47", "17.26", "21.73", "11.0", "3.75", "8.02", 1)
    fam = family(g0, g1)
    assert fam.notes == [] and {s.counts_by for s in fam.segments} == {"arithmetic"}
    assert set(fam.analyses) == {0, 1} and all(e.certified for e in fam.events)
    folds = [e for e in fam.events if e.kind == "fold"]
    assert [len(f.labels) for f in folds] == [2, 2, 2]
    inner = [f for f in folds if 0.6 < float(f.t_lo) < 0.75]
    assert len(inner) == 2 and len(set(inner[0].labels) & set(inner[1].labels)) == 1
    between = [s for s in fam.segments if inner[0].t_hi <= s.t_lo and s.t_hi <= inner[1].t_lo]
    assert between and all(s.dv_points == 20 for s in between)
    _exact_ladders_agree(fam, SegmentSystem.between(g0, g1))


@pytest.mark.slow
def test_a_birth_is_found_from_the_end_and_certified():
    """The same segment backwards: the pair of DV points is born near its end, which the
    tracking from t = 0 cannot see; the two DV points of t = 1 that no forward track reaches
    are tracked back from t = 1 until they merge: the birth, certified by the same fold
    system at the same t* (mirrored), and every ladder by arithmetic (the birth inserts an
    adjacent (+2, -2) pair) equal to an exact analysis inside its segment."""
    seg = SegmentSystem.between(PAPER_ROBOT, TWELVE)
    g0 = seg.geometry(Fraction(73, 1000))
    fam = family(g0, PAPER_ROBOT)
    assert fam.notes == [] and {s.counts_by for s in fam.segments} == {"arithmetic"}
    assert fam.segments[0].dv_points == 20 and fam.segments[-1].dv_points == 22
    folds = [e for e in fam.events if e.kind == "fold"]
    assert len(folds) == 1 and folds[0].certified
    # t on the reversed segment: s = 1 - t' / (73/1000), t' the forward fold's
    t_fwd = (1 - folds[0].t_hi) * Fraction(73, 1000)
    assert Fraction(716889, 10 ** 7) < t_fwd < Fraction(716891, 10 ** 7)
    assert all(e.certified for e in fam.events)
    _exact_ladders_agree(fam, SegmentSystem.between(g0, PAPER_ROBOT))


@pytest.mark.slow
def test_two_one_sided_folds_of_one_pair_give_one_partner():
    """The seed line d1 = 10.8 of the 14-cusp design's plane (d2 from 3.6 to 4.2): a pair of DV
    points is born at t ~ 0.2611 (a point tracked back from t = 1 meets it) and dies at
    t ~ 0.9577 (with a point tracked from t = 0): two one-sided folds of one pair, whose
    partners, searched in one round, are the same DV point.  It is tracked once (a second track
    of it swapped with the first at every step: 299 events, 604 s), no event stands for a DV
    count the tracking does not explain, and the DV count is 2 higher between the two folds
    than outside them.  The death is at a singular point of the cusp curve (its fold
    certificate ``singular``; the pair a maximum below a minimum): every ladder by arithmetic,
    each equal to an exact analysis inside its segment (computed here)."""
    g0 = Geometry("24.47", "17.26", "21.73", "10.8", "3.6", "8.02", 1)
    g1 = Geometry("24.47", "17.26", "21.73", "10.8", "4.2", "8.02", 1)
    fam = family(g0, g1)
    assert len(fam.events) < 60 and all(e.certified for e in fam.events)
    assert fam.notes == [] and {s.counts_by for s in fam.segments} == {"arithmetic"}
    folds = [e for e in fam.events if e.kind == "fold"]
    assert len(folds) == 2 and all(len(f.labels) == 2 for f in folds)
    birth, death = sorted(folds, key=lambda f: f.t_lo)
    assert 0.2610 < float(birth.t_lo) < 0.2612 and 0.9576 < float(death.t_lo) < 0.9578
    assert len(set(birth.labels) & set(death.labels)) == 1
    inside = {s.dv_points for s in fam.segments if birth.t_hi <= s.t_lo and s.t_hi <= death.t_lo}
    outside = {s.dv_points for s in fam.segments if s.t_hi <= birth.t_lo or death.t_hi <= s.t_lo}
    assert len(inside) == len(outside) == 1 and inside.pop() == outside.pop() + 2
    assert death.certificate.singular and not birth.certificate.singular
    _exact_ladders_agree(fam, SegmentSystem.between(g0, g1))


# the death at t ~ 0.9577 on that line, the centre of its certificate (floats: a start)
SINGULAR_FOLD = [9.074261960301857, -24.92827718041641, -0.2952856296629537, 0.955409020741668,
                 2.6459335469448835, 7.570960022688778, 0.9577421924393748]


def test_a_fold_at_a_singular_point_of_the_cusp_curve_is_certified_as_such():
    """Krawczyk proves the fold system's solution there but not the tangent of the cusp curve:
    the certificate says ``singular``.  Independently: the three gradients [dE4; dJ; dM_k] have
    rank 2 there for every minor k (floats: the smallest singular value of the row-normalised
    3 x 4 matrix ~1e-16), and exact analyses just before and after the certified t* differ by
    a pair of DV points, a maximum below a minimum (-2, +2) that dies."""
    import numpy as np
    g0 = Geometry("24.47", "17.26", "21.73", "10.8", "3.6", "8.02", 1)
    g1 = Geometry("24.47", "17.26", "21.73", "10.8", "4.2", "8.02", 1)
    seg = SegmentSystem.between(g0, g1)
    cert = certify_fold(seg, 0, SINGULAR_FOLD)
    assert cert is not None and cert.singular and cert.to_dict()["singular"] is True
    lo, hi = cert.t
    z = [float((a + b) / 2) for a, b in cert.box]
    for k in range(4):
        T = seg.floats(k)(z)[1][:3, :4]
        T = T / np.linalg.norm(T, axis=1)[:, None]
        assert np.linalg.svd(T, compute_uv=False)[-1] < 1e-12
    before = analyze(seg.geometry(simplest_between(lo - Fraction(1, 10 ** 4), lo)), workers=1)
    after = analyze(seg.geometry(simplest_between(hi, hi + Fraction(1, 10 ** 4))), workers=1)
    assert len(before.dv_points) == len(after.dv_points) + 2
    steps = lambda a: [b - c for b, c in zip(a[1:], a)]  # noqa: E731
    cb, ca = [iv.cusps for iv in before.intervals], [iv.cusps for iv in after.intervals]
    i = next(n for n, (x, y) in enumerate(zip(steps(cb), steps(ca))) if x != y)
    assert steps(cb)[i:i + 2] == [-2, 2] and steps(cb)[i + 2:] == steps(ca)[i:]


def test_a_track_back_to_t0_is_cut_where_the_forward_track_of_its_point_stopped():
    """``_cut_at_stopped`` (stand-in tracks, no algebra): a point tracked back from t = 1 that
    reaches t = 0 at the start of a forward track that stopped (collapse) keeps only its states
    after that stop; one that stops before t = 0, or reaches the start of a forward track that
    ran to t = 1, or of none, is left as it is."""
    import numpy as np

    from cuspcore.family.assemble import _cut_at_stopped
    from cuspcore.family.tracking import TrackedPoint

    def point(label, ts, z0, stopped=None):
        zs = [np.array(z0, float) + t * np.ones(5) for t in ts]
        return TrackedPoint(label, 0, list(ts), zs, [1] * len(ts), stopped=stopped)

    ts = [0.0, 0.1, 0.2, 0.3, 0.5, 1.0]
    forward = [point(0, [0.0, 0.1, 0.22], [1, 2, 3, 4, 5], stopped="collapse"),
               point(1, ts, [9, 9, 9, 9, 9])]
    back = point(2, ts, [1, 2, 3, 4, 5])
    _cut_at_stopped(back, forward)
    assert back.ts == [0.3, 0.5, 1.0] and len(back.zs) == len(back.dets) == 3
    assert back.stopped == "collapse" and np.allclose(back.zs[0], np.array([1, 2, 3, 4, 5]) + 0.3)
    for other in (point(3, ts[1:], [1, 2, 3, 4, 5], stopped="fold"),      # stops before t = 0
                  point(4, ts, [9, 9, 9, 9, 9]),                          # the one that ran on
                  point(5, ts, [7, 7, 7, 7, 7])):                         # no forward start
        before = list(other.ts)
        _cut_at_stopped(other, forward)
        assert other.ts == before


@pytest.mark.slow
def test_the_line_through_the_paper_robot_crosses_an_edge_design_without_phantom_swaps():
    """d1 from 15 to 19 at the paper's A2x, A3, d2, d3: at t = 0.2275, d1 = A2x (an edge
    design), three DV points pass through rho1 = 0 and two forward tracks stop there (they
    collapse onto one pose); the two DV points of t = 1 tracked back used to run on to t = 0
    beside them, and their crossings in floats made 249 uncertified swaps (285 events, 275
    segments, 710 s).  Now: the edge design in the notes, fewer than 60 events, and every
    segment's ladder (by exact analyses: events near the designs stay uncertified) equal to an
    exact analysis inside it, computed here; the ladder changes at t ~ 0.0675 (8 -> 10)."""
    g0 = Geometry("15.91", "0", "10", "15", "16.54", "20.84", 1)
    g1 = Geometry("15.91", "0", "10", "19", "16.54", "20.84", 1)
    fam = family(g0, g1)
    assert any("t = 0.2275 is an edge design" in n for n in fam.notes)
    assert len(fam.events) < 60
    assert [s.max_cusps for s in fam.segments][:1] == [8]
    change = next(e for e in fam.events if e.max_cusps_before != e.max_cusps_after)
    assert _between(change, 0.0674, 0.0676) and (change.max_cusps_before,
                                                  change.max_cusps_after) == (8, 10)
    _exact_ladders_agree(fam, SegmentSystem.between(g0, g1))


def _between(e, lo, hi):
    return lo < float(e.t_lo) <= float(e.t_hi) < hi
