"""The paper's robot (Moroz, Rouillier, Chablat, Wenger): Tables 2 and 3 and the stated facts.

Every expected value below is typed in from the paper, never taken from our output."""
import json
import math
from fractions import Fraction

import pytest

from cuspcore import PAPER_ROBOT, analyze, cusps
from cuspcore.cli import main

# Table 3: DV points rho1 > 0 truncated to 3 decimals, and the counts read left to right.
TABLE3_DV = [0.148, 1.655, 1.660, 2.261, 2.975, 9.186, 9.186, 9.257, 9.257, 10.905, 10.905,
             14.579, 14.579, 20.555, 20.562, 26.786, 28.094, 28.107, 28.257, 30.740, 30.779, 30.946]
TABLE3_COUNTS = [0, 2, 4, 2, 4, 6, 8, 6, 8, 6, 8, 6, 8, 6, 8, 6, 8, 10, 8, 6, 8, 6, 4]

# Table 2: rho1 = 14.98, (rho2, rho3, B1x, B1y, alpha_x, alpha_y)
TABLE2 = [(0.845, 3.777, 5.336, -13.997, 0.633, 0.773),
          (13.851, 6.260, -14.963, 0.698, 0.998, -0.045),
          (31.276, 16.178, -6.104, 13.679, -0.543, -0.839),
          (17.988, 26.446, 14.721, -2.769, -0.985, 0.167),
          (30.449, 26.619, -10.363, 10.816, 0.537, 0.843),
          (16.027, 29.566, 14.437, 3.995, 0.999, -0.010)]


@pytest.fixture(scope="module")
def paper(paper_analysis):
    return paper_analysis


def truncate3(v: float) -> float:
    return math.floor(v * 1000) / 1000


def test_table3_dv_points(paper):
    assert len(paper.dv_points) == 22
    assert [truncate3(p.value) for p in paper.dv_points] == TABLE3_DV
    # certified: exact isolating intervals, pairwise disjoint, sorted
    for a, b in zip(paper.dv_points, paper.dv_points[1:]):
        assert a.lo <= a.hi < b.lo <= b.hi


def test_table3_counts(paper):
    assert [iv.cusps for iv in paper.intervals] == TABLE3_COUNTS


def test_closest_pair_is_resolved(paper):
    """The * pair near 14.579 is ~9e-9 apart and the 8-cusp interval between them is real."""
    gaps = [(b.lo - a.hi, i) for i, (a, b) in enumerate(zip(paper.dv_points, paper.dv_points[1:]))]
    gap, i = min(gaps)
    assert truncate3(paper.dv_points[i].value) == 14.579
    assert Fraction(0) < gap < Fraction(1, 10 ** 7)
    assert paper.intervals[i + 1].cusps == 8
    assert paper.intervals[i + 1].contains(paper.intervals[i + 1].sample)


def test_every_interval_solved_directly_agrees():
    """The sampling route (a slice solve in every interval) gives Table 3 on its own."""
    a = analyze(PAPER_ROBOT, method="sample")
    assert [iv.cusps for iv in a.intervals] == TABLE3_COUNTS
    assert all(iv.solved for iv in a.intervals)


def test_ten_cusps(paper):
    assert paper.max_cusps == 10
    ten = [iv for iv in paper.intervals if iv.cusps == 10]
    assert len(ten) == 1
    assert truncate3(ten[0].lo_float) == 28.094 and truncate3(ten[0].hi_float) == 28.107
    assert paper.count_at("28.1") == 10


def test_table2_cusps_at_14_98():
    points = cusps(PAPER_ROBOT, "14.98")
    assert len(points) == 6
    unmatched = list(TABLE2)
    for p in points:
        row = (p.rho2, p.rho3, p.B1x, p.B1y, p.alpha_x, p.alpha_y)
        match = [t for t in unmatched if all(abs(a - b) <= 1e-3 for a, b in zip(row, t))]
        assert len(match) == 1, row
        unmatched.remove(match[0])
        # the exact boxes are tight and the displayed float is their midpoint
        for lo, hi in (p.rho2_box, p.rho3_box, p.B1x_box, p.B1y_box, p.alpha_x_box, p.alpha_y_box):
            assert 0 <= hi - lo < Fraction(1, 10 ** 15)
        assert abs(Fraction(p.rho2) - (p.rho2_box[0] + p.rho2_box[1]) / 2) < Fraction(1, 10 ** 12)
    assert not unmatched


def test_structural_facts():
    from cuspcore.checks.facts import cusp_eliminant, singular_surface
    ps = singular_surface(PAPER_ROBOT, workers=2)
    assert ps.degree_rho == 24
    q = cusp_eliminant(PAPER_ROBOT, workers=2)
    assert q.degree_t1 == 24 and q.irreducible


def test_cli_json_contract(capsys):
    assert main(["analyze", "--robot", "paper", "--format", "json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["geometry"] == {"A2x": "15.91", "A3x": "0", "A3y": "10", "d1": "17.04",
                               "d2": "16.54", "d3": "20.84", "sigma": 1}
    assert [truncate3(v) for v in out["boundaries"]] == TABLE3_DV
    assert len(out["boundaries_exact"]) == 22
    for (lo, hi), v in zip(out["boundaries_exact"], out["boundaries"]):
        assert 0 <= Fraction(hi) - Fraction(lo) < Fraction(1, 10 ** 15)
        assert abs(Fraction(v) - (Fraction(lo) + Fraction(hi)) / 2) < Fraction(1, 10 ** 12)
    assert [iv["cusps"] for iv in out["intervals"]] == TABLE3_COUNTS
    assert out["intervals"][0]["lo"] == 0.0 and out["intervals"][-1]["hi"] is None
    for iv in out["intervals"]:
        s = Fraction(iv["sample"])
        assert iv["lo"] < s and (iv["hi"] is None or s < iv["hi"])
    assert out["max_cusps"] == 10


def test_cli_cusps_json(capsys):
    assert main(["cusps", "--robot", "paper", "--rho1", "14.98", "--format", "json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["rho1"] == "14.98" and len(out["cusps"]) == 6
    assert set(out["cusps"][0]) >= {"rho2", "rho3", "B1x", "B1y", "alpha_x", "alpha_y"}


def test_cli_table_prints_table3(capsys):
    assert main(["analyze", "--robot", "paper"]) == 0
    text = capsys.readouterr().out
    assert "max cusps: 10" in text and "infinity" in text


def test_plots_are_written(tmp_path):
    pytest.importorskip("matplotlib")
    out = tmp_path / "counts.png"
    assert main(["analyze", "--robot", "paper", "--plot", str(out)]) == 0
    assert out.stat().st_size > 10_000
