"""Designs along a segment where legs of length 0 give cusp configurations
(``cuspcore.family.system``): vertex designs (``vertex_designs``: the platform's angle at B_i
equals the base's at A_i modulo pi) and edge designs (``edge_designs``: |B_i B_j| = |A_i A_j|).

References: the cusp curve's own polynomials (J, M_1..M_4 of ``SegmentSystem``), evaluated in
balls at the poses with B_i at A_i and the platform's sides along the base's (or B_i, B_j at
A_i, A_j), the angles and sides computed here, and the exact analysis (msolve) of a design
next to one, whose DV points crowd at the rho1 of those poses (docs/design.md section 9)."""
import math
from fractions import Fraction

import flint
import pytest

from cuspcore import Geometry, analyze
from cuspcore.arith.balls import arb_precision, ball
from cuspcore.arith.exact import simplest_between
from cuspcore.family.system import SegmentSystem, edge_designs, vertex_designs

PAPER_LINE = (Geometry("15.91", "0", "10", "15", "14.5", "20.84", 1),
              Geometry("15.91", "0", "10", "19", "14.5", "20.84", 1))
# d3 from 9 to 10 at the paper's d1, d2: the platform's angle at B2 passes the base's at A2
VERTEX_TWO = (Geometry("15.91", "0", "10", "17.04", "16.54", "9", 1),
              Geometry("15.91", "0", "10", "17.04", "16.54", "10", 1))


def _value(p, point):
    """The polynomial ``p`` of Q[x, y, c, s, b, b3x, t] at balls, term by term."""
    total = flint.arb(0)
    for exps, c in p.to_dict().items():
        term = flint.arb(c)
        for v, e in zip(point, exps):
            term *= v ** e
        total += term
    return total


def _vertex_poses(seg: SegmentSystem, i: int, t: flint.arb):
    """The two poses (x, y, c, s, b, b3x, t) of p(t) with B_i at A_i (i = 2 or 3) and B1 on
    the line A_i A_1 at |B_i B_1| from A_i, on either side: the orientation from B1 -> B_i."""
    A2x, A3x, A3y, d1, d2, d3 = (ball(a) + ball(d) * t for a, d in zip(seg.p0, seg.dp))
    b3x = (d1 ** 2 + d3 ** 2 - d2 ** 2) / (2 * d1)
    b = seg.sigma * (d3 ** 2 - b3x ** 2).sqrt()
    ax, ay = (A2x, flint.arb(0)) if i == 2 else (A3x, A3y)
    side = d1 if i == 2 else d3                                  # |B_i B_1|
    fx, fy = (d1, flint.arb(0)) if i == 2 else (b3x, b)         # B_i - B1, platform frame
    n = (ax ** 2 + ay ** 2).sqrt()
    out = []
    for turn in (1, -1):
        x, y = ax - turn * side * ax / n, ay - turn * side * ay / n
        angle = flint.arb.atan2(ay - y, ax - x) - flint.arb.atan2(fy, fx)
        out.append((x, y, angle.cos(), angle.sin(), b, b3x, t))
    return out


def _angle_gap(seg: SegmentSystem, i: int, t: Fraction) -> flint.arb:
    """The platform's signed angle at B_i less the base's at A_i (i = 2 or 3), in balls: the
    law of cosines and the orientation sigma against atan2 of the base's sides."""
    A2x, A3x, A3y, d1, d2, d3 = (ball(v) for v in seg.design(t))
    A = [(flint.arb(0), flint.arb(0)), (A2x, flint.arb(0)), (A3x, A3y)]
    d = {(0, 1): d1, (1, 2): d2, (0, 2): d3}
    j, k = i % 3, (i + 1) % 3                        # 0-based: the next two vertices
    a, b, c = d[tuple(sorted((i - 1, j)))], d[tuple(sorted((i - 1, k)))], d[tuple(sorted((j, k)))]
    platform = seg.sigma * ((a * a + b * b - c * c) / (2 * a * b)).acos()
    (px, py), (qx, qy), (rx, ry) = A[i - 1], A[j], A[k]
    base = flint.arb.atan2((qx - px) * (ry - py) - (qy - py) * (rx - px),
                           (qx - px) * (rx - px) + (qy - py) * (ry - py))
    return platform - base


