"""Usage errors of the two command lines: one parser class, one line ``prog: error: ...`` ending
with the command's ``--help``, exit status 2, checked before anything is computed (--timeout,
--workers, --plot); and cuspcore verify passing its options through to the verifier."""
import time

import pytest

from cuspcore import PAPER_ROBOT


@pytest.mark.parametrize("cmd, value", [("analyze", v) for v in ("nan", "0", "-1", "inf", "1e400",
                                                                 "soon")]
                         + [("cusps", "0"), ("verify", "nan")])
def test_timeout_must_be_positive_seconds(cli, one_line_error, cmd, value):
    extra = ["--rho1", "14.98"] if cmd == "cusps" else []
    line = one_line_error(cli("cuspcore", cmd, "--robot", "paper", *extra, f"--timeout={value}"),
                          "cuspcore: error: argument --timeout: ")
    assert "positive number of seconds" in line and line.endswith(f"(see cuspcore {cmd} --help)")


@pytest.mark.parametrize("value, why", [("0", "positive integer"), ("-1", "positive integer"),
                                        ("two", "positive integer"), ("4096", "at most 256")])
def test_workers_must_be_positive(cli, one_line_error, value, why):
    # msolve -t 4096 hangs and -t 100000 crashes (measured): a usage error, not exit 3
    line = one_line_error(cli("cuspcore", "analyze", "--robot", "paper", f"--workers={value}"),
                          "cuspcore: error: argument --workers: ")
    assert why in line


def test_plot_path_is_checked_before_computing(cli, one_line_error, tmp_path):
    (tmp_path / "adir.png").mkdir()
    cases = [("/no/such/dir/x.png", "no such directory"),
             (str(tmp_path / "x.foo"), "extension"),
             (str(tmp_path / "plot"), "extension"),
             (str(tmp_path / "adir.png"), "is a directory")]
    for path, why in cases:
        start = time.perf_counter()
        line = one_line_error(cli("cuspcore", "analyze", "--robot", "paper", "--plot", path),
                              "cuspcore: error: argument --plot: ")
        assert why in line and time.perf_counter() - start < 10
    line = one_line_error(cli("cuspcore", "cusps", "--robot", "paper", "--rho1", "14.98",
                              "--plot", "/no/such/dir/x.png"), "cuspcore: error: argument --plot: ")
    assert "no such directory" in line


def test_verify_timeout_is_passed_through(monkeypatch, capsys):
    import cuspcore.verify
    from cuspcore.cli import main
    seen = {}

    class Report:
        ok = True

        def table(self):
            return "stand-in report"

    def fake_verify(g, **kwargs):
        seen.update(kwargs, geometry=g)
        return Report()

    monkeypatch.setattr(cuspcore.verify, "verify", fake_verify)
    assert main(["verify", "--robot", "paper", "--timeout", "7.5", "--workers", "2"]) == 0
    assert seen == {"geometry": PAPER_ROBOT, "workers": 2, "timeout": 7.5}
    assert main(["verify", "--robot", "paper"]) == 0 and seen["timeout"] is None
    assert capsys.readouterr().out.count("stand-in report") == 2


@pytest.mark.parametrize("module, args, prefix, see", [
    ("cuspcore", [], "cuspcore: error: ", "(see cuspcore --help)"),
    ("cuspcore", ["frobnicate"], "cuspcore: error: argument command: invalid choice",
     "(see cuspcore --help)"),
    ("cuspcore", ["cusps", "--robot", "mars"], "cuspcore: error: argument --robot: invalid choice",
     "(see cuspcore cusps --help)"),
    ("explore", [], "explore: error: ", "(see explore --help)"),
    ("explore", ["run"], "explore: error: the following arguments are required: spec",
     "(see explore run --help)"),
    ("explore", ["top", "x", "-n", "0"], "explore: error: argument -n: expected a positive integer",
     "(see explore top --help)"),
])
def test_one_parser_one_error_format(cli, one_line_error, module, args, prefix, see):
    from cuspcore.cli import OneLineParser, build_parser
    from explore.cli import _parser
    assert type(build_parser()) is OneLineParser and type(_parser()) is OneLineParser
    line = one_line_error(cli(module, *args), prefix)
    assert line.endswith(see)
