"""cuspcore.motion: certified assembly-mode changing motions around cusps (issues 16 and 25,
docs/design.md section 10).

The independent reference: along the certified path, sampled densely, the direct kinematics is
solved with the degree-6 polynomial of ``cuspcore.checks.verify`` (t = tan(a/2), Cramer's rule for
x, y: a route that shares nothing with the Krawczyk boxes), the solution nearest the previous
one is followed (the step is halved until that solution is unambiguous), and it must end at
the certified end mode, with det J keeping its sign.
"""
import json
import math
from fractions import Fraction

import flint
import numpy as np
import pytest

from cuspcore import PAPER_ROBOT, CertificationError, Geometry, GeometryError, cusps
from cuspcore import motion as motion_module
from cuspcore.arith.balls import arb_precision
from cuspcore.arith.exact import to_str
from cuspcore.arith.krawczyk import inside, krawczyk_affine
from cuspcore.checks.verify import dk_polynomial
from cuspcore.model import POSE, Coefficients, gradient, leg_jacobian, legs
from cuspcore.motion import assembly_modes, follow_path, motion, motions
from cuspcore.motion import loops as motion_loops
from cuspcore.motion import results as motion_results

RHO1 = "14.98"
FOURTEEN = Geometry("24.47", "17.26", "21.73", "10.63", "3.9", "8.02", 1)
SLICES = {"paper": (PAPER_ROBOT, "14.98"), "paper28": (PAPER_ROBOT, "28.10"),
          "fourteen": (FOURTEEN, "95/3")}


@pytest.fixture(scope="module")
def slice_cusps():
    return {name: cusps(g, rho1) for name, (g, rho1) in SLICES.items()}


@pytest.fixture(scope="module")
def paper_cusps(slice_cusps):
    return slice_cusps["paper"]


@pytest.fixture(scope="module")
def paper_motions(paper_cusps):
    return {k: motion(PAPER_ROBOT, RHO1, k, points=paper_cusps)
            for k in range(1, len(paper_cusps) + 1)}


# -- the independent reference: the DK sextic along the path -------------------------------------

class _Sextic:
    """All real assembly modes at (R1, R2, R3) from ``verify.dk_polynomial`` (floats)."""

    def __init__(self, g, rho1):
        b = g.sigma * math.sqrt(float(g.beta))
        self.g, self.b, self.R1 = g, b, float(Fraction(rho1)) ** 2
        self.polys = []
        for rotated in (False, True):
            dk = dk_polynomial(g, rotated)
            terms = [(int(e[0]), float(cf) * b ** int(e[1]) * self.R1 ** int(e[2]), int(e[3]),
                      int(e[4])) for e, cf in dk.P.to_dict().items()]
            self.polys.append((rotated, dk.degree, terms))

    def poses(self, rho2, rho3):
        g, b = self.g, self.b
        R2, R3 = rho2 * rho2, rho3 * rho3
        d1, b3x, A2x, A3x, A3y = (float(v) for v in (g.d1, g.b3x, g.A2x, g.A3x, g.A3y))
        out = []
        for rotated, degree, terms in self.polys:
            co = np.zeros(degree + 1)
            for et, cf, e2, e3 in terms:
                co[et] += cf * R2 ** e2 * R3 ** e3
            for t in np.roots(co[::-1]):
                if abs(t.imag) > 1e-7 * max(1.0, abs(t)):
                    continue
                t = t.real
                if (rotated and abs(t) >= 1) or (not rotated and abs(t) > 1):
                    continue       # cos a >= 0 from the plain sextic, cos a < 0 from the rotated
                sign = -1 if rotated else 1
                c, s = sign * (1 - t * t) / (1 + t * t), sign * 2 * t / (1 + t * t)
                # E2 - E1 and E3 - E1 are linear in (x, y): Cramer's rule
                u2, v2 = d1 * c - A2x, d1 * s
                u3, v3 = b3x * c - b * s - A3x, b3x * s + b * c - A3y
                r2 = R2 - self.R1 - u2 * u2 - v2 * v2
                r3 = R3 - self.R1 - u3 * u3 - v3 * v3
                D = 4 * (u2 * v3 - u3 * v2)
                x = (r2 * 2 * v3 - r3 * 2 * v2) / D
                y = (2 * u2 * r3 - 2 * u3 * r2) / D
                out.append(np.array([x, y, c, s]))
        return out


