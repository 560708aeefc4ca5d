"""Study specs: strict validation (errors name the key, no doubled braces), the input size limit
and UTF-8 of a spec, the study's name, the embedded studies, and the CLI's one line and exit 2."""
import subprocess
import sys
from pathlib import Path

import pytest

import cuspcore
from cuspcore import Geometry, GeometryError
from explore import StudySpecError, candidates, load_spec, parse_spec

ROOT = Path(__file__).resolve().parents[2]

BASE = {"name": "t", "sampler": "random", "seed": 1, "n": 4, "decimals": 1,
        "params": {"A2x": {"range": [5, 8]}, "A3x": 0, "A3y": {"values": [4, 5]},
                   "d1": 4, "d2": {"range": [3, 5]}, "d3": 4}}


def spec(**changes):
    data = {**BASE, "params": dict(BASE["params"])}
    for key, value in changes.items():
        if key.startswith("params_"):
            data["params"][key[7:]] = value
        elif value is None:
            data.pop(key, None)
        else:
            data[key] = value
    return data


def error_of(data) -> str:
    with pytest.raises(StudySpecError) as exc:
        s = parse_spec(data)
        candidates(s)
    return str(exc.value)


def test_valid_spec_defaults():
    s = parse_spec(spec())
    assert s.workers == 2 and s.backend == "joblib" and s.sigmas == (1,) and s.timeout > 0
    assert [p.name for p in s.varying] == ["A2x", "A3y", "d2"]
    assert len(candidates(s)) == 4


@pytest.mark.parametrize("data, key", [
    (spec(frobnicate=1), "frobnicate"),
    (spec(params_A2x={"range": [5, 8], "stepz": 3}), "params.A2x.stepz"),
    (spec(params_q=1), "params.q"),
    (spec(constraints={"min_area": 3}), "constraints.min_area"),
])
def test_unknown_key_is_named(data, key):
    assert error_of(data).startswith(f"{key}: unknown key")


@pytest.mark.parametrize("rng", [[5, 5], [8, 5]])
def test_empty_range(rng):
    assert error_of(spec(params_A2x={"range": rng})).startswith("params.A2x.range: empty range")


def test_zero_geometries():
    assert error_of(spec(n=0)).startswith("n: a study needs at least one geometry")


def test_missing_parameter_and_missing_n():
    data = spec()
    del data["params"]["d3"]
    assert error_of(data).startswith("params.d3: missing")
    assert error_of(spec(n=None)).startswith("n: required")


@pytest.mark.parametrize("constraints, key", [
    ({"min_base_area": 1000}, "constraints.min_base_area: impossible"),
    ({"min_platform_area": 1000}, "constraints.min_platform_area: impossible"),
])
def test_impossible_constraints(constraints, key):
    assert error_of(spec(constraints=constraints)).startswith(key)


def test_impossible_triangle():
    msg = error_of(spec(params_d1={"range": [20, 30]}))
    assert msg.startswith("constraints.platform_triangle: impossible")


def test_too_few_distinct_designs():
    # A2x in [5, 8] at 0 decimals has 4 values, A3y 2 values, d2 3 values: 24 designs
    assert error_of(spec(n=25, decimals=0)).startswith("n: asks for 25 distinct designs")
    assert len(candidates(parse_spec(spec(n=24, decimals=0)))) == 24


@pytest.mark.parametrize("data, prefix", [
    (spec(sigma="both", n=3), "n: with sigma"),
    (spec(sigma=2), "sigma:"),
    (spec(sampler="halton"), "sampler:"),
    (spec(backend="spark"), "backend:"),
    (spec(timeout=0), "timeout:"),
    (spec(workers=0), "workers:"),
    (spec(decimals=40), "decimals:"),
    (spec(name="../x"), "name:"),
    (spec(params_A2x=[5, 8]), "params.A2x: a bare list is ambiguous"),
    (spec(params_d1={"range": [0, 3]}), "params.d1: d1 is a length"),
    (spec(params_A2x={"values": []}), "params.A2x.values:"),
    (spec(params_A2x={"values": [5, 5]}), "params.A2x.values: values must be distinct"),
    (spec(params_A2x={"value": 5, "range": [1, 2]}), "params.A2x: give exactly one"),
    (spec(params_A2x="abc"), "params.A2x: 'abc' is not a number"),
    (spec(params_A2x={"range": [5.01, 5.09]}), "params.A2x.range: holds no number"),
    (spec(scheduler="tcp://x:1"), "scheduler: only used with"),
])
def test_bad_values_name_their_key(data, prefix):
    assert error_of(data).startswith(prefix)


def test_rare_constraints_fail_by_sampling():
    # feasible by the interval bounds, but d1 = 15 with d2, d3 < 7.6 never makes a triangle
    data = spec(params_d1=15, params_d2={"range": [3, 7.4]}, params_d3={"range": [3, 7.5]})
    assert error_of(data).startswith("constraints.platform_triangle")


