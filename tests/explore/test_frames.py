"""Reading a study's results: explore.intervals, top and summary on the rows of the small
study, and the ``explore top``, ``summary`` and ``verify`` commands on its dataset."""
import math

import explore


def test_analysis_helpers(small_study):
    _, report, df = small_study
    iv = explore.intervals(df)
    ok = df[df["status"] == "ok"]
    assert list(iv.columns) == ["geometry_id", "interval", "lo", "hi", "cusps"]
    assert len(iv) == sum(len(v) for v in ok["intervals"])
    assert set(iv["geometry_id"]) == set(ok["geometry_id"])
    last = iv.groupby("geometry_id").tail(1)
    assert (last["hi"] == math.inf).all() and (iv["lo"] < iv["hi"]).all()
    best = explore.top(df, 3)
    assert len(best) == 3 and best["max_cusps"].iloc[0] == ok["max_cusps"].max()
    assert list(best["max_cusps"]) == sorted(best["max_cusps"], reverse=True)
    s = explore.summary(df)
    assert s["geometries"] == 20 and sum(s["status"].values()) == 20
    assert sum(s["max_cusps"].values()) == len(ok)
    assert s["elapsed_s"]["p50"] <= s["elapsed_s"]["p90"] <= s["elapsed_s"]["max"]


def test_cli_top_summary_and_verify(small_study, monkeypatch, capsys):
    _, report, df = small_study
    from explore.cli import main
    assert main(["top", str(report.path), "-n", "4", "--format", "csv"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 5 and lines[0].startswith("geometry_id,")
    assert main(["summary", str(report.path)]) == 0
    out = capsys.readouterr().out
    assert "status:" in out and "max_cusps:" in out and "p90" in out
    assert main(["top", str(report.path / "nope")]) == 2
    assert capsys.readouterr().err.startswith("explore: error:")

    # a stand-in for cuspcore.checks.verify.verify: the command reports what the verifier says
    class Result:
        def __init__(self, ok):
            self.ok = ok

        def table(self):
            return "all checks passed" if self.ok else "parity check FAILED"

    import cuspcore.checks.verify
    monkeypatch.setattr(cuspcore.checks.verify, "verify", lambda g, **kw: Result(True))
    assert main(["verify", str(report.path), "--sample", "2", "--workers", "1"]) == 0
    out = capsys.readouterr().out
    assert "verified 2 of" in out and "stored row equals a fresh analysis" in out
    monkeypatch.setattr(cuspcore.checks.verify, "verify", lambda g, **kw: Result(False))
    assert main(["verify", str(report.path), "--sample", "1", "--workers", "1",
                 "--no-compare"]) == 1
    assert "FAILED" in capsys.readouterr().out