def _detJ(g, X):
    return float(np.linalg.det(np.array(leg_jacobian(X, Coefficients.of(g, float)),
                                        dtype=float)))


def independent_end(g, rho1, m, per_edge=40, depth=24):
    """Follow the nearest DK-sextic solution along the path from the start pose, halving a
    step until the nearest solution is at most a quarter as far as the second: (end pose,
    signs of det J seen).  Raises AssertionError when the followed pose disappears (no real
    solution stays unambiguous: the path meets the singular curve for it)."""
    dk = _Sextic(g, rho1)
    w = np.array([1 / float(Fraction(rho1))] * 2 + [1.0, 1.0])
    signs = set()

    def go(X, p, q, t0, t1, level):
        r2 = float(p[0]) + t1 * float(q[0] - p[0])
        r3 = float(p[1]) + t1 * float(q[1] - p[1])
        sols = dk.poses(r2, r3)
        dist = sorted((float(np.linalg.norm((S - X) * w)), i) for i, S in enumerate(sols))
        if not dist or (len(dist) > 1 and dist[0][0] > 0.25 * dist[1][0]):
            assert level < depth, f"the followed pose is lost near (rho2, rho3) = ({r2}, {r3})"
            mid = (t0 + t1) / 2
            return go(go(X, p, q, t0, mid, level + 1), p, q, mid, t1, level + 1)
        X = sols[dist[0][1]]
        signs.add(int(np.sign(_detJ(g, X))))
        return X

    X = np.array(list(m.start.pose.values()))
    for p, q in zip(m.path, m.path[1:]):
        ts = np.linspace(0, 1, per_edge + 1)
        for t0, t1 in zip(ts, ts[1:]):
            X = go(X, p, q, t0, t1, 0)
    return X, signs


def check_independently(g, rho1, m):
    """The sextic route ends at the certified end mode, det J keeping the motion's sign."""
    end, signs = independent_end(g, rho1, m)
    assert signs == {m.detJ_sign}
    modes = m.end_modes if m.end_modes is not None else m.modes
    ends = [np.array(list(md.tight.pose.values())) for md in modes]
    assert int(np.argmin([np.abs(e - end).max() for e in ends])) + 1 == m.end_mode
    assert np.abs(end - ends[m.end_mode - 1]).max() < 1e-6


def check_structure(g, rho1, m, points):
    """What a certified motion around a cusp claims, re-checked: a closed rational path that
    winds once around its cusp alone (exact), starts inside the cusp region (msolve: two modes
    more at its first vertex than at its farthest vertex behind the cusp), pieces joined end to
    end with one sign of det J, the start and end tight boxes disjoint and inside the first and
    last parallelepipeds."""
    assert m.certified and m.mode_changed and m.start_mode != m.end_mode
    assert m.path[0] == m.path[-1] and len(m.path) >= 4
    assert all(isinstance(v, Fraction) for pt in m.path for v in pt)
    for i, q in enumerate(points, 1):
        w = motion_loops.winding(m.path, (q.rho2_box, q.rho3_box))
        assert (abs(w) == 1) if i == m.cusp_index else (w == 0), (i, w)
    behind = max(m.path, key=lambda p: math.hypot(float(p[0]) - m.cusp.rho2,
                                                   float(p[1]) - m.cusp.rho3))
    assert len(assembly_modes(g, rho1, *behind)) == len(m.modes) - 2
    for a, b in zip(m.pieces, m.pieces[1:]):
        assert a.b == b.a
    assert m.pieces[0].a == m.path[0] and m.pieces[-1].b == m.path[-1]
    assert all((p.detJ[0] > 0) == (m.detJ_sign > 0) and p.detJ[0] * p.detJ[1] > 0
               for p in m.pieces)
    half = Fraction(1, 2)
    assert motion_results.boxes_disjoint(m.start.box, m.end.box)
    assert motion_results.frame_holds(m.pieces[0].frame, m.start.box, -half)
    assert motion_results.frame_holds(m.pieces[-1].frame, m.end.box, half)
    # the singular frame: the boxes are thin across the pose's motion, not cubes
    assert any(p.frame.axes != tuple(tuple(int(i == j) for j in range(4)) for i in range(4))
               for p in m.pieces)


# -- the paper's robot, every cusp of rho1 = 14.98 ----------------------------------------------

