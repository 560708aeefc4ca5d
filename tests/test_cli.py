"""The two command lines as one family (``cuspcore`` and ``explore``): the same exit statuses,
a closed pipe that ends quietly, one ``--format`` vocabulary, one meaning and bounds per flag.

Fast: msolve runs only where a test says so (``verify`` of a degenerate design, one slice of
the paper robot); the datasets are written here from a made-up analysis."""
import argparse
import errno
import json
import os
import subprocess
import sys
import textwrap
import tomllib
from fractions import Fraction
from pathlib import Path

import pytest

import cuspcore.cli
import cuspcore.analysis.counting
import cuspcore.checks.verify
import explore
import explore.cli
from cuspcore import PAPER_ROBOT
from cuspcore.cli import MAX_WORKERS, build_parser, plot_file, workers_count
from cuspcore.analysis.counting import Analysis, Interval, default_workers
from cuspcore.analysis.discriminant import DVPoint
from cuspcore.errors import CertificationError, DegenerateGeometry, MsolveError, MsolveTimeout
from cuspcore.checks.verify import Check, VerifyReport
from explore.dataset.rows import build_row, failure, ok_result
from explore.dataset.store import ResultStore

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable
DEGENERATE = ["--A2x", "8", "--A3x", "0", "--A3y", "6", "--d1", "4", "--d2", "5", "--d3", "3"]


def fake_analysis(g=PAPER_ROBOT, n_points: int = 1) -> Analysis:
    """A made-up analysis (no msolve): DV points 1, 2, ..., counts 0, 2, 2, ..."""
    pts = [DVPoint(Fraction(k), Fraction(k)) for k in range(1, n_points + 1)]
    bounds = [None, *pts, None]
    ivs = [Interval(lo, hi, Fraction(2 * i + 1, 2), 0 if i == 0 else 2,
                    "empty" if i == 0 else "solved")
           for i, (lo, hi) in enumerate(zip(bounds, bounds[1:]))]
    return Analysis(g, tuple(pts), tuple(ivs))


def write_dataset(tmp: Path, n: int) -> Path:
    """A dataset of ``n`` rows, two of three ok (made-up analysis), the rest failed."""
    spec = tmp / "s.toml"
    spec.write_text(f'name = "s"\nn = {n}\ndecimals = 3\nseed = 1\n[params]\n'
                    'A2x = { range = [5, 8] }\nA3x = 0\nA3y = 5\nd1 = 4\nd2 = 4\nd3 = 4\n')
    a = fake_analysis()
    rows = [build_row(c, "s", {**(ok_result(a) if i % 3 else failure("error", "MsolveError: x")),
                               "elapsed_s": 0.1, "version": "0"})
            for i, c in enumerate(explore.candidates(explore.load_spec(spec)))]
    with ResultStore(tmp / "res") as store:
        store.write(rows)
    return tmp / "res"


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    return write_dataset(tmp_path_factory.mktemp("cli"), 30)


@pytest.fixture(scope="module")
def big_dataset(tmp_path_factory):
    """Enough rows that ``explore top`` prints far more than a pipe holds (64 KiB)."""
    return write_dataset(tmp_path_factory.mktemp("cli-big"), 3000)


def status_of(main, argv) -> int:
    try:
        return main(argv)
    except SystemExit as exc:       # argparse
        return exc.code