def test_toml_floats_are_read_as_the_decimals_written(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('name = "x"\nn = 1\nsampler = "grid"\n[params]\nA2x = 15.91\nA3x = 0\n'
                 'A3y = "10"\nd1 = 17.04\nd2 = "16.54"\nd3 = 20.84\n')
    (c,) = candidates(load_spec(f))
    assert c.values == {"A2x": "15.91", "A3x": "0", "A3y": "10", "d1": "17.04", "d2": "16.54",
                        "d3": "20.84"}


def test_file_errors(tmp_path):
    with pytest.raises(StudySpecError, match="cannot read"):
        load_spec(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("name = \n")
    with pytest.raises(StudySpecError, match="not valid TOML"):
        load_spec(bad)


def test_embedded_studies():
    qs = candidates(load_spec(ROOT / "studies" / "quickstart.toml"))
    assert len(qs) == 40 and all(c.invalid is None for c in qs)
    paper = candidates(load_spec(ROOT / "studies" / "paper.toml"))
    assert [(c.values["A2x"], c.values["d3"], c.sigma) for c in paper] == \
        [("15.91", "20.84", 1), ("15.91", "20.84", -1)]
    many = load_spec(ROOT / "studies" / "many_cusps.toml")
    assert many.n >= 2000 and many.sampler == "sobol"


def test_cli_bad_spec_exits_2_with_one_line(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('name = "x"\nn = 2\ncolour = "red"\n[params]\nA2x = 1\nA3x = 0\nA3y = 1\n'
                 'd1 = 1\nd2 = 1\nd3 = 1\n')
    p = subprocess.run([sys.executable, "-m", "explore", "run", str(f), "--results",
                        str(tmp_path / "r")], capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("explore: error: colour: unknown key")
    assert not (tmp_path / "r").exists()      # failed before touching the results


def test_geometry_fields_come_from_cuspcore():
    import explore.study.spec
    assert explore.study.spec.FIELDS is cuspcore.Geometry.FIELDS


def test_messages_have_no_doubled_braces():
    msg = error_of(spec(params_A2x=[5, 8]))
    assert "{ range = [lo, hi] }" in msg and "{ values = [...] }" in msg and "{{" not in msg


@pytest.mark.parametrize("name, ok", [("1study", False), ("_x", False), ("-x", False),
                                      (".x", False), ("x1", True), ("Study_2.b-c", True)])
def test_name_must_start_with_a_letter(name, ok):
    if ok:
        assert parse_spec({**BASE, "name": name}).name == name
    else:
        msg = error_of({**BASE, "name": name})
        assert msg.startswith("name: required, a letter then letters, digits")


# -- the input size limit and the file's encoding ---------------------------------------------

def write_spec(tmp_path, params: str, top: str = "") -> Path:
    """A spec file with the paper's base and ``params`` (TOML text) for the platform."""
    f = tmp_path / "s.toml"
    f.write_text(f'name = "x"\nn = 2\n{top}[params]\nA2x = 15.91\nA3x = 0\nA3y = 10\n{params}')
    return f


def test_huge_fixed_value_is_refused_like_in_cuspcore(cli, one_line_error, paper_fields,
                                                      tmp_path):
    msg = error_of(spec(params_d1="1e400"))
    assert msg.startswith("params.d1: '1e400' exceeds the input size of the certified pipeline")
    # the same reason, word for word, as cuspcore's for the same value
    with pytest.raises(GeometryError) as exc:
        Geometry(**dict(paper_fields, d1="1e400"))
    assert msg.split(": ", 1)[1] == str(exc.value).split(": ", 1)[1]
    f = write_spec(tmp_path, 'd1 = "1e400"\nd2 = 16.54\nd3 = 20.84\n')
    line = one_line_error(cli("explore", "run", str(f), "--results", str(tmp_path / "r")),
                          "explore: error: params.d1: '1e400' exceeds the input size")
    assert "10^30" in line and not (tmp_path / "r").exists()


def test_huge_range_or_decimals_exceed_the_input_limit(cli, one_line_error, tmp_path):
    assert error_of(spec(decimals=12, params_d2={"range": [16, 1e300]})).startswith(
        "params.d2.range: '1e+300' exceeds the input size")
    # each end is accepted, but the sampled 12-decimal values would need 38 digits
    msg = error_of(spec(decimals=12, params_d2={"range": [16, 1e25]}))
    assert msg.startswith("params.d2.range: designs sampled with decimals = 12 would exceed the "
                          "input size") and "38 digits" in msg
    f = write_spec(tmp_path, "d1 = 17.04\nd2 = { range = [16, 1e300] }\nd3 = 20.84\n",
                   top="decimals = 12\n")
    one_line_error(cli("explore", "run", str(f), "--results", str(tmp_path / "r")),
                   "explore: error: params.d2.range: '1e+300' exceeds the input size")
    # at the limit the designs are sampled and every one is a valid cuspcore Geometry
    ok = candidates(parse_spec(spec(decimals=12, params_d1={"range": [4, 1e17]},
                                    params_d2={"range": [3, 1e17]},
                                    params_d3={"range": [4, 1e17]})))
    assert len(ok) == 4 and all(c.invalid is None for c in ok)


def test_non_utf8_spec_is_refused(cli, one_line_error, tmp_path):
    f = tmp_path / "latin1.toml"
    f.write_bytes('name = "x"\ndescription = "Étude"\n'.encode("latin-1"))
    with pytest.raises(StudySpecError, match=r"latin1\.toml: not a UTF-8 text file \(byte 26 is 0xc9\)"):
        load_spec(f)
    one_line_error(cli("explore", "run", str(f), "--results", str(tmp_path / "r")),
                   f"explore: error: {f}: not a UTF-8 text file")