def test_six_cusps_each_give_a_certified_mode_change(paper_motions, paper_cusps):
    assert len(paper_motions) == 6
    for m in paper_motions.values():
        check_structure(PAPER_ROBOT, RHO1, m, paper_cusps)
        assert m.crossings == 2 and 0 < m.region_width < math.pi


def test_the_sextic_along_the_path_finds_the_same_end_mode(paper_motions):
    """The independent route of issue 16: dense sampling, nearest DK solution, same end mode,
    det J never changes sign."""
    for m in paper_motions.values():
        check_independently(PAPER_ROBOT, RHO1, m)


def test_modes_are_all_the_real_solutions(paper_motions):
    """The modes at the start leg lengths: the sextic's real roots are the same poses."""
    for m in paper_motions.values():
        rho2, rho3 = (float(v) for v in m.path[0])
        sextic = _Sextic(PAPER_ROBOT, RHO1).poses(rho2, rho3)
        assert len(sextic) == len(m.modes)
        for md in m.modes:
            X = np.array(list(md.tight.pose.values()))
            assert min(np.abs(S - X).max() for S in sextic) < 1e-8
            # the certified sign of det J is the sign at the sextic's pose
            assert md.detJ_sign == np.sign(_detJ(PAPER_ROBOT, X))


# -- flat and clustered cusps: a sample here, every cusp in the slow suite ----------------------

FAST_SAMPLE = [("paper28", 1), ("paper28", 8), ("fourteen", 6)]


@pytest.mark.parametrize("name, k", FAST_SAMPLE)
def test_flat_and_clustered_cusps_are_certified(slice_cusps, name, k):
    """28.10 cusp 1 (flat: condition ~1e7 at the old loop's start, next to the slice's
    boundary), cusp 8 (0.013 from cusp 9, its region 1e-3 rad wide), the 14-cusp design's cusp 6
    (0.019 from cusp 5): certified, and re-followed by the sextic."""
    g, rho1 = SLICES[name]
    m = motion(g, rho1, k, points=slice_cusps[name])
    check_structure(g, rho1, m, slice_cusps[name])
    check_independently(g, rho1, m)


@pytest.mark.slow
@pytest.mark.parametrize("name, count", [("paper", 6), ("paper28", 10), ("fourteen", 14)])
def test_every_cusp_of_the_three_slices(slice_cusps, name, count):
    g, rho1 = SLICES[name]
    points = slice_cusps[name]
    assert len(points) == count
    found = motions(g, rho1, points=points)
    assert [m.cusp_index for m in found] == list(range(1, count + 1))
    for m in found:
        assert m.certified, m.reason
        check_structure(g, rho1, m, points)
        check_independently(g, rho1, m)


# -- the parallelepiped test ---------------------------------------------------------------------

def test_krawczyk_affine_proves_a_thin_tilted_box():
    """A linear system A x = b with A of condition ~4e8: in the frame of A's singular vectors a
    box 2e-6 long and 2e-12 thin about the float solution is proven to hold the solution, which
    (exact, by Fractions) lies in it; moved along its long axis off the solution, it is not."""
    A = np.array([[1.0, 1.0], [1.0, 1.0 + 1e-8]])
    b = np.array([2.0, 2.0 + 3e-8])
    V = np.linalg.svd(A)[2].T                # columns: the strong, then the weak direction
    x = np.linalg.solve(A, b)
    Aq, bq = [[Fraction(v) for v in row] for row in A], [Fraction(v) for v in b]
    det = Aq[0][0] * Aq[1][1] - Aq[0][1] * Aq[1][0]
    exact = np.array([float((bq[0] * Aq[1][1] - Aq[0][1] * bq[1]) / det),
                      float((Aq[0][0] * bq[1] - bq[0] * Aq[1][0]) / det)])
    half = (1e-12, 1e-6)

    def proven(centre):
        with arb_precision(128):
            Va = flint.arb_mat([[flint.arb(v) for v in row] for row in V])
            Aa = flint.arb_mat([[flint.arb(v) for v in row] for row in A])
            F = Aa * flint.arb_mat([[flint.arb(v)] for v in centre])
            F = [F[i, 0] - flint.arb(b[i]) for i in range(2)]
            K, _ = krawczyk_affine(F, Aa * Va, [], [flint.arb(0, h) for h in half])
            return inside(K, [-h for h in half], half)
    assert proven(x)
    u = np.linalg.solve(V, exact - x)
    assert all(abs(ui) < h for ui, h in zip(u, half))
    assert not proven(x + 3e-6 * V[:, 1])


