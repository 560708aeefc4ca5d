"""cuspcore.checks.proof (Krawczyk certificates, no msolve in the proof) and explore records."""
from dataclasses import replace
from fractions import Fraction

import pytest

import explore
from cuspcore import PAPER_ROBOT, CertificationError, Geometry, cusps
from cuspcore.checks.proof import prove_cusps
from explore.reports.records import find_records

# docs/design.md sections 6 and 8
TABLE_2 = [(0.845, 3.777), (13.851, 6.260), (31.276, 16.178), (17.988, 26.446),
           (30.449, 26.619), (16.027, 29.566)]
TWELVE = Geometry("24.5", "17.4", "21.7", "10.4", "4", "8")        # 12 on ]31.0905, 31.1192[


def test_paper_slices_are_proven():
    p = prove_cusps(PAPER_ROBOT, "14.98")
    assert p.count == 6
    got = sorted((float(sum(c.rho2) / 2), float(sum(c.rho3) / 2)) for c in p.certificates)
    for (r2, r3), (e2, e3) in zip(got, sorted(TABLE_2)):
        assert abs(r2 - e2) < 1e-3 and abs(r3 - e3) < 1e-3
    assert prove_cusps(PAPER_ROBOT, "28.1").count == 10          # the paper's 10 cusps


def test_the_twelve_cusp_design_is_proven_inside_its_interval():
    assert prove_cusps(TWELVE, "31.1").count == 12


def test_the_fourteen_cusp_record_holds_by_two_independent_routes():
    """The record found by `explore search` (2026-12-13): 14 cusps on ]3.5333, 3.7080[.  At
    rho1 = 11/3 both routes that do not use the pipeline's DV find them: Krawczyk boxes
    (interval arithmetic only) and a direct certified solve of the full 9-equation system."""
    from cuspcore.checks.verify import direct_count
    g = Geometry("9.414", "14.77", "15.182", "10.478", "10.133", "18.829", sigma=-1)
    assert prove_cusps(g, "11/3").count == 14
    assert direct_count(g, Fraction(11, 3)) == 14


def test_the_sixteen_cusp_design_holds_by_two_independent_routes():
    """The first 16-cusp slice known, found by the ladder strategy (studies/hunt16_scaled.toml,
    2026-12-18): 16 cusps on ]16.87583966, 16.87584376[.  At rho1 = 12505/741 inside it,
    Krawczyk boxes and the direct solve of the 9-equation system both find 16."""
    from cuspcore.checks.verify import direct_count
    g = Geometry("10", "32.57", "42.929", "12.175", "31.951", "42.472", sigma=-1)
    assert prove_cusps(g, "12505/741").count == 16
    assert direct_count(g, Fraction(12505, 741)) == 16


def test_the_eighteen_cusp_record_holds_by_two_independent_routes():
    """The record (2026-12-18, the same search, 214 evaluations after the first 16): 18 cusps
    on ]16.92961609, 16.92961888[ (2.8e-6 wide), between two 16 intervals.  At rho1 = 5773/341
    inside it both routes find 18; at rational rho1 in the 16 intervals on its two sides, both
    find 16."""
    from cuspcore.checks.verify import direct_count
    g = Geometry("10", "31.8687", "43.3534", "11.9577", "32.4115", "42.638", sigma=-1)
    for rho1, n in (("5773/341", 18), ("18521/1094", 16), ("56528/3339", 16)):
        assert prove_cusps(g, rho1).count == n, rho1
        assert direct_count(g, Fraction(rho1)) == n, rho1


def test_a_point_that_is_not_a_cusp_is_not_certified():
    points = list(cusps(PAPER_ROBOT, "14.98"))
    p = points[0]
    shifted = replace(p, B1x_box=(p.B1x_box[0] + Fraction(1, 1000), p.B1x_box[1] + Fraction(1, 1000)))
    with pytest.raises(CertificationError, match="no Krawczyk certificate"):
        prove_cusps(PAPER_ROBOT, "14.98", points=[shifted])
    with pytest.raises(CertificationError, match="overlap"):
        prove_cusps(PAPER_ROBOT, "14.98", points=[p, p])
    # the boxes of one robot do not prove anything for its mirror platform
    with pytest.raises(CertificationError):
        prove_cusps(PAPER_ROBOT.platform_mirror(), "14.98", points=points[:1])


@pytest.fixture(scope="module")
def fixture_dataset(tmp_path_factory):
    """A dataset of three certified rows: the paper's robot (10 cusps on ]28.094, 28.107[,
    Table 3), its mirror platform and the 12-cusp design of docs/design.md section 8."""
    from cuspcore import analyze
    from explore.study.design import Candidate, geometry_id
    from explore.dataset.rows import build_row, ok_result
    from explore.dataset.store import ResultStore
    path = tmp_path_factory.mktemp("records") / "fixture"
    rows = []
    for i, g in enumerate((PAPER_ROBOT, PAPER_ROBOT.platform_mirror(), TWELVE)):
        values = {f: getattr(g, f) for f in g.FIELDS}
        c = Candidate(i, geometry_id(values, g.sigma), g.as_strings(), g.sigma)
        rows.append(build_row(c, "fixture", {**ok_result(analyze(g, workers=1)),
                                             "elapsed_s": 0.0, "version": "test"}))
    with ResultStore(path) as store:
        store.write(rows)
    return path


def test_records_list_the_best_witness_of_each_count(fixture_dataset):
    import json
    import subprocess
    import sys
    p = subprocess.run([sys.executable, "-m", "explore", "records", str(fixture_dataset),
                        "--format", "json", "--no-verify"], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    records = json.loads(p.stdout)
    assert [r["max_cusps"] for r in records] == [12, 10]
    twelve, ten = records
    assert twelve["ok"] and twelve["proven_cusps"] == twelve["direct_cusps"] == 12
    assert 31.0905 <= twelve["interval"]["lo_float"] < twelve["interval"]["hi_float"] <= 31.1193
    assert ten["ok"] and ten["proven_cusps"] == ten["direct_cusps"] == 10
    # the paper's Table 3: 10 cusps on ]28.094, 28.107[ (truncated), the mirror has fewer
    assert {k: ten[k] for k in ("A2x", "A3x", "A3y", "d1", "d2", "d3", "sigma")} == \
        PAPER_ROBOT.as_strings()
    assert str(ten["interval"]["lo_float"])[:6] == "28.094"
    assert str(ten["interval"]["hi_float"])[:6] == "28.107"
    lo, hi, rho1 = (Fraction(x) for x in (ten["interval"]["lo"], ten["interval"]["hi"],
                                          ten["rho1"]))
    assert lo < rho1 < hi
    assert len(ten["proof"]["certificates"]) == 10


@pytest.mark.slow
def test_records_reverify_with_cuspcore_verify(fixture_dataset):
    records = find_records([explore.load(fixture_dataset)], per_value=1, min_cusps=12)
    assert len(records) == 1 and records[0].verified and records[0].ok
