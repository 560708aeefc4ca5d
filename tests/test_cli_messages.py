"""Usage errors of the two command lines: one parser class, one line ``prog: error: ...`` ending
with the command's ``--help``, exit status 2, checked before anything is computed (--timeout,
--workers, --plot, --animate); and cuspcore verify passing its options through to the
verifier."""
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


def _bad_paths(tmp_path):
    """Paths no figure can be written to, and the reason the command must give."""
    (tmp_path / "adir.png").mkdir()
    (tmp_path / "adir.gif").mkdir()
    (tmp_path / "dangling.png").symlink_to(tmp_path / "gone" / "x.png")
    (tmp_path / "dangling.gif").symlink_to(tmp_path / "gone" / "x.gif")
    return [("/no/such/dir/x.{ext}", "no such directory"),
            ("/proc/x.{ext}", "not writable"),
            (str(tmp_path / "adir.{ext}"), "is a directory"),
            (str(tmp_path / "dangling.{ext}"), "dangling symbolic link")]


def _computing(*_, **__):
    raise AssertionError("computed before the output path was checked")


@pytest.fixture
def nothing_computed(monkeypatch):
    """Every entry point the commands compute with replaced by one that fails the test."""
    import cuspcore.cli
    import cuspcore.family
    import cuspcore.motion
    import explore.map.run
    for target, name in ((cuspcore.cli, "analyze"), (cuspcore.cli, "cusps"),
                         (cuspcore.family, "family"), (cuspcore.motion, "motion"),
                         (explore.map.run, "run_map")):
        monkeypatch.setattr(target, name, _computing)


def test_plot_path_is_checked_before_computing(nothing_computed, tmp_path, capsys):
    from cuspcore.cli import main as cuspcore_main
    from explore.cli import main as explore_main
    cases = _bad_paths(tmp_path) + [(str(tmp_path / "x.foo"), "extension"),
                                    (str(tmp_path / "plot"), "extension")]
    family = ["family", "--from", "paper", "--to", "paper"]
    motion = ["motion", "--robot", "paper", "--rho1", "14.98", "--cusp", "1"]
    commands = [(cuspcore_main, ["analyze", "--robot", "paper", "--plot"], "--plot"),
                (cuspcore_main, ["cusps", "--robot", "paper", "--rho1", "14.98", "--plot"],
                 "--plot"),
                (cuspcore_main, [*family, "--plot"], "--plot"),
                (cuspcore_main, [*motion, "--plot"], "--plot"),
                (cuspcore_main, [*motion, "--animate"], "--animate"),
                (explore_main, ["map", "studies/map_paper.toml", "--plot"], "--plot")]
    for main, args, flag in commands:
        ext = "gif" if flag == "--animate" else "png"
        for path, why in cases:
            path = path.format(ext=ext)
            with pytest.raises(SystemExit) as stop:       # argparse's usage error
                main([*args, path])
            assert stop.value.code == 2, (args, path)
            err = capsys.readouterr().err.strip().splitlines()
            assert len(err) == 1 and f"argument {flag}: " in err[0] and why in err[0], \
                (args, path, err)


def test_verify_timeout_is_passed_through(monkeypatch, capsys):
    import cuspcore.checks.verify
    from cuspcore.cli import main
    seen = {}

    class Report:
        ok = True

        def table(self):
            return "stand-in report"

    def fake_verify(g, **kwargs):
        seen.update(kwargs, geometry=g)
        return Report()

    monkeypatch.setattr(cuspcore.checks.verify, "verify", fake_verify)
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
