"""Issue 9, items 7, 8 and 11 (part): absurd inputs give one line naming the field and the reason,
exit status 2, before anything is computed; the input size limit of the certified pipeline is
one rule (cuspcore.exact) for geometries, rho1 and study specs; one argument parser for both CLIs."""
import subprocess
import sys
import time
from decimal import Decimal
from fractions import Fraction
from pathlib import Path

import pytest

import cuspcore
from cuspcore import Geometry, GeometryError, PAPER_ROBOT, cusps
from cuspcore.exact import LIMIT, check_common_size, common_heights, parse_rational, to_str

ROOT = Path(__file__).resolve().parents[1]
GOOD = dict(A2x="15.91", A3x="0", A3y="10", d1="17.04", d2="16.54", d3="20.84")
GEOMETRY_ARGS = [f"--{k}={v}" for k, v in GOOD.items()]


def run(module, *args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", module, *args], capture_output=True, text=True,
                          cwd=cwd, timeout=120)


def one_line_error(proc, prefix: str) -> str:
    """The single stderr line of a refused command (exit 2, nothing on stdout, no traceback)."""
    assert "Traceback" not in proc.stderr, proc.stderr
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith(prefix), lines[0]
    assert proc.stdout == ""          # refused before anything was computed or printed
    return lines[0]


# -- item 7: cuspcore ------------------------------------------------------------------------

def args_with(field, value):
    return [a for a in GEOMETRY_ARGS if not a.startswith(f"--{field}=")] + [f"--{field}={value}"]


@pytest.mark.parametrize("cmd, field, value, why", [
    ("analyze", "d1", "1e5000", "numerator has 5001 digits"),
    ("analyze", "d1", "1e-5000", "5000 decimal places"),
    ("analyze", "d1", "17." + "1" * 500, "502 significant digits"),   # past int()'s 4300 digits in msolve's input
    ("analyze", "A2x", "1" * 31, "numerator has 31 digits"),
    ("analyze", "A3x", "1/" + "3" * 31, "denominator has 31 digits"),
    ("cusps", "rho1", "1e5000", "numerator has 5001 digits"),
])
def test_issue9_item7_huge_decimal_is_one_line(cmd, field, value, why):
    args = args_with(field, value) if field != "rho1" else ["--robot", "paper", f"--rho1={value}"]
    line = one_line_error(run("cuspcore", cmd, *args), f"cuspcore: error: {field}: ")
    assert why in line and "input size" in line and "10^30" in line


@pytest.mark.parametrize("cmd, value", [("analyze", v) for v in ("nan", "0", "-1", "inf", "1e400",
                                                                 "soon")]
                         + [("cusps", "0"), ("verify", "nan")])
def test_issue9_item7_timeout_must_be_positive_seconds(cmd, value):
    extra = ["--rho1", "14.98"] if cmd == "cusps" else []
    line = one_line_error(run("cuspcore", cmd, "--robot", "paper", *extra, f"--timeout={value}"),
                          "cuspcore: error: argument --timeout: ")
    assert "positive number of seconds" in line and line.endswith(f"(see cuspcore {cmd} --help)")


@pytest.mark.parametrize("value, why", [("0", "positive integer"), ("-1", "positive integer"),
                                        ("two", "positive integer"), ("4096", "at most 256")])
def test_issue9_item7_workers_must_be_positive(value, why):
    # msolve -t 4096 hangs and -t 100000 crashes (measured): a usage error, not exit 3
    line = one_line_error(run("cuspcore", "analyze", "--robot", "paper", f"--workers={value}"),
                          "cuspcore: error: argument --workers: ")
    assert why in line


def test_issue9_item7_plot_path_checked_before_computing(tmp_path):
    (tmp_path / "adir.png").mkdir()
    cases = [("/no/such/dir/x.png", "no such directory"),
             (str(tmp_path / "x.foo"), "extension"),
             (str(tmp_path / "plot"), "extension"),
             (str(tmp_path / "adir.png"), "is a directory")]
    for path, why in cases:
        start = time.perf_counter()
        line = one_line_error(run("cuspcore", "analyze", "--robot", "paper", "--plot", path),
                              "cuspcore: error: argument --plot: ")
        assert why in line and time.perf_counter() - start < 10
    line = one_line_error(run("cuspcore", "cusps", "--robot", "paper", "--rho1", "14.98",
                              "--plot", "/no/such/dir/x.png"), "cuspcore: error: argument --plot: ")
    assert "no such directory" in line


