"""What a stored value is worth: the row digest detects corruption, not forgery, so readers
refuse ladders no certified analysis produces, the report and ``explore top`` say which values
are only stored, ``explore verify --all`` re-establishes every row, and forged values are one
line, never a traceback.  Also the report's own files (no symlink followed, nothing left)."""
import os
from fractions import Fraction
from pathlib import Path

import pytest

import explore
import explore.cli
from cuspcore import PAPER_ROBOT
from cuspcore.analysis.counting import Analysis, Interval
from cuspcore.analysis.discriminant import DVPoint
from cuspcore.display.plots import _zoom_plan
from cuspcore.arith.exact import parse_rational
from explore.dataset.rows import build_row, ok_result, row_digest, row_problem
from explore.dataset.store import ResultStore, part_files, read_table
from explore.study.design import Candidate, geometry_id

WIDTH = Fraction(1, 2 ** 120)            # a DV point isolated by the 128-bit DV call
TWO_POINTS = Analysis(PAPER_ROBOT, (DVPoint(Fraction(1), 1 + WIDTH),
                                    DVPoint(Fraction(2), 2 + WIDTH)),
                      (Interval(None, None, Fraction(1, 2), 0),
                       Interval(None, None, Fraction(3, 2), 2),
                       Interval(None, None, Fraction(5, 2), 0)))


def paper_row(result: dict, index: int = 0, values: dict | None = None) -> dict:
    values = values or {f: getattr(PAPER_ROBOT, f) for f in PAPER_ROBOT.FIELDS}
    strings = {f: str(v) if not isinstance(v, Fraction) else explore.study.design.exact_str(v)
               for f, v in values.items()}
    c = Candidate(index, geometry_id({f: Fraction(v) for f, v in values.items()}, 1), strings, 1)
    row = build_row(c, "forged", {**result, "elapsed_s": 0.0, "version": "0"})
    row["row_digest"] = row_digest(row)
    return row


def test_a_real_ladder_passes():
    row = paper_row(ok_result(TWO_POINTS))
    assert row_problem(row) is None


def test_a_forged_ladder_with_its_digest_recomputed_is_refused():
    """The issue's forgery: a row rewritten to claim 20 cusps (ladder 6, 20, 6), its digest
    recomputed, passed every reader."""
    result = ok_result(TWO_POINTS)
    result["intervals"] = [{**iv, "cusps": c} for iv, c in zip(result["intervals"], (6, 20, 6))]
    result["max_cusps"] = 20
    row = paper_row(result)
    assert row["row_digest"] == row_digest(row)               # the digest alone cannot tell
    assert "jumps from 6 to 20 at DV point 1" in row_problem(row)


def test_a_jump_at_a_point_that_may_hold_several_solutions_is_allowed():
    """A DV point the 2^-512 refinement could not split may hold several DV solutions."""
    lo = Fraction(1)
    merged = Analysis(PAPER_ROBOT, (DVPoint(lo, lo + Fraction(1, 2 ** 510)),),
                      (Interval(None, None, Fraction(1, 2), 0),
                       Interval(None, None, Fraction(3, 2), 4)))
    assert row_problem(paper_row(ok_result(merged))) is None


def forged_dataset(tmp_path: Path) -> Path:
    """A dataset whose one row has a geometry value no geometry has (``24.5<b>``)."""
    row = paper_row(ok_result(TWO_POINTS))
    row["A2x"] = "24.5<b>"
    row["row_digest"] = row_digest(row)
    with ResultStore(tmp_path / "forged") as store:
        store.write([row])
    return tmp_path / "forged"


def test_records_and_verify_report_a_forged_value_in_one_line(tmp_path, capsys):
    path = forged_dataset(tmp_path)
    assert explore.cli.main(["records", str(path), "--no-verify"]) == 1
    out = capsys.readouterr().out
    assert "problem: the stored geometry is not one: A2x: '24.5<b>' is not a number" in out
    assert explore.cli.main(["verify", str(path), "--workers", "1"]) == 1
    out = capsys.readouterr().out
    assert "FAILED" in out and "the stored geometry is not one" in out
    assert "Traceback" not in out


def test_records_without_ok_rows_is_bad_input(tmp_path, capsys):
    row = paper_row({"status": "error", "error": "x", "max_cusps": None, "n_boundaries": None,
                     "boundaries": None, "boundaries_exact": None, "intervals": None})
    with ResultStore(tmp_path / "failed") as store:
        store.write([row])
    assert explore.cli.main(["records", str(tmp_path / "failed")]) == 2
    assert "no ok rows" in capsys.readouterr().err