def one_line(err: str, prefix: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(prefix), err
    assert "Traceback" not in err
    return lines[0]


def all_parsers(parser, path=()):
    """(subcommand path, parser) of a parser and all its subparsers."""
    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from all_parsers(sub, (*path, name))


def options(parser, flag):
    return [a for a in parser._actions if flag in a.option_strings]


# -- the exit-status table ------------------------------------------------------------------

def test_exit_codes_are_documented_in_both_modules():
    for module in (cuspcore.cli, explore.cli):
        doc = module.__doc__
        for code in ("0 ", "1 ", "2 ", "3 ", "130 "):
            assert f"\n{code}" in doc, (module.__name__, code)
        assert "OSError" in doc and "CertificationError" in doc and "MsolveError" in doc


@pytest.mark.parametrize("main, argv, prefix", [
    (cuspcore.cli.main, ["analyze", "--robot", "paper", "--d1", "3"], "cuspcore: error: d1:"),
    (cuspcore.cli.main, ["analyze", "--A2x", "1"], "cuspcore: error: A3x: missing"),
    (cuspcore.cli.main, ["cusps", "--robot", "paper", "--rho1", "0"], "cuspcore: error: "),
    (cuspcore.cli.main, ["analyze", "--robot", "paper", "--timeout", "nan"], "cuspcore: error: "),
    (explore.cli.main, ["top", "/nonexistent/results"], "explore: error: /nonexistent"),
    (explore.cli.main, ["run", "/nonexistent/spec.toml"], "explore: error: "),
    (explore.cli.main, ["summary", "x", "--format", "text"], "explore: error: argument --format"),
])
def test_exit_2_bad_input_one_line(capsys, main, argv, prefix):
    assert status_of(main, argv) == 2
    one_line(capsys.readouterr().err, prefix)


@pytest.mark.parametrize("exc", [OSError(errno.ENOSPC, "No space left on device"),
                                 PermissionError(errno.EACCES, "Permission denied")])
def test_exit_2_cuspcore_cannot_write_plot(monkeypatch, capsys, tmp_path, exc):
    """An OSError is not "a check failed": exit 2, one line."""
    import cuspcore.display.plots

    class Figure:
        def savefig(self, *a, **k):
            raise exc
    monkeypatch.setattr(cuspcore.cli, "analyze", lambda g, **kw: fake_analysis(g))
    monkeypatch.setattr(cuspcore.display.plots, "counts_figure", lambda a: Figure())
    argv = ["analyze", "--robot", "paper", "--plot", str(tmp_path / "x.png")]
    assert cuspcore.cli.main(argv) == 2
    captured = capsys.readouterr()
    assert "max cusps: 2" in captured.out                   # the table came first
    assert exc.strerror in one_line(captured.err, "cuspcore: error: ")


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into a read-only directory")
def test_exit_2_cuspcore_plot_into_read_only_directory(capsys, tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        assert status_of(cuspcore.cli.main, ["analyze", "--robot", "paper", "--plot",
                                             str(ro / "x.png")]) == 2
    finally:
        ro.chmod(0o700)
    assert "not writable" in one_line(capsys.readouterr().err, "cuspcore: error: ")


def test_exit_2_explore_report_onto_a_file(capsys, tmp_path, dataset):
    afile = tmp_path / "afile"
    afile.write_text("x")
    assert explore.cli.main(["report", str(dataset), "-o", str(afile), "--figures", "0"]) == 2
    one_line(capsys.readouterr().err, "explore: error: -o:")
    # below a file: the OSError of mkdir, one line, exit 2 (not 1)
    assert explore.cli.main(["report", str(dataset), "-o", str(afile / "sub"),
                             "--figures", "0"]) == 2
    assert "Not a directory" in one_line(capsys.readouterr().err, "explore: error: ")


def test_exit_2_explore_oserror(monkeypatch, capsys, dataset):
    import explore.reports.report

    def full(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(explore.reports.report, "write_report", full)
    assert explore.cli.main(["report", str(dataset), "--figures", "0"]) == 2
    assert "No space left" in one_line(capsys.readouterr().err, "explore: error: ")


@pytest.mark.parametrize("exc", [CertificationError("two DV points not separated"),
                                 DegenerateGeometry("platform similar to base"),
                                 MsolveError("msolve crashed"), MsolveTimeout("after 5 s")])
def test_exit_3_cuspcore_not_certified(monkeypatch, capsys, exc):
    def fail(*a, **k):
        raise exc
    monkeypatch.setattr(cuspcore.cli, "analyze", fail)
    assert cuspcore.cli.main(["analyze", "--robot", "paper"]) == 3
    assert str(exc) in one_line(capsys.readouterr().err, "cuspcore: cannot certify: ")


@pytest.mark.parametrize("exc", [DegenerateGeometry("platform similar to base"),
                                 MsolveTimeout("after 5 s")])
def test_exit_3_explore_not_certified(monkeypatch, capsys, dataset, exc):
    import explore.reports.reverify

    def fail(*a, **k):
        raise exc
    monkeypatch.setattr(explore.reports.reverify, "verify_rows", fail)
    assert explore.cli.main(["verify", str(dataset), "--sample", "1", "--workers", "1"]) == 3
    assert str(exc) in one_line(capsys.readouterr().err, "explore: cannot certify: ")


def test_exit_3_cuspcore_verify_degenerate_design(capsys):
    """The analysis of the geometry itself cannot be certified (msolve: the DV system is
    positive-dimensional, found in well under a second): 3, not "a check failed"."""
    assert cuspcore.cli.main(["verify", "--workers", "1", *DEGENERATE]) == 3
    captured = capsys.readouterr()
    assert "FAIL" in captured.out                           # the report is still printed
    line = one_line(captured.err, "cuspcore: cannot certify: the analysis of the geometry failed")
    assert "DegenerateGeometry" in line


def _report(*checks):
    return VerifyReport(PAPER_ROBOT, tuple(Check(*c) for c in checks), 0.1)


@pytest.mark.parametrize("checks, status", [
    ([("parity sigma=+1", True, "all 2 interval counts even: 0 2")], 0),
    ([("parity sigma=+1", False, "odd counts [3] among 0 3")], 1),
    ([("parity sigma=+1", True, "ok"),
      ("parity sigma=-1 (platform mirror)", False, "analyze failed: DegenerateGeometry: x")], 1),
    ([("parity sigma=+1", False, "analyze failed: ValueError: empty interval")], 1),  # a bug
    ([("parity sigma=+1", False, "analyze failed: DegenerateGeometry: similar"),
      ("direct solves", False, "not run: analyze failed: DegenerateGeometry: similar")], 3),
    ([("parity sigma=+1", False, "analyze failed: MsolveTimeout: msolve: no answer in 5 s")], 3),
    ([("parity sigma=+1", False, "analyze failed: CertificationError: not separated")], 3),
])
def test_cuspcore_verify_status(monkeypatch, capsys, checks, status):
    monkeypatch.setattr(cuspcore.checks.verify, "verify", lambda g, **kw: _report(*checks))
    assert cuspcore.cli.main(["verify", "--robot", "paper"]) == status
    err = capsys.readouterr().err
    if status == 3:
        one_line(err, "cuspcore: cannot certify: the analysis of the geometry failed: ")
    else:
        assert err == ""


def test_exit_1_explore_verify_and_records_find_a_failure(monkeypatch, capsys, dataset):
    import explore.reports.records
    import explore.reports.reverify
    monkeypatch.setattr(explore.reports.reverify, "verify_rows",
                        lambda df, **kw: iter([(df["geometry_id"].iloc[0], False, "mismatch")]))
    assert explore.cli.main(["verify", str(dataset), "--sample", "1", "--workers", "1"]) == 1
    assert "FAILED" in capsys.readouterr().out

    class Record:
        ok = False

        def to_dict(self):
            return {"ok": False}
    monkeypatch.setattr(explore.reports.records, "find_records", lambda frames, **kw: [Record()])
    assert explore.cli.main(["records", str(dataset), "--format", "json"]) == 1


@pytest.mark.parametrize("main, argv, prog, command", [
    (cuspcore.cli.main, ["analyze", "--robot", "paper"], "cuspcore", "_cmd_analyze"),
    (cuspcore.cli.main, ["verify", "--robot", "paper"], "cuspcore", "_cmd_verify"),
    (explore.cli.main, ["top", "somewhere"], "explore", "cmd_top"),
    (explore.cli.main, ["run", "spec.toml"], "explore", "cmd_run"),
])
def test_exit_130_interrupted_one_line(monkeypatch, capsys, main, argv, prog, command):
    def interrupted(ns):
        raise KeyboardInterrupt
    module = cuspcore.cli if prog == "cuspcore" else explore.cli
    monkeypatch.setattr(module, command, interrupted)
    assert main(argv) == 130
    line = one_line(capsys.readouterr().err, f"{prog}: interrupted")
    assert ("run again to resume" in line) == (command == "cmd_run")


# -- a closed pipe ends quietly ---------------------------------------------------------------

def closed_pipe(cmd, read: int) -> tuple[bytes, int, str]:
    """Run ``cmd`` with stdout a pipe that is closed after reading ``read`` bytes (0: at
    once, before the command writes anything); its first bytes, exit status and stderr."""
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=ROOT)
    first = proc.stdout.read(read) if read else b""
    proc.stdout.close()
    err = proc.stderr.read().decode()
    proc.stderr.close()
    return first, proc.wait(timeout=300), err


def assert_quiet(status: int, err: str):
    assert status == 0, err
    assert "Traceback" not in err and "BrokenPipe" not in err and "Broken pipe" not in err, err


def test_closed_pipe_explore_top(big_dataset):
    """``explore top DIR | head -1``: the reader leaves while explore is still writing."""
    first, status, err = closed_pipe([PY, "-m", "explore", "top", str(big_dataset),
                                      "-n", "3000"], read=20)
    assert b"geometry_id" in first
    assert_quiet(status, err)


def test_closed_pipe_cuspcore_long_output():
    """``cuspcore analyze --format json | head -c 10`` with an output far longer than a pipe
    holds (the analysis is made up: no msolve)."""
    code = textwrap.dedent("""
        import sys
        sys.path.insert(0, "tests")
        import cuspcore.cli
        from test_cli import fake_analysis
        cuspcore.cli.analyze = lambda g, **kw: fake_analysis(g, 3000)
        sys.exit(cuspcore.cli.main(["analyze", "--robot", "paper", "--format", "json"]))
    """)
    first, status, err = closed_pipe([PY, "-c", code], read=10)
    assert first == b'{"geometry'
    assert_quiet(status, err)


def test_closed_pipe_cuspcore_cusps_paper():
    """The command of the issue (one slice of the paper robot, msolve): the reader is gone
    before the output is written, which fails at the last flush."""
    _, status, err = closed_pipe([PY, "-m", "cuspcore", "cusps", "--robot", "paper",
                                  "--rho1", "14.98", "--format", "json"], read=0)
    assert_quiet(status, err)


def test_closed_pipe_help():
    _, status, err = closed_pipe([PY, "-m", "explore", "--help"], read=0)
    assert_quiet(status, err)


def test_broken_pipe_of_another_pipe_is_an_error(monkeypatch, capsys):
    """A BrokenPipeError that is not stdout's (here stdout is pytest's capture) would be
    silenced; with a live stdout it is one line and exit 2."""
    monkeypatch.setattr(cuspcore.cli, "_stdout_gone", lambda: False)

    def broken(*a, **k):
        raise BrokenPipeError(errno.EPIPE, "Broken pipe")
    monkeypatch.setattr(cuspcore.cli, "analyze", broken)
    assert cuspcore.cli.main(["analyze", "--robot", "paper"]) == 2
    one_line(capsys.readouterr().err, "cuspcore: error: ")


# -- one --format vocabulary ------------------------------------------------------------------

def test_format_vocabulary():
    seen = {}
    for prog, parser in (("cuspcore", build_parser()), ("explore", explore.cli._parser())):
        for path, p in all_parsers(parser):
            for action in options(p, "--format"):
                seen[(prog, *path)] = tuple(action.choices)
                assert action.default == "table"
    assert seen == {("cuspcore", "analyze"): ("table", "json"),
                    ("cuspcore", "cusps"): ("table", "json"),
                    ("cuspcore", "motion"): ("table", "json"),
                    ("cuspcore", "modes"): ("table", "json"),
                    ("cuspcore", "family"): ("table", "json"),
                    ("explore", "families"): ("table", "json"),
                    ("explore", "map"): ("table", "json"),
                    ("explore", "records"): ("table", "json"),
                    ("explore", "top"): ("table", "csv", "json"),
                    ("explore", "summary"): ("table", "json")}


def test_summary_format_table(capsys, dataset):
    from explore.dataset.frames import format_summary, load, summary
    assert explore.cli.main(["summary", str(dataset), "--format", "table"]) == 0
    table = capsys.readouterr().out
    assert table == format_summary(summary(load(dataset))) + "\n"
    assert explore.cli.main(["summary", str(dataset)]) == 0     # the default
    assert capsys.readouterr().out == table
    assert explore.cli.main(["summary", str(dataset), "--format", "json"]) == 0
    assert '"geometries": 30' in capsys.readouterr().out


# -- one meaning per flag, with bounds --------------------------------------------------------

WORKERS = {("cuspcore", "analyze"), ("cuspcore", "cusps"), ("cuspcore", "verify"),
           ("cuspcore", "plot", "slice"), ("cuspcore", "plot", "counts"),
           ("cuspcore", "plot", "curve"), ("explore", "run"), ("explore", "search"),
           ("explore", "map"), ("explore", "families"), ("cuspcore", "motion"),
           ("cuspcore", "modes"),
           ("cuspcore", "family"),
           ("explore", "verify"), ("explore", "report")}


def test_every_workers_flag_is_a_count_of_cpus():
    found = set()
    for prog, parser in (("cuspcore", build_parser()), ("explore", explore.cli._parser())):
        for path, p in all_parsers(parser):
            for action in options(p, "--workers"):
                found.add((prog, *path))
                assert action.type is workers_count
                assert action.help.startswith("CPUs working at once: ")
                assert f"(1 to {MAX_WORKERS}; default" in action.help
    assert found == WORKERS


def _argv(path, tmp_path):
    prog, *sub = path
    extra = {("cuspcore", "plot", "slice"): ["--rho1", "1", "-o", str(tmp_path / "x.png")],
             ("cuspcore", "plot", "counts"): ["-o", str(tmp_path / "x.png")],
             ("cuspcore", "plot", "curve"): ["-o", str(tmp_path / "x.png")],
             ("explore", "run"): ["spec.toml"], ("explore", "search"): ["spec.toml"],
             ("explore", "map"): ["spec.toml"], ("explore", "families"): ["spec.toml"],
             ("cuspcore", "motion"): ["--rho1", "1", "--cusp", "1"],
             ("cuspcore", "modes"): ["--rho1", "1"],
             ("cuspcore", "family"): ["--from", "paper", "--to", "paper"],
             ("explore", "verify"): ["DIR"], ("explore", "report"): ["DIR"]}.get(path, [])
    return prog, [*sub, *extra]


@pytest.mark.parametrize("path", sorted(WORKERS))
def test_workers_bounds(capsys, tmp_path, path):
    prog, argv = _argv(path, tmp_path)
    parser = build_parser() if prog == "cuspcore" else explore.cli._parser()
    assert parser.parse_args([*argv, "--workers", str(MAX_WORKERS)]).workers == MAX_WORKERS
    main = cuspcore.cli.main if prog == "cuspcore" else explore.cli.main
    for bad in (str(MAX_WORKERS + 1), "0", "two"):
        assert status_of(main, [*argv, "--workers", bad]) == 2
        line = one_line(capsys.readouterr().err, f"{prog}: error: argument --workers: ")
        assert ("at most 256" in line) == (bad == "257")


@pytest.mark.parametrize("argv", [
    ["top", "D", "-n", "0"], ["top", "D", "-n", "-3"],
    ["run", "S", "--top", "-1"], ["search", "S", "--top", "x"],
    ["search", "S", "--budget", "0"], ["search", "S", "--budget", "1000001"],
    ["records", "D", "--per-value", "0"], ["records", "D", "--min-cusps", "-1"],
    ["records", "D", "--min-cusps", "2.5"],
    ["verify", "D", "--sample", "0"], ["verify", "D", "--seed", "-1"],
    ["verify", "D", "--seed", str(2**32)],
    ["report", "D", "--top", "0"], ["report", "D", "--figures", "-1"],
    ["run", "S", "--worker-wait", "0"], ["run", "S", "--worker-wait", "nan"],
    ["search", "S", "--connect-timeout", "inf"], ["run", "S", "--connect-timeout", "-5"],
])
def test_explore_bounds(capsys, argv):
    assert status_of(explore.cli.main, argv) == 2
    one_line(capsys.readouterr().err, f"explore: error: argument {argv[2]}: ")


def test_explore_bounds_accepted():
    p = explore.cli._parser()
    a = p.parse_args(["run", "S", "--top", "0", "--worker-wait", "0.5", "--connect-timeout", "3"])
    assert (a.top, a.worker_wait, a.connect_timeout) == (0, 0.5, 3.0)
    assert explore.cli._dask_options(a) == {"quiet": True, "wait": 0.5, "connect_timeout": 3.0}
    a = p.parse_args(["verify", "D", "--seed", str(2**32 - 1)])
    assert (a.seed, a.workers) == (2**32 - 1, 2)
    assert p.parse_args(["records", "D", "--min-cusps", "0"]).min_cusps == 0
    assert p.parse_args(["report", "D", "--figures", "0"]).figures == 0


def test_default_workers_are_the_idle_cores(monkeypatch):
    def machine(cores, load):
        monkeypatch.setattr(os, "sched_getaffinity", lambda pid: set(range(cores)), raising=False)
        monkeypatch.setattr(os, "getloadavg", lambda: (load, load, load))
        return default_workers()
    assert machine(2, 0.0) == 2
    assert machine(2, 100.0) == 1            # busy: at least 1
    assert machine(2, 3.6) == 1              # the measured case: 1 thread is faster
    assert machine(64, 0.0) == 8             # at most 8
    assert machine(4, 1.4) == 3 and machine(4, 2.6) == 1   # rounded
    monkeypatch.undo()
    for load in (0.0, 100.0):
        monkeypatch.setattr(os, "getloadavg", lambda: (load, load, load))
        assert 1 <= default_workers() <= 8

    def unavailable():
        raise OSError("no load average")
    monkeypatch.setattr(os, "getloadavg", unavailable)
    assert 1 <= default_workers() <= 8
    assert "idle cores" in cuspcore.analysis.counting.default_workers.__doc__
    assert "getloadavg" in cuspcore.analysis.counting.default_workers.__doc__


# -- no hints to things that do not exist -----------------------------------------------------

def test_plot_file_hint_names_a_real_package(monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib.backend_bases", None)   # as if not installed
    with pytest.raises(argparse.ArgumentTypeError) as err:
        plot_file("x.png")
    assert "[plot]" not in str(err.value) and "pip install matplotlib" in str(err.value)
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    assert "plot" not in extras


def test_pytest_markers_name_existing_options():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["pytest"]["ini_options"]
    (slow,) = config["markers"]
    assert "--runslow" not in slow and "-m slow" in slow


@pytest.mark.parametrize("end, message", [
    ("A2x=24.5", "A3x: missing"),
    ("A2x=24.5,A2x=3", "'A2x=3': expected each of"),
    ("mars", "'mars': expected each of"),
    ("A2x=24.5,A3x=17.4,A3y=21.7,d1=10.4,d2=4,d3=x", "d3: 'x' is not a number"),
])
def test_family_ends_are_exact_designs(capsys, end, message):
    assert cuspcore.cli.main(["family", "--from", "paper", "--to", end]) == 2
    assert message in one_line(capsys.readouterr().err, "cuspcore: error: ")


@pytest.mark.parametrize("flags, tubes", [([], False), (["--tubes"], True)])
def test_family_tubes_flag_reaches_the_family(monkeypatch, capsys, flags, tubes):
    """``cuspcore family --tubes`` asks ``family`` for certified tubes (a stand-in family:
    plumbing only)."""
    seen = {}

    class Done:
        def to_dict(self):
            return {"segments": []}

    def stand_in(g0, g1, **kw):
        seen.update(kw)
        return Done()

    monkeypatch.setattr("cuspcore.family.family", stand_in)
    assert cuspcore.cli.main(["family", "--from", "paper", "--to", "paper", "--format", "json",
                              *flags]) == 0
    assert seen["tubes"] is tubes and json.loads(capsys.readouterr().out) == {"segments": []}