def test_the_singular_frame_certifies_where_axis_boxes_need_tiny_pieces(slice_cusps):
    """The flat cusp 1 at 28.10: along the same loop, the axis-box way (frame="axes") needs many
    times the pieces of the singular frame (capped here: refused beyond the cap)."""
    points = slice_cusps["paper28"]
    m = motion(PAPER_ROBOT, "28.10", 1, points=points)
    cap = 5 * len(m.pieces)
    with pytest.raises(CertificationError, match="pieces"):
        follow_path(PAPER_ROBOT, "28.10", m.path, m.start_mode, modes=m.modes, frame="axes",
                    max_pieces=cap)


# -- controls ------------------------------------------------------------------------------------

def test_a_loop_that_would_cross_another_branch_is_refused(slice_cusps):
    """Negative control: around cusp 9 at 28.10, the slice's boundary fold (where the last two
    modes vanish) passes 2e-5 from the cusp; a loop 0.00357 deep crosses it (the float count
    changes 4 times along it): refused with the reason, never a motion.  The sextic confirms
    that every mode at the loop's start is lost on the way around (it meets the singular
    curve); the default loop (shallower, crossed by the cusp's own branches only) is certified."""
    g, rho1 = SLICES["paper28"]
    points = slice_cusps["paper28"]
    with pytest.raises(CertificationError) as refused:
        motion(g, rho1, 9, points=points, radius=0.00357)
    why = str(refused.value)
    assert "changes 4 times along the loop" in why and "cannot be certified" in why
    loop = motion_loops.loop_around(g, rho1, points, 9, radius=0.00357)
    modes = assembly_modes(g, rho1, *loop.path[0])
    for md in modes:
        fake = motion_results.Motion(g, Fraction(rho1), loop.path, md.tight, md.tight, modes,
                                     md.index, md.index, (), md.detJ_sign, False)
        with pytest.raises(AssertionError, match="lost"):
            independent_end(g, rho1, fake)
    assert motion(g, rho1, 9, points=points).certified


def test_a_loop_around_two_cusps_is_refused(slice_cusps):
    """A loop that would reach past the neighbour (cusp 9 is 0.013 from cusp 8, whose branches
    end there) is refused, with the reason."""
    with pytest.raises(CertificationError, match="reach"):
        motion(PAPER_ROBOT, "28.10", 8, points=slice_cusps["paper28"], radius=0.02)


def test_a_loop_not_around_a_cusp_returns_to_its_mode(paper_motions):
    """Negative control: a loop of the same size, moved away from the cusp behind it (no
    singular curve inside), brings every mode back to itself."""
    m = paper_motions[2]
    c = np.array([m.cusp.rho2, m.cusp.rho3])
    start = np.array([float(v) for v in m.path[0]])
    away = c - 3 * (start - c)
    path = [(Fraction(round(float(x), 6)).limit_denominator(10 ** 6),
             Fraction(round(float(y), 6)).limit_denominator(10 ** 6))
            for x, y in (away + np.array([float(p[0]), float(p[1])]) - c for p in m.path[:-1])]
    path = path + path[:1]
    counts = motion_module.real_mode_count(PAPER_ROBOT, RHO1, motion_loops._sample_path(path, 60))
    assert len(set(counts)) == 1          # the loop meets no singular curve (floats)
    modes = assembly_modes(PAPER_ROBOT, RHO1, *path[0])
    for md in modes:
        t = follow_path(PAPER_ROBOT, RHO1, path, md.index, modes=modes)
        assert t.certified and not t.mode_changed and t.end_mode == t.start_mode == md.index
        check_independently(PAPER_ROBOT, RHO1, t)