def test_verify_all_re_establishes_every_row(tmp_path, capsys, monkeypatch):
    import cuspcore.checks.verify
    import explore.reports.reverify as reverify

    class Passed:
        ok = True

        def table(self):
            return "stand-in report"
    ok = paper_row(ok_result(TWO_POINTS))
    invalid_values = {f: getattr(PAPER_ROBOT, f) for f in PAPER_ROBOT.FIELDS}
    invalid_values["d3"] = Fraction(40)                       # no triangle: cuspcore refuses
    invalid = paper_row({"status": "invalid", "error": "d3: no triangle", "max_cusps": None,
                         "n_boundaries": None, "boundaries": None, "boundaries_exact": None,
                         "intervals": None}, 1, invalid_values)
    lying_values = {**invalid_values, "d3": Fraction(20)}      # a geometry, stored as invalid
    lying = paper_row({**{k: invalid[k] for k in ("status", "error", "max_cusps",
                                                    "n_boundaries", "boundaries",
                                                    "boundaries_exact", "intervals")}}, 2,
                      lying_values)
    with ResultStore(tmp_path / "d") as store:
        store.write([ok, invalid, lying])
    monkeypatch.setattr(cuspcore.checks.verify, "verify", lambda g, **kw: Passed())
    monkeypatch.setattr(reverify, "analyze", lambda g, **kw: TWO_POINTS)
    assert explore.cli.main(["verify", str(tmp_path / "d"), "--all", "--workers", "1"]) == 1
    out = capsys.readouterr().out
    assert "verified 1 of 1 ok rows: 1 ok, 0 failed" in out
    assert "1 of 2 invalid rows refused again" in out
    assert "stored as invalid, but cuspcore accepts this geometry" in out


def test_top_says_its_counts_are_stored(tmp_path, capsys):
    with ResultStore(tmp_path / "d") as store:
        store.write([paper_row(ok_result(TWO_POINTS))])
    assert explore.cli.main(["top", str(tmp_path / "d")]) == 0
    assert "max_cusps(stored)" in capsys.readouterr().out


def test_report_follows_no_symlink_and_leaves_nothing(tmp_path):
    """Reproduced by ``ln -s victim OUT/.quickstart-report.html.tmp``: the report overwrote
    the victim; and a target that is a directory left a .tmp file behind."""
    from explore.reports.report import write_report
    with ResultStore(tmp_path / "quickstart") as store:
        store.write([paper_row(ok_result(TWO_POINTS))])
    out = tmp_path / "out"
    out.mkdir()
    victim = tmp_path / "victim"
    victim.write_text("precious")
    os.symlink(victim, out / ".quickstart-report.html.tmp")
    path = write_report(tmp_path / "quickstart", out, n_figures=0)
    assert victim.read_text() == "precious" and path.read_text().startswith("<!DOCTYPE html>")
    (out / "quickstart-report.html").unlink()
    (out / "quickstart-report.html").mkdir()                 # the target is a directory
    with pytest.raises(OSError):
        write_report(tmp_path / "quickstart", out, n_figures=0)
    assert sorted(p.name for p in out.iterdir()) == [".quickstart-report.html.tmp",
                                                     "quickstart-report.html"]


def test_a_study_name_too_long_for_a_file_is_refused():
    with pytest.raises(explore.StudySpecError, match="^name: at most 100 characters"):
        explore.parse_spec({"name": "n" * 241, "n": 1, "params": {
            "A2x": 8, "A3x": 0, "A3y": 6, "d1": 4, "d2": 5, "d3": 3}})


@pytest.mark.parametrize("text", ["١٤", "1_000", "1e1_0", "٣/٧", " 14 .98"])
def test_numbers_are_ascii_decimals_or_p_over_q(text):
    with pytest.raises(ValueError, match="is not a number"):
        parse_rational(text, "rho1")


def test_coinciding_cusps_get_one_zoom_panel():
    """At a rho1 inside a DV point's isolating interval two cusps coincide in floats: one
    panel, not five identical ones."""
    import numpy as np
    xy = np.array([[0.0, 0.0], [1.0, 1.0], [1.0, 1.0], [5.0, 5.0]])
    plan = _zoom_plan(xy, 10.0)
    assert [sorted(m) for m, _, _ in plan] == [[1, 2]]


def test_store_never_writes_through_an_existing_file(tmp_path):
    with ResultStore(tmp_path / "d") as store:
        store.write([paper_row(ok_result(TWO_POINTS))])
    assert len(part_files(tmp_path / "d")) == 1 and read_table(tmp_path / "d").num_rows == 1
