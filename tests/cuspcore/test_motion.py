"""cuspcore.motion: certified assembly-mode changing motions around cusps (issue 16,
docs/design.md section 10).

The independent reference: along the certified path, sampled densely, the direct kinematics is
solved with the degree-6 polynomial of ``cuspcore.checks.verify`` (t = tan(a/2), Cramer's rule for
x, y: a route that shares nothing with the Krawczyk boxes), the solution nearest the previous
one is followed, and it must end at the certified end mode, with det J keeping its sign.
"""
import math
from fractions import Fraction

import flint
import numpy as np
import pytest

from cuspcore import PAPER_ROBOT, CertificationError, GeometryError, cusps
from cuspcore import motion as motion_module
from cuspcore.model import POSE, gradient
from cuspcore.model import Coefficients, leg_jacobian, legs
from cuspcore.motion import assembly_modes, follow_path, motion
from cuspcore.motion import loops as motion_loops
from cuspcore.motion import results as motion_results
from cuspcore.arith.exact import to_str
from cuspcore.checks.verify import dk_polynomial

RHO1 = "14.98"


@pytest.fixture(scope="module")
def paper_cusps():
    return cusps(PAPER_ROBOT, RHO1)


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


def independent_end(g, rho1, m, per_edge=250):
    """Follow the nearest DK-sextic solution along the path from the start pose: (end pose,
    signs of det J seen, largest jump relative to the step)."""
    dk = _Sextic(g, rho1)
    X = np.array(list(m.start.pose.values()))
    w = np.array([1 / float(Fraction(rho1))] * 2 + [1.0, 1.0])
    signs = set()
    worst = 0.0
    for p, q in zip(m.path, m.path[1:]):
        for t in np.linspace(0, 1, per_edge + 1)[1:]:
            r2 = float(p[0]) + t * float(q[0] - p[0])
            r3 = float(p[1]) + t * float(q[1] - p[1])
            sols = dk.poses(r2, r3)
            dist = [float(np.linalg.norm((S - X) * w)) for S in sols]
            i = int(np.argmin(dist))
            worst = max(worst, dist[i])
            X = sols[i]
            signs.add(int(np.sign(_detJ(g, X))))
    return X, signs, worst


# -- the paper's robot, every cusp of rho1 = 14.98 ----------------------------------------------

def test_six_cusps_each_give_a_certified_mode_change(paper_motions):
    assert len(paper_motions) == 6
    for k, m in paper_motions.items():
        assert m.certified and m.mode_changed
        assert m.start_mode != m.end_mode
        assert m.path[0] == m.path[-1] and len(m.path) >= 9
        assert all(isinstance(v, Fraction) for pt in m.path for v in pt)
        # the loop is small: inside a quarter of the distance to the other cusps
        c = m.cusp
        for p in m.path:
            assert math.hypot(float(p[0]) - c.rho2, float(p[1]) - c.rho3) < 1.01 * m.radius
        # its first vertex lies in the cusp region: 2 more modes than on the other side
        assert m.crossings == 2
        # consecutive pieces join: the end of one is the start of the next
        for a, b in zip(m.pieces, m.pieces[1:]):
            assert a.b == b.a
        assert m.pieces[0].a == m.path[0] and m.pieces[-1].b == m.path[-1]
        # det J has one sign on every box
        assert all((p.detJ[0] > 0) == (m.detJ_sign > 0) and p.detJ[0] * p.detJ[1] > 0
                   for p in m.pieces)
        # the end box is disjoint from the start box, both inside the first / last piece's box
        assert motion_results.boxes_disjoint(m.start.box, m.end.box)
        assert motion_results.box_inside(m.start.box, m.pieces[0].box)
        assert motion_results.box_inside(m.end.box, m.pieces[-1].box)


def test_the_sextic_along_the_path_finds_the_same_end_mode(paper_motions):
    """The independent route of issue 16: dense sampling, nearest DK solution, same end mode,
    det J never changes sign."""
    for k, m in paper_motions.items():
        end, signs, worst = independent_end(PAPER_ROBOT, RHO1, m)
        assert signs == {m.detJ_sign}, (k, signs)
        ends = [np.array(list(md.tight.pose.values())) for md in m.modes]
        nearest = int(np.argmin([np.abs(e - end).max() for e in ends])) + 1
        assert nearest == m.end_mode != m.start_mode, k
        assert np.abs(end - ends[m.end_mode - 1]).max() < 1e-6


def test_modes_are_all_the_real_solutions(paper_motions):
    """The modes at the start leg lengths: the sextic's real roots are the same poses."""
    for m in paper_motions.values():
        rho2, rho3 = (float(v) for v in m.path[0])
        sextic = _Sextic(PAPER_ROBOT, RHO1).poses(rho2, rho3)
        assert len(sextic) == len(m.modes)
        for md in m.modes:
            X = np.array(list(md.tight.pose.values()))
            assert min(np.abs(S - X).max() for S in sextic) < 1e-8


