"""Bad input and the input size limit: one line naming the field and the reason, exit status 2,
before anything is computed (ValueError in the API); the size limit of the certified pipeline is
one rule (cuspcore.arith.exact) for geometries, rho1 and scaled designs, exact to the last digit."""
import tracemalloc
from decimal import Decimal
from fractions import Fraction

import pytest

from cuspcore import Geometry, GeometryError, PAPER_ROBOT, cusps
from cuspcore.arith.exact import LIMIT, check_common_size, common_heights, parse_rational, to_str

GOOD = dict(A2x="15.91", A3x="0", A3y="10", d1="17.04", d2="16.54", d3="20.84")
GEOMETRY_ARGS = [f"--{k}={v}" for k, v in GOOD.items()]

BAD = [
    (dict(GOOD, d3="40"), "d3", "triangle"),            # violates the triangle inequality
    (dict(GOOD, d1="3", d2="4", d3="7"), "d3", "degenerate"),  # flat platform
    (dict(GOOD, A3y="0"), "A3y", "collinear"),
    (dict(GOOD, A2x="0"), "A2x", "positive"),
    (dict(GOOD, d2="-1"), "d2", "positive"),
    (dict(GOOD, A3x="1,5"), "A3x", "not a number"),
    (dict(GOOD, d1="nan"), "d1", "not a number"),
]


@pytest.mark.parametrize("fields,field,reason", BAD)
def test_api_rejects(fields, field, reason):
    with pytest.raises(GeometryError) as err:
        Geometry(**fields)
    assert isinstance(err.value, ValueError)
    assert str(err.value).startswith(field + ":") and reason in str(err.value)


@pytest.mark.parametrize("fields,field,reason", BAD)
def test_cli_rejects(cli, fields, field, reason):
    args = [a for k, v in fields.items() for a in (f"--{k}={v}",)]
    proc = cli("cuspcore", "analyze", *args)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0] and reason in lines[0]
    with pytest.raises(GeometryError) as err:
        Geometry(**fields)
    assert str(err.value) in lines[0]


@pytest.mark.parametrize("rho1", ["0", "-2", "x"])
def test_rho1_must_be_positive_number(cli, rho1):
    proc = cli("cuspcore", "cusps", "--robot", "paper", f"--rho1={rho1}")
    assert proc.returncode == 2 and "rho1" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    with pytest.raises(GeometryError, match="rho1"):
        cusps(PAPER_ROBOT, rho1)


def test_floats_are_refused_exact_strings_kept():
    with pytest.raises(GeometryError, match="A2x"):
        Geometry(**dict(GOOD, A2x=15.91))
    g = Geometry(**GOOD)
    assert g.A2x == Fraction(1591, 100) and g == PAPER_ROBOT
    assert Geometry(**dict(GOOD, A3x="1/3")).as_strings()["A3x"] == "1/3"


def test_transformations():
    g = PAPER_ROBOT
    assert g.mirror().A3y == -g.A3y and g.mirror().sigma == -1 and g.mirror().mirror() == g
    assert g.platform_mirror().sigma == -1 and g.platform_mirror().A3y == g.A3y
    s = g.scaled("2")
    assert s.d1 == 2 * g.d1 and s.beta == 4 * g.beta
    with pytest.raises(GeometryError, match="k"):
        g.scaled(0)


# -- the input size limit ---------------------------------------------------------------------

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
def test_huge_decimal_is_one_line(cli, one_line_error, cmd, field, value, why):
    args = args_with(field, value) if field != "rho1" else ["--robot", "paper", f"--rho1={value}"]
    line = one_line_error(cli("cuspcore", cmd, *args), f"cuspcore: error: {field}: ")
    assert why in line and "input size" in line and "10^30" in line


def test_input_limit_at_its_boundary():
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
    # refused by their size, not after building a 10^9-digit integer (~415 MB): the memory
    # allocated while refusing them stays small
    tracemalloc.start()
    try:
        for bad in ("1e999999999", "-1e-999999999", Decimal("9e999999999")):
            with pytest.raises(ValueError, match="input size"):
                parse_rational(bad, "x")
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 1_000_000
    with pytest.raises(ValueError, match="numerator has 5001 digits"):
        parse_rational(10 ** 5000, "x")            # str() of it would fail: the count does not


def test_common_denominator_limit():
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


def test_msolve_input_stays_far_below_the_int_limit():
    """At the limit msolve's input keeps integers far below Python's 4300-digit str() limit
    (writing it would raise otherwise): about 12 x the inputs' digits."""
    from cuspcore.analysis.discriminant import dv_polynomials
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


def test_to_str_is_exact_beyond_28_digits():
    # to_str used Decimal division, which rounds to 28 significant digits
    for text in ("17.0400000000000000000000000001", "-0.000000000000000000000000000123456789",
                 "123456789012345678901234567.891"):
        assert to_str(Fraction(text)) == text
    assert to_str(Fraction(3, 2 ** 40)) == "0.0000000000027284841053187847137451171875"


def test_rho1_obeys_the_same_input_limit():
    with pytest.raises(GeometryError, match="^rho1: .*input size"):
        cusps(PAPER_ROBOT, "1e31")