def test_a_path_through_the_singular_curve_is_refused(paper_motions):
    """The middle local mode meets a fold on the first edge of the loop: refused, and the
    message names the piece."""
    m = paper_motions[2]
    cusp_pose = np.array([m.cusp.B1x, m.cusp.B1y, m.cusp.alpha_x, m.cusp.alpha_y])
    w = np.array([1 / 14.98, 1 / 14.98, 1, 1])
    local = sorted(m.modes, key=lambda md: np.linalg.norm(
        (np.array(list(md.tight.pose.values())) - cusp_pose) * w))[:3]
    middle = [md for md in local if [x.detJ_sign for x in local].count(md.detJ_sign) == 1]
    assert len(middle) == 1
    with pytest.raises(CertificationError, match=r"piece \d+ \(edge 1, .*cannot be certified"):
        follow_path(PAPER_ROBOT, RHO1, m.path, middle[0].index, modes=m.modes)
    # the other outer mode, in the same direction, also meets a fold
    other = [md for md in local if md is not middle[0] and md.index != m.start_mode]
    with pytest.raises(CertificationError, match="cannot be certified"):
        follow_path(PAPER_ROBOT, RHO1, m.path, other[0].index, modes=m.modes)


def test_reversed_and_joined_motions(paper_motions):
    """A motion read backwards is the certified motion back (the sextic agrees), and a motion
    followed by its reverse returns to its start mode."""
    m = paper_motions[3]
    back = m.reversed()
    assert back.start_mode == m.end_mode and back.end_mode == m.start_mode
    assert back.path == m.path[::-1] and len(back.pieces) == len(m.pieces)
    check_independently(PAPER_ROBOT, RHO1, back)
    there_and_back = m.then(back)
    assert there_and_back.end_mode == m.start_mode and not there_and_back.mode_changed
    with pytest.raises(ValueError):
        m.then(m)


def test_the_written_out_equations_are_the_models(paper_cusps):
    """The equations written once (``model.legs``, ``leg_jacobian``) evaluated on rationals, as
    the motions evaluate them on balls, equal the exact polynomials PoseEquations.E and their
    gradients at rational points."""
    g = PAPER_ROBOT
    eq = g.equations
    points = (([Fraction(3, 7), Fraction(-11, 5), Fraction(1, 3), Fraction(5, 4)], Fraction(9, 2)),
              ([Fraction(-2), Fraction(17, 3), Fraction(-3, 5), Fraction(2, 9)], Fraction(-7, 3)))
    for X, b in points:
        k = Coefficients.of(g, Fraction, b)
        F, J = legs(X, k), leg_jacobian(X, k)
        vals = [flint.fmpq(q.numerator, q.denominator) for q in (*X, b)]
        for i in range(4):
            assert Fraction(str(eq.E[i](*vals))) == F[i]
            for j, dp in enumerate(gradient(eq.E[i])):
                assert Fraction(str(dp(*vals))) == J[i][j]


def test_bad_input_is_refused(paper_cusps):
    with pytest.raises(GeometryError, match="cusp"):
        motion(PAPER_ROBOT, RHO1, 7, points=paper_cusps)
    with pytest.raises(GeometryError, match="cusp"):
        motion(PAPER_ROBOT, RHO1, 0, points=paper_cusps)
    with pytest.raises(GeometryError, match="path"):
        follow_path(PAPER_ROBOT, RHO1, [("1", "2"), ("1", "2")], 1)
    with pytest.raises(GeometryError, match="frame"):
        follow_path(PAPER_ROBOT, RHO1, [("1", "2"), ("1", "3")], 1, frame="cube")


# -- outputs -------------------------------------------------------------------------------------

def test_json_contract(paper_motions, paper_cusps):
    m = paper_motions[2]
    d = json.loads(json.dumps(m.to_dict()))
    for key in ("geometry", "rho1", "cusp", "path", "start", "end", "pieces", "certified",
                "modes", "radius", "region_width", "proven"):
        assert key in d
    assert d["cusp"]["index"] == 2
    assert abs(d["cusp"]["rho2"] - paper_cusps[1].rho2) < 1e-12
    assert d["path"][0] == d["path"][-1] and all(isinstance(v, str) for p in d["path"] for v in p)
    assert [Fraction(a) for a in d["path"][0]] == list(m.path[0])
    for end in ("start", "end"):
        assert set(POSE) <= set(d[end]) and set(d[end]["box"]) == set(POSE)
        for v in POSE:
            lo, hi = (Fraction(s) for s in d[end]["box"][v])
            assert lo <= Fraction(d[end][v]) <= hi or abs(float(lo) - d[end][v]) < 1e-15
    assert d["pieces"] == len(m.pieces) and d["certified"] is True
    assert d["modes"]["start"] == m.start_mode and d["modes"]["end"] == m.end_mode
    assert d["modes"]["count"] == len(d["modes"]["list"]) == len(m.modes)
    assert "winds once around cusp #2" in d["proven"]
    boxes = m.to_dict(boxes=True)["piece_boxes"]
    frame = motion_results.Frame(*(tuple(Fraction(v) for v in boxes[0]["frame"][k])
                                   for k in ("centre",)),
                                 tuple(tuple(Fraction(v) for v in row)
                                       for row in boxes[0]["frame"]["axes"]),
                                 *(tuple(Fraction(v) for v in boxes[0]["frame"][k])
                                   for k in ("lo", "hi", "drift", "bend")))
    assert frame == m.pieces[0].frame                  # the frames are written exactly
    assert "cusp #2" in m.table()