def test_json_contract(paper_motions, paper_cusps):
    import json
    m = paper_motions[2]
    d = json.loads(json.dumps(m.to_dict()))
    for key in ("geometry", "rho1", "cusp", "path", "start", "end", "pieces", "certified", "modes"):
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
    assert "piece_boxes" in m.to_dict(boxes=True)
    assert "cusp #2" in m.table()


# -- controls ------------------------------------------------------------------------------------

def _circle(c, r, n=8):
    pts = [(Fraction(round(c[0] + r * math.cos(2 * math.pi * k / n), 6)).limit_denominator(10 ** 6),
            Fraction(round(c[1] + r * math.sin(2 * math.pi * k / n), 6)).limit_denominator(10 ** 6))
           for k in range(n)]
    return pts + pts[:1]


def test_a_loop_not_around_a_cusp_returns_to_its_mode(paper_motions):
    """Negative control: a loop of the same size, moved away from the cusp onto the side with
    fewer modes (no singular curve inside), brings every mode back to itself."""
    m = paper_motions[2]
    c = m.cusp
    # the centre: opposite the start vertex, 3 radii from the cusp
    sx, sy = (float(v) for v in m.path[0])
    ux, uy = c.rho2 - sx, c.rho3 - sy
    n = math.hypot(ux, uy)
    centre = (c.rho2 + 3 * m.radius * ux / n, c.rho3 + 3 * m.radius * uy / n)
    path = _circle(centre, m.radius)
    counts = motion_module.real_mode_count(PAPER_ROBOT, RHO1,
                                           motion_loops._sample_path(path, 60))
    assert len(set(counts)) == 1          # the loop meets no singular curve (floats)
    modes = assembly_modes(PAPER_ROBOT, RHO1, *path[0])
    for md in modes:
        t = follow_path(PAPER_ROBOT, RHO1, path, md.index, modes=modes)
        assert t.certified and not t.mode_changed and t.end_mode == t.start_mode == md.index
        end, signs, _ = independent_end(PAPER_ROBOT, RHO1, t, per_edge=100)
        assert len(signs) == 1 and np.abs(end - np.array(list(md.tight.pose.values()))).max() < 1e-6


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
        follow_path(PAPER_ROBOT, RHO1, [("1", "2"), ("1", "3")], 1)


@pytest.fixture(scope="module")
def paper_graph(paper_cusps):
    """Modes at one leg-length point, joined by the loops around cusps 3 and 4."""
    return motion_module.mode_graph(PAPER_ROBOT, RHO1, points=paper_cusps, cusps=[3, 4])


def test_mode_graph_at_one_point(paper_graph):
    g = paper_graph
    at = tuple(float(v) for v in g.at)
    # the modes at the graph's point are the sextic's real solutions there (independent route)
    sextic = _Sextic(PAPER_ROBOT, RHO1).poses(*at)
    assert len(sextic) == len(g.modes) >= 4
    for md in g.modes:
        X = np.array(list(md.tight.pose.values()))
        assert min(np.abs(S - X).max() for S in sextic) < 1e-8
    # every (cusp, mode) pair ends as an edge or a failure with its reason: none dropped
    pairs = {(e.cusp, e.start) for e in g.edges} | {(k, i) for k, i, _ in g.failures}
    assert pairs == {(k, m.index) for k in (3, 4) for m in g.modes}
    assert not {(e.cusp, e.start) for e in g.edges} & {(k, i) for k, i, _ in g.failures}
    changed = [e for e in g.edges if e.start != e.end]
    assert changed, "no mode-changing motion from the graph's point"
    sign = {m.index: m.detJ_sign for m in g.modes}
    for e in g.edges:
        m = e.motion
        assert m.certified and m.path[0] == m.path[-1] == g.at and m.modes == g.modes
        # a motion free of singularities keeps the sign of det J
        assert sign[e.start] == sign[e.end] == m.detJ_sign
    for e in changed:
        # the independent route: the DK sextic followed densely along the edge's whole path
        end, signs, _ = independent_end(PAPER_ROBOT, RHO1, e.motion, per_edge=600)
        assert signs == {sign[e.start]}
        ends = [np.array(list(md.tight.pose.values())) for md in g.modes]
        assert int(np.argmin([np.abs(x - end).max() for x in ends])) + 1 == e.end
    # components: the classes of the mode-changing edges
    comps = g.components()
    assert sorted(i for c in comps for i in c) == [m.index for m in g.modes]
    for e in changed:
        assert any(e.start in c and e.end in c for c in comps)
    d = g.to_dict()
    assert d["at"] == [to_str(v) for v in g.at] and d["components"] == comps
    assert len(d["edges"]) == len(g.edges) and d["certified"] is True
    assert "joined by certified motions" in g.table()


def test_modes_command(capsys):
    import json

    from cuspcore.cli import main
    argv = ["modes", "--robot", "paper", "--rho1", RHO1, "--at", "18.4064,18.1414", "--cusp", "3"]
    assert main([*argv, "--format", "json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["at"] == ["18.4064", "18.1414"] and {e["cusp"] for e in d["edges"]} <= {3}
    assert len(d["edges"]) + len(d["failures"]) == len(d["modes"])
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