def _narrowed(f, lo: Fraction, hi: Fraction) -> tuple:
    """[lo, hi] bisected 160 times on the sign of the ball-valued ``f`` (which must change
    there)."""
    if lo == hi:
        return lo, hi
    f_lo, f_hi = f(lo), f(hi)
    assert (f_lo < 0 < f_hi) or (f_hi < 0 < f_lo)
    for _ in range(160):
        mid = (lo + hi) / 2
        f_mid = f(mid)
        if (f_mid < 0) == (f_lo < 0):
            lo, f_lo = mid, f_mid
        else:
            hi = mid
    return lo, hi


@pytest.mark.parametrize("segment, vertex", [(PAPER_LINE, 3), (VERTEX_TWO, 2)])
def test_at_a_vertex_design_both_poses_lie_on_the_cusp_curve(segment, vertex):
    """At the vertex design found (one, of the expected vertex; the angles, computed here,
    agree inside its enclosure, narrowed by bisection), both poses with B_i at A_i
    and the platform's sides along the base's are points of the cusp curve: E_i, J and every
    M_k vanish there.  A hundredth farther along t the same construction has B_i at A_i too
    (so E_i, J and the M_k, k != i, vanish there as well), but M_i does not: the angle
    condition is what puts the poses on the curve."""
    seg = SegmentSystem.between(*segment)
    (found,) = vertex_designs(seg)
    i, (lo, hi) = found
    assert i == vertex and hi - lo < Fraction(1, 2 ** 50)
    with arb_precision(512):
        # the platform's and the base's angles, computed here, agree inside [lo, hi]
        t_star = ball(*_narrowed(lambda t: _angle_gap(seg, i, t), lo, hi))
        for at, off in zip(_vertex_poses(seg, i, t_star),
                           _vertex_poses(seg, i, t_star + ball(Fraction(1, 100)))):
            scale = abs(_value(seg.M[i - 1], off))
            assert scale > 1e-6
            for p in (seg.E[i - 1], seg.J, *seg.M):
                assert abs(_value(p, at)) < 1e-30 * scale


def test_the_dv_points_of_a_design_next_to_a_vertex_design_crowd_at_its_poses_rho1():
    """On the line d2 = 14.5 of the paper's plane: the vertex design at t ~ 0.742672 (the
    angle at B3), and at a rational within 2^-14 of it the exact DV points: at least two
    within 1e-4 of each rho1 of the two poses, d3 -+ |A1A3| = 10.84 and 30.84; none of the
    designs at the ends has the vertex design's angle, and no other vertex design lies on
    the line."""
    seg = SegmentSystem.between(*PAPER_LINE)
    (found,) = vertex_designs(seg)
    i, (lo, hi) = found
    assert i == 3 and abs(float(lo) - 0.742672) < 1e-6
    near = simplest_between(lo - Fraction(1, 2 ** 14), hi + Fraction(1, 2 ** 14))
    a = analyze(seg.geometry(near), workers=1)
    for rho in (20.84 - 10, 20.84 + 10):
        assert sum(abs(p.value - rho) < 1e-4 for p in a.dv_points) >= 2, rho


def test_no_vertex_design_on_a_segment_away_from_one():
    """The reference family (12 -> 14 cusps) crosses none; in floats, at 1001 designs of it,
    the platform's angle at every vertex (law of cosines) differs from the base's by more
    than 0.05 rad modulo pi (the signed angles: the same orientation of both triangles), and
    every side from the base's by more than 1."""
    g0 = Geometry("24.5", "17.4", "21.7", "10.4", "4", "8", 1)
    g1 = Geometry("24.47", "17.26", "21.73", "10.63", "3.9", "8.02", 1)
    seg = SegmentSystem.between(g0, g1)
    assert vertex_designs(seg) == [] and edge_designs(seg) == []
    for n in range(1001):
        A2x, A3x, A3y, d1, d2, d3 = (float(v) for v in seg.design(Fraction(n, 1000)))
        base = [(0.0, 0.0), (A2x, 0.0), (A3x, A3y)]
        sides = {(0, 1): d1, (1, 2): d2, (0, 2): d3}
        for i in range(3):
            j, k = (i + 1) % 3, (i + 2) % 3
            a, b = sides[tuple(sorted((i, j)))], sides[tuple(sorted((i, k)))]
            c = sides[tuple(sorted((j, k)))]
            platform = math.acos((a * a + b * b - c * c) / (2 * a * b))
            (px, py), (qx, qy), (rx, ry) = base[i], base[j], base[k]
            angle = math.atan2((qx - px) * (ry - py) - (qy - py) * (rx - px),
                               (qx - px) * (rx - px) + (qy - py) * (ry - py))
            gap = (platform - angle) % math.pi
            assert min(gap, math.pi - gap) > 0.05
            assert abs(sides[tuple(sorted((i, j)))] - math.hypot(qx - px, qy - py)) > 1