def test_issue9_item7_input_limit_at_its_boundary():
    """The rule: p/q in lowest terms with |p|, q <= 10^30; refused by size before converting."""
    assert LIMIT == 10 ** 30
    assert parse_rational("1e30", "x") == 10 ** 30 and parse_rational("-1e30", "x") == -10 ** 30
    assert parse_rational("1e-30", "x") == Fraction(1, 10 ** 30)
    assert parse_rational(f"{10 ** 30}/{10 ** 30 - 1}", "x") == Fraction(10 ** 30, 10 ** 30 - 1)
    # written long, small in lowest terms: trailing zeros, unreduced p/q, 1/2^99 in decimals
    assert parse_rational("1." + "0" * 60, "x") == 1
    assert parse_rational("2" + "0" * 40 + "/1" + "0" * 40, "x") == 2
    assert parse_rational("0." + str(5 ** 99).rjust(99, "0"), "x") == Fraction(1, 2 ** 99)
    for bad in ("1e31", "-1e31", "1e-31", f"{10 ** 30 + 1}", f"1/{10 ** 30 + 1}",
                10 ** 30 + 1, Fraction(1, 10 ** 30 + 1), Decimal("1e31"), "7" * 1001):
        with pytest.raises(ValueError, match="^x: .*input size"):
            parse_rational(bad, "x")
    # refused by their size, not after building a 10^9-digit integer
    start = time.perf_counter()
    for bad in ("1e999999999", "-1e-999999999", Decimal("9e999999999")):
        with pytest.raises(ValueError, match="input size"):
            parse_rational(bad, "x")
    with pytest.raises(ValueError, match="numerator has 5001 digits"):
        parse_rational(10 ** 5000, "x")            # str() of it would fail: the count does not
    assert time.perf_counter() - start < 1


def test_issue9_item7_common_denominator_limit():
    """Over one common denominator the six values need at most 30 digits: this also bounds the
    ratio of two values (a robot does not change when all its lengths are scaled)."""
    # 30 digits over the common denominator 10^28: accepted (only built, not analysed)
    g = Geometry(A2x="15." + "1" * 28, A3x="0", A3y="10", d1="17.04", d2="16.54", d3="20.84")
    assert to_str(g.A2x) == "15." + "1" * 28 and g.as_strings()["A2x"] == "15." + "1" * 28
    # each value passes alone, together they need 32 digits
    with pytest.raises(GeometryError, match=r"^d1: .*A2x, A3x, A3y, d1 written as integers over "
                                            r"their common denominator need 32 digits"):
        Geometry(**dict(GOOD, A2x="1/3", A3x="1/7", A3y="1/11", d1="17." + "0" * 27 + "1"))
    # an absurd ratio: a base 10^-30 times the size of the platform
    with pytest.raises(GeometryError, match="^d1: .*common denominator"):
        Geometry(A2x="1e-30", A3x="0", A3y="1e-30", d1="1e29", d2="1e29", d3="1e29")
    assert [h for _, h in common_heights([("a", Fraction(1, 3)), ("b", Fraction(5, 7))])] == [3, 21]
    check_common_size([("a", Fraction(LIMIT)), ("b", Fraction(1))])
    with pytest.raises(ValueError, match="^b: "):
        check_common_size([("a", Fraction(LIMIT)), ("b", Fraction(1, 2))])


def test_issue9_item7_msolve_input_far_below_the_int_limit():
    """At the limit msolve's input keeps integers far below Python's 4300-digit str() limit
    (writing it would raise otherwise): about 12 x the inputs' digits."""
    from cuspcore.discriminant import dv_polynomials
    from cuspcore.model import VARIABLES
    from cuspcore.msolve import _integer_lines
    g = Geometry(A2x="15." + "9" * 28, A3x="0.1" + "3" * 27, A3y="10." + "7" * 28,
                 d1="17." + "1" * 28, d2="16." + "5" * 28, d3="20." + "8" * 28)
    lines = _integer_lines(VARIABLES, [*g.equations.cusp_curve, *dv_polynomials(g)], 0)
    longest = max(len(t) for line in lines for t in line.replace("-", "+").replace("*", "+").split("+"))
    assert 300 < longest < 600


def test_scaled_rechecks_the_input_limit():
    """A scaled design obeys the input size limit like one typed in; verify reports the scaling
    checks it cannot run as skipped (a design at the limit cannot grow)."""
    g = Geometry(A2x="9" * 30, A3x="0", A3y="9" * 30, d1="9" * 30, d2="9" * 30, d3="9" * 30)
    with pytest.raises(GeometryError, match="input size"):
        g.scaled("3/2")
    s = Geometry("15.91", "0", "10", "17.04", "16.54", "20.84").scaled("3/2")
    assert s.A2x == Fraction("23.865") and s.scaled("2/3").A2x == Fraction("15.91")


def test_issue9_item7_to_str_is_exact_beyond_28_digits():
    # to_str used Decimal division, which rounds to 28 significant digits
    for text in ("17.0400000000000000000000000001", "-0.000000000000000000000000000123456789",
                 "123456789012345678901234567.891"):
        assert to_str(Fraction(text)) == text
    assert to_str(Fraction(3, 2 ** 40)) == "0.0000000000027284841053187847137451171875"


def test_issue9_item7_rho1_uses_the_same_rule():
    with pytest.raises(GeometryError, match="^rho1: .*input size"):
        cusps(PAPER_ROBOT, "1e31")


