"""The designs of a study: samplers (determinism, exact decimals, stratification), grids,
constraints, stable ids, and a lazy stream of designs (a million start at once, in flat
memory)."""
import tomllib
import tracemalloc
from fractions import Fraction

import numpy as np
import pytest

import explore
from explore import candidates, geometry_id, parse_spec
from explore.study.design import exact_str, iter_candidates, study_size
from explore.study.samplers import latin_points, sobol_points

PARAMS = {"A2x": {"range": [5, 25]}, "A3x": {"range": [-10, 20]}, "A3y": {"range": [3, 25]},
          "d1": {"range": [3, 25]}, "d2": {"range": [3, 25]}, "d3": {"range": [3, 25]}}


def study(**kw):
    data = {"name": "s", "n": 64, "decimals": 2, "seed": 7, "params": PARAMS}
    data.update(kw)
    return parse_spec(data)


@pytest.mark.parametrize("sampler", ["random", "sobol", "latin"])
def test_deterministic_and_exact(sampler):
    a, b = candidates(study(sampler=sampler)), candidates(study(sampler=sampler))
    assert a == b and len(a) == 64
    assert len({c.geometry_id for c in a}) == 64
    other = candidates(study(sampler=sampler, seed=8))
    assert [c.values for c in other] != [c.values for c in a]
    for c in a:
        for f, v in c.values.items():
            q = Fraction(v)
            assert (q * 100).denominator == 1                  # at most 2 decimals, exactly
            lo, hi = (Fraction(x) for x in PARAMS[f]["range"])
            assert lo <= q <= hi
        d1, d2, d3 = (Fraction(c.values[k]) for k in ("d1", "d2", "d3"))
        assert d1 < d2 + d3 and d2 < d1 + d3 and d3 < d1 + d2   # platform_triangle default
        assert c.invalid is None


@pytest.mark.parametrize("sampler", ["random", "sobol"])
def test_streams_are_prefix_stable(sampler):
    small, large = candidates(study(sampler=sampler, n=20)), candidates(study(sampler=sampler))
    assert [c.geometry_id for c in large[:20]] == [c.geometry_id for c in small]


def test_sobol_matches_scipy_unscrambled():
    qmc = pytest.importorskip("scipy.stats.qmc")
    ref = qmc.Sobol(d=6, scramble=False).random(256)
    assert np.array_equal(sobol_points(0, 256, 6, None), ref)


def test_sobol_is_a_net_with_and_without_shift():
    for seed in (None, 3):
        pts = sobol_points(0, 64, 6, seed)
        for j in range(6):                      # each 1-D projection: one point per 1/64 bin
            assert sorted((pts[:, j] * 64).astype(int)) == list(range(64))
        for j, k in ((0, 1), (2, 5)):           # 2-D projections: one point per 1/8 x 1/8 box
            boxes = {(int(x * 8), int(y * 8)) for x, y in pts[:, [j, k]]}
            assert len(boxes) == 64


def test_latin_stratifies():
    pts = latin_points(50, 4, np.random.default_rng(0))
    for j in range(4):
        assert sorted((pts[:, j] * 50).astype(int)) == list(range(50))


def test_grid():
    s = parse_spec({"name": "g", "sampler": "grid", "decimals": 1, "sigma": "both",
                    "params": {"A2x": {"range": [10, 12], "steps": 3}, "A3x": 0,
                               "A3y": {"values": [5, 6]}, "d1": 4, "d2": 4, "d3": 4}})
    c = candidates(s)
    assert len(c) == 3 * 2 * 2
    assert [(x.values["A2x"], x.values["A3y"], x.sigma) for x in c[:4]] == \
        [("10", "5", 1), ("10", "5", -1), ("10", "6", 1), ("10", "6", -1)]
    assert {x.values["A2x"] for x in c} == {"10", "11", "12"}
    # steps derived from n: the largest common level count that fits
    s = parse_spec({"name": "g", "sampler": "grid", "n": 30, "decimals": 2,
                    "params": {"A2x": {"range": [10, 12]}, "A3x": 0, "A3y": {"range": [5, 6]},
                               "d1": 4, "d2": 4, "d3": 4}})
    assert len(candidates(s)) == 25


def test_invalid_geometries_are_kept_with_their_message():
    s = parse_spec({"name": "i", "sampler": "grid", "constraints": {"platform_triangle": False},
                    "params": {"A2x": 5, "A3x": 0, "A3y": {"values": [0, 4]}, "d1": 3, "d2": 3,
                               "d3": {"values": [3, 9]}}})
    c = candidates(s)
    assert len(c) == 4
    msgs = {(x.values["A3y"], x.values["d3"]): x.invalid for x in c}
    assert msgs[("4", "3")] is None
    assert msgs[("0", "3")].startswith("A3y:")
    assert msgs[("4", "9")].startswith("d3:")


def test_geometry_id_is_exact_and_stable():
    v = {"A2x": Fraction("15.91"), "A3x": 0, "A3y": 10, "d1": Fraction("17.04"),
         "d2": Fraction("16.54"), "d3": Fraction("20.84")}
    same = dict(v, A3y=Fraction("10.000"))
    assert geometry_id(v, 1) == geometry_id(same, 1) != geometry_id(v, -1)
    assert geometry_id(v, 1) == "04cd723ee0c56c20"      # pinned: ids must never change
    assert exact_str(Fraction("-0.05")) == "-0.05" and exact_str(Fraction(1, 3)) == "1/3"
    assert exact_str(Fraction(-7, 2)) == "-3.5" and exact_str(Fraction(12)) == "12"


def test_designs_are_lazy_and_memory_is_flat(study_text):
    spec = explore.parse_spec(tomllib.loads(study_text("million")))
    assert study_size(spec) == 1_000_000
    stream = iter_candidates(spec)
    first = next(stream)
    assert first.index == 0

    def peak(count):
        tracemalloc.start()
        for _, _ in zip(range(count), iter_candidates(spec)):
            pass
        top = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        return top
    small, large = peak(2_000), peak(20_000)
    # only duplicate detection grows: well under 200 bytes per design (a design's objects
    # take ~2 KB, which is what a list of candidates cost)
    assert (large - small) / 18_000 < 200, (small, large)


from hypothesis import given, settings, strategies as st  # noqa: E402


@given(st.fractions(max_denominator=10 ** 6))
def test_exact_str_round_trips(q):
    assert Fraction(exact_str(q)) == q


@settings(max_examples=30, deadline=None)
@given(lo=st.integers(1, 30), width=st.integers(1, 10), decimals=st.integers(0, 3),
       seed=st.integers(0, 2 ** 32), sampler=st.sampled_from(["random", "sobol", "latin"]))
def test_samples_stay_in_range_on_the_decimal_grid(lo, width, decimals, seed, sampler):
    s = parse_spec({"name": "h", "n": 8, "decimals": decimals, "seed": seed, "sampler": sampler,
                    "constraints": {"platform_triangle": False},
                    "params": {"A2x": {"range": [lo, lo + width]}, "A3x": 0, "A3y": 5,
                               "d1": 4, "d2": 4, "d3": 4}})
    try:
        cands = candidates(s)
    except Exception as exc:     # only when the decimals hold fewer than 8 values
        assert str(exc).startswith("n: asks for 8 distinct designs")
        assert (width * 10 ** decimals + 1) < 8
        return
    values = [Fraction(c.values["A2x"]) for c in cands]
    assert len(set(values)) == 8 and all(lo <= v <= lo + width for v in values)
    assert all((v * 10 ** decimals).denominator == 1 for v in values)
    assert candidates(s) == cands
