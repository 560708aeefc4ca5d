"""Both platform orientations from one DV call: ``analyze_both`` / ``analyze_orientations`` give
exactly what ``analyze`` gives for each robot alone, and share the msolve calls they can."""
from dataclasses import replace

import pytest

from cuspcore import (PAPER_ROBOT, Analysis, DegenerateGeometry, Geometry, MsolveTimeout, analyze,
                      analyze_both, analyze_orientations, msolve)
from cuspcore.analysis import discriminant
from cuspcore.analysis.discriminant import SharedDV, dv_solutions, dv_system

# docs/design.md section 6, Table 3: the counts of the paper's robot, interval by interval
PAPER_COUNTS = [0, 2, 4, 2, 4, 6, 8, 6, 8, 6, 8, 6, 8, 6, 8, 6, 8, 10, 8, 6, 8, 6, 4]

DESIGNS = [PAPER_ROBOT,
           Geometry("10", "3", "8", "9", "7", "6", 1),             # tests/cuspcore/test_counting.py
           Geometry("12.5", "-4", "9.5", "11", "14", "8.5", 1),
           Geometry("12.77", "1.28", "5.95", "20.3", "10.63", "18.4", 1),   # tests/cuspcore/test_verify.py
           Geometry("24.5", "17.4", "21.7", "10.4", "4", "8", 1),  # 12 cusps (docs/design.md section 8)
           Geometry("19.8", "8.2", "23", "17.6", "10.5", "9", 1)]  # 12 cusps
# A2x=8, A3=(0,6), d=(4,5,3): rational b3y; sigma=+1 is directly similar to the base
# (degenerate), sigma=-1 inversely similar (a generic robot)
RATIONAL = Geometry(8, 0, 6, 4, 5, 3, 1)


def _table(a: Analysis):
    return ([(p.lo, p.hi, p.solutions) for p in a.dv_points], [iv.cusps for iv in a.intervals])


def _dv_calls(monkeypatch, g):
    """Counts the msolve calls of the DV system of ``g`` (by precision) and all msolve calls."""
    calls = {"dv": [], "all": 0}
    real = msolve.real_solutions
    systems = [dv_system(g)]

    def counting(variables, polys, **kw):
        calls["all"] += 1
        if any(list(polys) == s for s in systems):
            calls["dv"].append(kw.get("precision", 128))
        return real(variables, polys, **kw)
    monkeypatch.setattr(msolve, "real_solutions", counting)
    return calls


# four designs in the fast suite, the two 12-cusp designs (larger DV systems) in the slow one
@pytest.mark.parametrize("g", DESIGNS[:4] + [pytest.param(g, marks=pytest.mark.slow)
                                              for g in DESIGNS[4:]], ids=str)
def test_analyze_both_equals_analyze_of_each_orientation(g):
    alone = analyze(g, workers=1), analyze(g.platform_mirror(), workers=1)
    both = analyze_both(g)
    for a, b in zip(both, alone):
        assert a.geometry == b.geometry
        assert _table(a) == _table(b)
        assert all(iv.contains(iv.sample) for iv in a.intervals)
    if g == PAPER_ROBOT:
        assert _table(both[0])[1] == PAPER_COUNTS


def test_one_dv_call_serves_both_orientations(monkeypatch):
    g = DESIGNS[1]
    assert g.b3y_rational is None
    calls = _dv_calls(monkeypatch, g)
    analyze_both(g)
    assert calls["dv"] == [128]
    shared = calls["all"]
    calls["all"] = 0
    analyze(g, workers=1)
    analyze(g.platform_mirror(), workers=1)
    assert calls["dv"] == [128, 128, 128]
    # the last slice is shared too (the first interval needs none: no cusp over rho1 = 0)
    assert shared <= calls["all"] - 1 - 1


def test_rational_b3y_failure_belongs_to_its_orientation(monkeypatch):
    assert RATIONAL.b3y_rational is not None
    calls = _dv_calls(monkeypatch, RATIONAL)
    results = analyze_orientations(RATIONAL)
    g1, r1 = next(results)
    before = calls["all"]          # yielded before the other orientation is computed
    g2, r2 = next(results)
    assert next(results, None) is None
    assert calls["all"] > before
    assert (g1.sigma, g2.sigma) == (1, -1) and g2 == RATIONAL.platform_mirror()
    assert isinstance(r1, DegenerateGeometry)
    assert isinstance(r2, Analysis) and _table(r2) == _table(analyze(g2, workers=1))
    assert all(n % 2 == 0 for n in _table(r2)[1])
    with pytest.raises(DegenerateGeometry):
        analyze_both(RATIONAL)
    with pytest.raises(DegenerateGeometry):
        analyze_both(RATIONAL.platform_mirror())


def test_single_orientation_is_analyze():
    g = RATIONAL.platform_mirror()
    ((h, a),) = analyze_orientations(RATIONAL, (-1,))
    assert h == g and _table(a) == _table(analyze(g, workers=1))


def test_a_failed_shared_dv_call_is_yielded_for_each_orientation(monkeypatch):
    def timeout(*args, **kwargs):
        raise MsolveTimeout("msolve exceeded its timeout of 1 s")
    monkeypatch.setattr(msolve, "real_solutions", timeout)
    out = list(analyze_orientations(DESIGNS[1]))
    assert [h.sigma for h, _ in out] == [1, -1]
    assert all(isinstance(r, MsolveTimeout) for _, r in out)


def test_precision_is_decided_per_orientation(monkeypatch):
    """If only sigma = -1 needed 512 bits, only it re-solves at 512 (one call) and sigma = +1
    keeps its 128-bit points.  The need is simulated by merging sigma = -1's 128-bit groups."""
    g = DESIGNS[1]
    plus_alone = dv_solutions(g)
    real = discriminant._groups

    def groups(h, boxes, precision):
        out, origin = real(h, boxes, precision)
        if h.sigma == -1 and precision == 128:
            return [[out[0][0], out[-1][1], [b for *_, m in out for b in m]]], origin
        return out, origin
    monkeypatch.setattr(discriminant, "_groups", groups)
    calls = _dv_calls(monkeypatch, g)
    shared = SharedDV(g)
    plus, minus = shared.solutions(1), shared.solutions(-1)
    assert calls["dv"] == [128, 512]
    assert plus == plus_alone
    assert minus.points == dv_solutions(replace(g, sigma=-1)).points   # 512-bit groups, unmerged
    assert all(p.solutions == 1 for p in minus.points)


def test_bad_sigmas_are_refused():
    for bad in [(), (1, 1), (2,), (True,)]:
        with pytest.raises(ValueError, match="sigmas"):
            analyze_orientations(PAPER_ROBOT, bad)