# -- item 8: study specs --------------------------------------------------------------------

from explore import StudySpecError, candidates, load_spec, parse_spec  # noqa: E402

BASE = {"name": "t", "sampler": "random", "seed": 1, "n": 4, "decimals": 1,
        "params": {"A2x": {"range": [5, 8]}, "A3x": 0, "A3y": {"values": [4, 5]},
                   "d1": 4, "d2": {"range": [3, 5]}, "d3": 4}}


def spec(decimals=1, **params):
    return {**BASE, "decimals": decimals, "params": {**BASE["params"], **params}}


def spec_error(data) -> str:
    with pytest.raises(StudySpecError) as exc:
        candidates(parse_spec(data))
    return str(exc.value)


def write_spec(tmp_path, params: str, top: str = "") -> Path:
    f = tmp_path / "s.toml"
    f.write_text(f'name = "x"\nn = 2\n{top}[params]\nA2x = 15.91\nA3x = 0\nA3y = 10\n{params}')
    return f


def test_issue9_item8_huge_fixed_value(tmp_path):
    msg = spec_error(spec(d1="1e400"))
    assert msg.startswith("params.d1: '1e400' exceeds the input size of the certified pipeline")
    # the same reason, word for word, as cuspcore's for the same value
    with pytest.raises(GeometryError) as exc:
        Geometry(**dict(GOOD, d1="1e400"))
    assert msg.split(": ", 1)[1] == str(exc.value).split(": ", 1)[1]
    f = write_spec(tmp_path, 'd1 = "1e400"\nd2 = 16.54\nd3 = 20.84\n')
    line = one_line_error(run("explore", "run", str(f), "--results", str(tmp_path / "r")),
                          "explore: error: params.d1: '1e400' exceeds the input size")
    assert "10^30" in line and not (tmp_path / "r").exists()


def test_issue9_item8_huge_range_with_decimals(tmp_path):
    assert spec_error(spec(decimals=12, d2={"range": [16, 1e300]})).startswith(
        "params.d2.range: '1e+300' exceeds the input size")
    # each end is accepted, but the sampled 12-decimal values would need 38 digits
    msg = spec_error(spec(decimals=12, d2={"range": [16, 1e25]}))
    assert msg.startswith("params.d2.range: designs sampled with decimals = 12 would exceed the "
                          "input size") and "38 digits" in msg
    f = write_spec(tmp_path, "d1 = 17.04\nd2 = { range = [16, 1e300] }\nd3 = 20.84\n",
                   top="decimals = 12\n")
    one_line_error(run("explore", "run", str(f), "--results", str(tmp_path / "r")),
                   "explore: error: params.d2.range: '1e+300' exceeds the input size")
    # at the limit the designs are sampled and every one is a valid cuspcore Geometry
    ok = candidates(parse_spec(spec(decimals=12, d1={"range": [4, 1e17]}, d2={"range": [3, 1e17]},
                                    d3={"range": [4, 1e17]})))
    assert len(ok) == 4 and all(c.invalid is None for c in ok)


def test_issue9_item8_non_utf8_spec(tmp_path):
    f = tmp_path / "latin1.toml"
    f.write_bytes('name = "x"\ndescription = "Étude"\n'.encode("latin-1"))
    with pytest.raises(StudySpecError, match=r"latin1\.toml: not a UTF-8 text file \(byte 26 is 0xc9\)"):
        load_spec(f)
    one_line_error(run("explore", "run", str(f), "--results", str(tmp_path / "r")),
                   f"explore: error: {f}: not a UTF-8 text file")


@pytest.mark.parametrize("name, ok", [("1study", False), ("_x", False), ("-x", False),
                                      (".x", False), ("x1", True), ("Study_2.b-c", True)])
def test_issue9_item8_name_must_start_with_a_letter(name, ok):
    if ok:
        assert parse_spec({**BASE, "name": name}).name == name
    else:
        msg = spec_error({**BASE, "name": name})
        assert msg.startswith("name: required, a letter then letters, digits")


# -- item 11 (part) -------------------------------------------------------------------------

def test_issue9_item11_verify_timeout_is_passed_through(monkeypatch, capsys):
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


def test_issue9_item11_no_doubled_braces():
    msg = spec_error(spec(A2x=[5, 8]))
    assert "{ range = [lo, hi] }" in msg and "{ values = [...] }" in msg and "{{" not in msg


def test_issue9_item11_geometry_fields_come_from_cuspcore():
    import explore.study.spec
    assert explore.study.spec.FIELDS is cuspcore.Geometry.FIELDS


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
def test_issue9_item11_one_parser_one_format(module, args, prefix, see):
    from cuspcore.cli import OneLineParser, build_parser
    from explore.cli import _parser
    assert type(build_parser()) is OneLineParser and type(_parser()) is OneLineParser
    line = one_line_error(run(module, *args), prefix)
    assert line.endswith(see)