def test_motion_all_command(capsys, monkeypatch, paper_motions, paper_cusps):
    """`cuspcore motion --all`: one JSON list (or table) with every cusp, exit 0 when all are
    certified; a refused cusp is listed with its reason and the status is 3."""
    import cuspcore.cli
    import cuspcore.motion
    from cuspcore.cli import main
    found = tuple(paper_motions[k] for k in sorted(paper_motions))
    monkeypatch.setattr(cuspcore.cli, "cusps", lambda *a, **k: paper_cusps)
    monkeypatch.setattr(cuspcore.motion, "motions", lambda *a, **k: found)
    argv = ["motion", "--robot", "paper", "--rho1", RHO1, "--all"]
    assert main([*argv, "--format", "json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert [x["cusp"]["index"] for x in d] == [1, 2, 3, 4, 5, 6]
    assert all(x["certified"] for x in d)
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "certified 6 of 6" in out and out.count(" yes ") == 6
    refused = motion_results.Refusal(PAPER_ROBOT, Fraction(RHO1), 2, paper_cusps[1],
                                     "a reason")
    monkeypatch.setattr(cuspcore.motion, "motions",
                        lambda *a, **k: (found[0], refused) + found[2:])
    assert main([*argv, "--format", "json"]) == 3
    captured = capsys.readouterr()
    d = json.loads(captured.out)
    assert d[1] == {**d[1], "certified": False, "reason": "a reason"}
    assert "cusp(s) #2" in captured.err
    with pytest.raises(SystemExit) as stop:
        main(["motion", "--robot", "paper", "--rho1", RHO1, "--all", "--cusp", "1"])
    assert stop.value.code == 2
    capsys.readouterr()
    assert main([*argv, "--plot", "m.png"]) == 2
    assert "--plot" in capsys.readouterr().err
    monkeypatch.setattr(cuspcore.cli, "cusps", lambda *a, **k: ())
    assert main(argv) == 2                      # a slice without cusps, as with --cusp K
    assert "has no cusps" in capsys.readouterr().err


def test_motions_table_lists_every_cusp(paper_motions, paper_cusps):
    refused = motion_results.Refusal(PAPER_ROBOT, Fraction(RHO1), 2, paper_cusps[1], "why not")
    table = motion_results.motions_table((paper_motions[1], refused, paper_motions[3]))
    assert "certified 2 of 3" in table and "why not" in table and table.count(" NO ") == 1


# -- mode graphs ---------------------------------------------------------------------------------

def check_graph(g, rho1, graph, cusps_used):
    """Every (cusp, mode) pair ends as an edge or a failure with its reason: none dropped;
    edges keep the sign of det J; the mode-changing edges are re-followed by the sextic; every
    pair of modes is said joined, apart or open."""
    pairs = {(e.cusp, e.start) for e in graph.edges} | {(k, i) for k, i, _ in graph.failures
                                                         if i is not None}
    loops_refused = {k for k, i, _ in graph.failures if i is None}
    assert pairs | {(k, m.index) for k in loops_refused for m in graph.modes} == \
        {(k, m.index) for k in cusps_used for m in graph.modes}
    sign = {m.index: m.detJ_sign for m in graph.modes}
    for e in graph.edges:
        m = e.motion
        assert m.certified and m.path[0] == m.path[-1] == graph.at and m.modes == graph.modes
        assert sign[e.start] == sign[e.end] == m.detJ_sign
    for e in graph.edges:
        if e.start != e.end:
            check_independently(g, rho1, e.motion)
    comps = graph.components()
    assert sorted(i for c in comps for i in c) == [m.index for m in graph.modes]
    pairs = graph.pairs()
    assert len(pairs) == len(graph.modes) * (len(graph.modes) - 1) // 2
    for p in pairs:
        assert p.joined == any(p.a in c and p.b in c for c in comps)
        assert p.apart == (not p.joined and sign[p.a] != sign[p.b])
    return pairs


@pytest.fixture(scope="module")
def paper_graph(paper_cusps):
    """Modes at one leg-length point, joined by the loops around cusps 2 and 3."""
    return motion_module.mode_graph(PAPER_ROBOT, RHO1, points=paper_cusps, cusps=[2, 3])


def test_mode_graph_at_one_point(paper_graph):
    g = paper_graph
    at = tuple(float(v) for v in g.at)
    # the modes at the graph's point are the sextic's real solutions there (independent route)
    sextic = _Sextic(PAPER_ROBOT, RHO1).poses(*at)
    assert len(sextic) == len(g.modes) >= 4
    for md in g.modes:
        X = np.array(list(md.tight.pose.values()))
        assert min(np.abs(S - X).max() for S in sextic) < 1e-8
    check_graph(PAPER_ROBOT, RHO1, g, (2, 3))
    # the planned approaches bring a pair of modes into each cusp region as its outer modes
    for k in (2, 3):
        assert any(e.cusp == k and e.start != e.end for e in g.edges), k
    d = g.to_dict()
    assert d["at"] == [to_str(v) for v in g.at] and d["components"] == g.components()
    assert len(d["edges"]) == len(g.edges) and d["certified"] is True
    assert len(d["pairs"]) == len(g.pairs())
    assert "joined by certified motions" in g.table() and "pairs of modes" in g.table()


@pytest.mark.slow
@pytest.mark.parametrize("name", ["paper", "paper28", "fourteen"])
def test_mode_graphs_of_the_three_slices(slice_cusps, name):
    """Every pair of modes at the graph's point is proven joined or proven apart."""
    g, rho1 = SLICES[name]
    graph = motion_module.mode_graph(g, rho1, points=slice_cusps[name])
    pairs = check_graph(g, rho1, graph, range(1, len(slice_cusps[name]) + 1))
    assert all(p.joined or p.apart for p in pairs), [p for p in pairs if not (p.joined or p.apart)]


def test_modes_command(capsys):
    from cuspcore.cli import main
    argv = ["modes", "--robot", "paper", "--rho1", RHO1, "--at", "18.4064,18.1414", "--cusp", "3"]
    assert main([*argv, "--format", "json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["at"] == ["18.4064", "18.1414"] and {e["cusp"] for e in d["edges"]} <= {3}
    assert len(d["edges"]) + len(d["failures"]) == len(d["modes"])
    assert any(e["mode_changed"] for e in d["edges"])
    with pytest.raises(SystemExit) as exit_:
        main(["modes", "--robot", "paper", "--rho1", RHO1, "--at", "18.4"])
    assert exit_.value.code == 2
    assert "RHO2,RHO3" in capsys.readouterr().err


def test_mode_graph_refuses_bad_cusps(paper_cusps):
    with pytest.raises(GeometryError, match="cusps"):
        motion_module.mode_graph(PAPER_ROBOT, RHO1, points=paper_cusps, cusps=[7])


# -- figures ---------------------------------------------------------------------------------------

def test_figures_and_animation(paper_motions, paper_cusps, tmp_path):
    pytest.importorskip("PIL")
    from cuspcore.display.motion_plots import animate_motion, plot_motion_slice, plot_workspace
    m = paper_motions[2]
    ax = plot_motion_slice(m, points=paper_cusps)
    gids = {a.get_gid() for a in ax.get_lines()}
    assert {"motion-path", "motion-start", "singular-curve", "cusps"} <= gids
    ax.figure.savefig(tmp_path / "slice.png", dpi=60)
    ax = plot_workspace(m, frames=6)
    gids = {a.get_gid() for a in [*ax.get_lines(), *ax.patches]}
    assert {"base", "legs-start", "legs-end", "platform", "platform-start", "platform-end"} <= gids
    ax.figure.savefig(tmp_path / "ws.svg")
    out = animate_motion(m, tmp_path / "motion.gif", frames=8, dpi=50)
    from PIL import Image
    with Image.open(out) as im:
        assert im.format == "GIF" and im.n_frames == 8
