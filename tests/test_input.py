"""Bad input: one line naming the field and the reason, exit status 2; ValueError in the API."""
import subprocess
import sys
from fractions import Fraction

import pytest

from cuspcore import Geometry, GeometryError, PAPER_ROBOT, cusps

GOOD = dict(A2x="15.91", A3x="0", A3y="10", d1="17.04", d2="16.54", d3="20.84")

BAD = [
    (dict(GOOD, d3="40"), "d3", "triangle"),            # violates the triangle inequality
    (dict(GOOD, d1="3", d2="4", d3="7"), "d3", "degenerate"),  # flat platform
    (dict(GOOD, A3y="0"), "A3y", "collinear"),
    (dict(GOOD, A2x="0"), "A2x", "positive"),
    (dict(GOOD, d2="-1"), "d2", "positive"),
    (dict(GOOD, A3x="1,5"), "A3x", "not a number"),
    (dict(GOOD, d1="nan"), "d1", "not a number"),
]


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "cuspcore", *args], capture_output=True, text=True)


@pytest.mark.parametrize("fields,field,reason", BAD)
def test_api_rejects(fields, field, reason):
    with pytest.raises(GeometryError) as err:
        Geometry(**fields)
    assert isinstance(err.value, ValueError)
    assert str(err.value).startswith(field + ":") and reason in str(err.value)


@pytest.mark.parametrize("fields,field,reason", BAD)
def test_cli_rejects(fields, field, reason):
    args = [a for k, v in fields.items() for a in (f"--{k}={v}",)]
    proc = run_cli("analyze", *args)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0] and reason in lines[0]
    with pytest.raises(GeometryError) as err:
        Geometry(**fields)
    assert str(err.value) in lines[0]


@pytest.mark.parametrize("rho1", ["0", "-2", "x"])
def test_rho1_must_be_positive_number(rho1):
    proc = run_cli("cusps", "--robot", "paper", f"--rho1={rho1}")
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