PAPER_D2 = (Geometry("15.91", "0", "10", "15", "16.54", "20.84", 1),
            Geometry("15.91", "0", "10", "19", "16.54", "20.84", 1))
# d2 from 18 to 19.5 at the paper's d1, d3: d2 passes |A2A3| = 18.79
EDGE_TWO_THREE = (Geometry("15.91", "0", "10", "17.04", "18", "20.84", 1),
                  Geometry("15.91", "0", "10", "17.04", "19.5", "20.84", 1))


@pytest.mark.parametrize("segment, pair, t_star", [
    (PAPER_D2, (1, 2), (15.91 - 15) / 4),                        # d1 = A2x
    (EDGE_TWO_THREE, (2, 3), (math.hypot(15.91, 10) - 18) / 1.5)])
def test_an_edge_design_is_found_and_its_pose_lies_on_the_cusp_curve(segment, pair, t_star):
    """The edge design found where the platform's side B_iB_j has the base's A_iA_j length
    (computed here); at it, the pose with B_i at A_i and B_j at A_j (the platform turned so,
    its orientation sigma) has E_i, E_j, J and every M_k zero (to 1e-40; the enclosure
    narrowed by bisection on the sides computed here)."""
    seg = SegmentSystem.between(*segment)
    (found,) = edge_designs(seg)
    assert found[0] == pair
    lo, hi = found[1]
    assert abs(float(lo) - t_star) < 1e-12 and hi - lo < Fraction(1, 2 ** 50)
    i, j = pair
    def side_gap(t):
        p = [ball(v) for v in seg.design(t)]
        world = [(0, 0), (p[0], 0), (p[1], p[2])]
        (px, py), (qx, qy) = world[i - 1], world[j - 1]
        return p[{(1, 2): 3, (2, 3): 4, (1, 3): 5}[pair]] ** 2 - (qx - px) ** 2 - (qy - py) ** 2

    with arb_precision(512):
        # the side and the base's side, computed here, agree inside [lo, hi]
        t = ball(*_narrowed(side_gap, lo, hi))
        A2x, A3x, A3y, d1, d2, d3 = (ball(a) + ball(d) * t for a, d in zip(seg.p0, seg.dp))
        b3x = (d1 ** 2 + d3 ** 2 - d2 ** 2) / (2 * d1)
        b = seg.sigma * (d3 ** 2 - b3x ** 2).sqrt()
        frame = [(flint.arb(0), flint.arb(0)), (d1, flint.arb(0)), (b3x, b)]    # B1, B2, B3
        world = [(flint.arb(0), flint.arb(0)), (A2x, flint.arb(0)), (A3x, A3y)]
        (fx, fy), (gx, gy) = frame[i - 1], frame[j - 1]
        (px, py), (qx, qy) = world[i - 1], world[j - 1]
        turn = flint.arb.atan2(qy - py, qx - px) - flint.arb.atan2(gy - fy, gx - fx)
        c, s_ = turn.cos(), turn.sin()
        # B1 = B_i - R (frame B_i)
        x, y = px - (c * fx - s_ * fy), py - (s_ * fx + c * fy)
        pose = (x, y, c, s_, b, b3x, t)
        for p in (seg.E[i - 1], seg.E[j - 1], seg.J, *seg.M):
            assert abs(_value(p, pose)) < 1e-40


def test_the_dv_points_next_to_an_edge_design_crowd_at_rho1_zero():
    """On the line d2 = 16.54 of the paper's plane (through the paper's robot), d1 = A2x at
    t = 0.2275: at a rational within 2^-10 of it, three exact DV points lie below rho1 = 0.01
    (their structure shrinks to B1 = A1, B2 = A2 as t -> t*, linearly; 0.012, 0.134 and 0.134
    at t = 0.25)."""
    seg = SegmentSystem.between(*PAPER_D2)
    t_star = Fraction(91, 400)
    near = simplest_between(t_star + Fraction(1, 2 ** 12), t_star + Fraction(1, 2 ** 10))
    a = analyze(seg.geometry(near), workers=1)
    assert sum(p.value < 0.01 for p in a.dv_points) >= 3
