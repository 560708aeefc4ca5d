"""Property tests over random geometries (docs/design.md section 4).

Analyses cost seconds, so one generated geometry feeds every property: ``test_invariants``
analyses the robot, its mirror platform, its full mirror and a scaled copy once (concurrently,
one msolve process each) and then checks parity, mirror and scale invariance, the counts against
a direct solve of the paper's full 9-equation system at random rationals, multiplicity 3 of the
direct kinematics at every cusp found there, and the last interval against a very large rho1.

Profiles (tests/hypothesis_profiles.py): ``ci`` by default (6 derandomized examples; 40 in the
slow variant ``test_invariants_on_more_geometries``),
``thorough`` (300) with ``CUSPCORE_HYPOTHESIS_PROFILE=thorough`` or
``python3 -m pytest -p tests.hypothesis_profiles --hypothesis-profile=thorough``.
"""
from __future__ import annotations

import random
from concurrent.futures import ThreadPoolExecutor
from decimal import Decimal
from fractions import Fraction

import pytest

import hypothesis_profiles  # noqa: F401  (registers and loads the profiles before @given)
from hypothesis import event, given, note, settings, strategies as st
from strategies import MARGIN, MIN_ALTITUDE, geometries, min_altitude_squared, similar_to_base

from cuspcore import DegenerateGeometry, Geometry, analyze, cusps
from cuspcore.analysis.counting import default_workers
from cuspcore.checks.verify import (direct_count, direct_solutions, dk_multiplicity, large_rho1,
                             random_samples, same_dv)

SCALES = (Fraction(2), Fraction(3, 2), Fraction(1, 2), Fraction(7, 5))
N_RANDOM = 2


def directly_similar(g: Geometry) -> bool:
    """Platform similar to the base with the same orientation (B_i <-> A_i): the degenerate
    family of docs/design.md section 4 (its cusps are not simple)."""
    return similar_to_base(g) and (g.A3y > 0) == (g.sigma > 0)


def analyze_all(robots: dict) -> dict:
    """analyze() of every robot, concurrently; a ``DegenerateGeometry`` is returned, not raised."""
    def run(g):
        try:
            return analyze(g, workers=1)
        except DegenerateGeometry as exc:
            return exc
    with ThreadPoolExecutor(max_workers=default_workers()) as pool:
        futures = {key: pool.submit(run, g) for key, g in robots.items()}
        return {key: f.result() for key, f in futures.items()}


def counts(a) -> list[int]:
    return [iv.cusps for iv in a.intervals]


@given(g=geometries(), k=st.sampled_from(SCALES), seed=st.integers(0, 2 ** 20))
def test_invariants(g, k, seed):
    check_invariants(g, k, seed)


@pytest.mark.slow
@settings(max_examples=hypothesis_profiles.SLOW_EXAMPLES)
@given(g=geometries(), k=st.sampled_from(SCALES), seed=st.integers(0, 2 ** 20))
def test_invariants_on_more_geometries(g, k, seed):
    check_invariants(g, k, seed)


def check_invariants(g, k, seed):
    """The invariants of docs/design.md section 4 on one random design (module docstring)."""
    note(f"geometry: {g}  (exact: {g.as_strings()}), k={k}, seed={seed}")
    robots = {"robot": g, "platform mirror": g.platform_mirror(), "full mirror": g.mirror(),
              f"scaled by {k}": g.scaled(k)}
    results = analyze_all(robots)
    for key, res in results.items():
        if isinstance(res, DegenerateGeometry):
            event(f"DegenerateGeometry ({key})")
            note(f"{key} {robots[key]}: DegenerateGeometry: {res}")
            # Only the known degenerate family may be refused; anything else is a bug.
            assert directly_similar(robots[key]), (
                f"{key} {robots[key]} refused as degenerate although its platform is not "
                f"directly similar to its base: {res}")
            return
    a, pm, fm, sc = (results[key] for key in robots)
    event(f"{len(a.dv_points) // 5 * 5}+ DV points")

    # parity, both platform orientations (they are different robots)
    for key in ("robot", "platform mirror"):
        assert all(n % 2 == 0 for n in counts(results[key])), (key, counts(results[key]))

    # full mirror: same DV (exact intervals overlap), same counts; scaling: DV times k
    ok, text = same_dv(a, fm)
    assert ok, f"full mirror: {text}"
    ok, text = same_dv(a, sc, k)
    assert ok, f"scaling by {k}: {text}"

    # consistency with the paper's full 9-equation system, and multiplicity 3 at the cusps
    for i, v in random_samples(a, N_RANDOM, random.Random(seed)):
        iv = a.intervals[i]
        assert iv.contains(v)
        own, other = direct_solutions(g, v)
        assert len(own) == iv.cusps, f"rho1={v}: direct solve {len(own)} vs interval count {iv.cusps}"
        if other is not None:   # None: the mirror platform is degenerate (rational b3y only)
            assert len(other) == pm.count_at(v), f"rho1={v}: mirror platform {len(other)} vs {pm.count_at(v)}"
        points = cusps(g, v)
        assert len(points) == len(own)
        for p in points:
            m = dk_multiplicity(g, v, p)
            assert m.passed, f"rho1={v}, cusp rho2={p.rho2:.9g} rho3={p.rho3:.9g}: {m.reason}"

    # the last interval reaches infinity
    big = large_rho1(a)
    assert direct_count(g, big) == a.intervals[-1].cusps, f"rho1={big}"


@settings(max_examples=300)
@given(g=geometries())
def test_strategy_gives_design_study_geometries(g):
    """The strategy's contract: ranges, 1-2 decimals, a platform triangle with a margin."""
    for name, lo, hi in (("A2x", 5, 25), ("A3x", -10, 20), ("d1", 5, 25), ("d2", 5, 25), ("d3", 5, 25)):
        assert lo <= getattr(g, name) <= hi, name
    assert 5 <= abs(g.A3y) <= 20
    for name in Geometry.FIELDS:
        assert (getattr(g, name) * 100).denominator == 1, name    # at most 2 decimals
        Decimal(g.as_strings()[name])                               # an exact decimal string
    d = sorted((g.d1, g.d2, g.d3))
    assert d[2] <= d[0] + d[1] - MARGIN
    assert min_altitude_squared(g.d1, g.d2, g.d3) >= MIN_ALTITUDE ** 2
    assert g.beta > 0 and g.sigma in (1, -1)


def test_a_profile_of_ours_is_active():
    """Importing hypothesis_profiles loaded ``ci`` (or the profile chosen on the command line):
    at least 6 derandomized-or-more examples, no deadline for multi-second examples."""
    name = settings.get_current_profile_name()
    assert name in hypothesis_profiles.PROFILES, name
    assert settings.default.deadline is None
    assert settings.default.max_examples >= hypothesis_profiles.CI_EXAMPLES
    if name == "ci":
        assert settings.default.derandomize and settings.default.database is None
