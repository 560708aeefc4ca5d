"""The ``ladder`` search strategy (explore.search.ladder): the targets of a ladder, the linear
program's step and its Farkas certificate on synthetic ladders whose answers are computed here
by hand, and the sampler's state in the storage (lineages, trust region, read back by a new
process).  Gradients are given by hand: no analysis runs here."""
import functools
from fractions import Fraction

import optuna
import pytest

import explore
from explore.engine.evaluate import evaluate
from explore.search import gradients
from explore.search.ladder import (LadderSampler, Relation, ladder_step, obstruction,
                                   targets)
from explore.search.run import default_storage, run_search
from explore.search.space import SearchSpace
from explore.search.spec import load_search
from explore.search.strategies import make_sampler

pytest.importorskip("scipy")
FIELDS = ("A2x", "A3x", "A3y", "d1", "d2", "d3")


def dip(g0, g1, g2, g3):
    """Counts 0 2 0 2 0 (a dip between two max intervals ]10, 20[ and ]22, 30[), one parameter
    ``x`` whose derivatives of the four DV points are given."""
    return [[10.0, 2, {"x": g0}], [20.0, -2, {"x": g1}], [22.0, 2, {"x": g2}],
            [30.0, -2, {"x": g3}]]


def test_the_targets_of_a_dip_are_its_swap_seen_from_both_sides():
    found = targets(dip(0, 1, -1, 0))
    assert [(t.kind, t.moving, t.end) for t in found] == [("birth above", 2, 1),
                                                          ("death below", 1, 2)]
    # the birth at 22 below 20, above 10, and 20 below 30: nothing else matters
    assert found[0].relations == (Relation(0, 2), Relation(2, 1), Relation(1, 3))
    assert found[0].crossing == Relation(2, 1) and found[0].gap == pytest.approx(2 / 22)
    assert found[1].relations == (Relation(0, 2), Relation(2, 1), Relation(1, 3))
    assert found[1].gap == pytest.approx(2 / 22)


def test_the_reaching_step_equals_the_hand_computed_one():
    """Margins relative to v_ref = 20: 0.6 - 0.05 x (22 above 10), -0.1 + 0.1 x (the crossing),
    0.5 - 0.05 x (20 below 30).  The smallest is largest where the last two meet:
    0.15 x = 0.6, x = 4, margin 0.3; with |x| <= 2, x = 2 and margin 0.1."""
    points = dip(0.0, 1.0, -1.0, 0.0)
    t = targets(points)[0]
    step = ladder_step(points, t, ["x"], {"x": 10.0})
    assert step.mode == "reach"
    assert step.delta["x"] == pytest.approx(4.0) and step.margin == pytest.approx(0.3)
    assert step.before == pytest.approx(-0.1) and step.after == pytest.approx(0.3)
    assert set(step.binding) == {Relation(2, 1), Relation(1, 3)}
    step = ladder_step(points, t, ["x"], {"x": 2.0})
    assert step.delta["x"] == pytest.approx(2.0) and step.margin == pytest.approx(0.1)
    assert step.binding == (Relation(2, 1),)
    assert obstruction(points, t, ["x"]) is None           # a step exists: no certificate


def test_a_closing_step_when_the_trust_region_is_too_small():
    """|x| <= 0.5: the crossing can only rise to -0.1 + 0.05 = -0.05, so no margin is positive:
    the step closes (x = 0.5, the others keep more than half of theirs)."""
    points = dip(0.0, 1.0, -1.0, 0.0)
    step = ladder_step(points, targets(points)[0], ["x"], {"x": 0.5})
    assert step.mode == "close" and step.delta["x"] == pytest.approx(0.5)
    assert step.before == pytest.approx(-0.1) and step.after == pytest.approx(-0.05)


def test_an_impossible_set_of_relations_gives_the_hand_computed_certificate():
    """v1 = 20 rises with x and v3 = 23 falls as fast: the crossing -0.1 + 0.1 x > 0 needs
    x > 1, the relation 20 < 23, (3 - 2 x) / 20 > 0, needs x < 1.5 ... with v3 = 23 these are
    compatible; with the crossing at gradient 1/20 and v3 - v1 at -2/20 they are not: weights
    2/3 and 1/3 cancel the gradients, and 2/3 (-2/20) + 1/3 (3/20) = -1/60 <= 0."""
    points = [[10.0, 2, {"x": 0.0}], [20.0, -2, {"x": 1.0}], [22.0, 2, {"x": 0.0}],
              [23.0, -2, {"x": -1.0}]]
    t = targets(points)[0]
    assert t.relations == (Relation(0, 2), Relation(2, 1), Relation(1, 3))
    cert = obstruction(points, t, ["x"])
    assert cert is not None and cert.value == pytest.approx(-1 / 60)
    assert [(r, round(w, 9)) for r, w in cert.weights] == [(Relation(2, 1), round(2 / 3, 9)),
                                                           (Relation(1, 3), round(1 / 3, 9))]
    d = cert.to_dict(points)
    assert d["relations"][0]["what"] == "v2 < v1 (22 < 20)"
    # and the step LP agrees: no positive smallest margin anywhere, only a closing step
    step = ladder_step(points, t, ["x"], {"x": 100.0})
    assert step.mode == "close"


def test_unknown_gradients_give_nothing():
    points = dip(0.0, 1.0, -1.0, 0.0)
    points[2][2] = None
    t = targets(points)[0]
    assert ladder_step(points, t, ["x"], {"x": 1.0}) is None and obstruction(points, t, ["x"]) \
        is None
    rising = [[10.0, 2, {"x": 1.0}], [12.0, 2, {"x": 1.0}]]      # 0 2 4: no way up
    assert targets(rising) == []


# -- the sampler ------------------------------------------------------------------------------

SPACE = """
name = "lad"
decimals = 3
sigma = 1
timeout = 60
workers = 1
batch_size = 1
[params]
A2x = {{ range = [23, 26] }}
A3x = {{ range = [16, 19] }}
A3y = {{ range = [20, 23] }}
d1 = {{ range = [9, 12] }}
d2 = {{ range = [3, 5] }}
d3 = {{ range = [7, 9] }}
[search]
strategy = "ladder"
startup = 0
budget = {budget}
seed = 1
seed_from = [{{ A2x = "24.5", A3x = "17.4", A3y = "21.7", d1 = "10.4", d2 = "4", d3 = "8" }},
             {{ A2x = "24.4", A3x = "17.4", A3y = "21.7", d1 = "10.4", d2 = "4", d3 = "8" }}]
"""


D1 = Fraction("10.4")      # the seeds' d1


def dv_points(values):
    """The stand-in's ladder: a dip whose death v1 = 20 + 5 u rises and birth v2 = 22 - 5 u
    falls as d1 = 10.4 + u grows: they cross at u = 0.2, where max + 2 appears."""
    u = float(Fraction(values["d1"]) - D1)
    return [(10.0, 2), (20.0 + 5 * u, -2), (22.0 - 5 * u, 2), (30.0, -2)]


def table_of(values) -> dict:
    points = []
    for i, (v, s) in enumerate(dv_points(values)):
        g = 5.0 if i == 1 else -5.0 if i == 2 else 0.0
        points.append([v, s, {f: (g if f == "d1" else 0.0) for f in FIELDS}])
    points.sort(key=lambda p: p[0])
    return {"sigma": 1, "points": points}


def fake_work(values, sigmas, timeout):
    """Rows with the stand-in's ladder (counts from the sorted DV points)."""
    pts = sorted(dv_points(values))
    for _ in sigmas:
        ivs, c, lo = [], 0, 0.0
        for v, s in pts:
            ivs.append({"lo": lo, "hi": v, "cusps": c})
            c, lo = c + s, v
        ivs.append({"lo": lo, "hi": None, "cusps": c})
        yield {"status": "ok", "error": None, "max_cusps": max(i["cusps"] for i in ivs),
               "n_boundaries": len(pts), "boundaries": [v for v, _ in pts],
               "boundaries_exact": [{"lo": str(v), "hi": str(v)} for v, _ in pts],
               "intervals": ivs}


@pytest.fixture
def tables(monkeypatch):
    calls = []

    def fake(values, sigmas, **kw):
        calls.append(dict(values))
        return table_of(values)
    monkeypatch.setattr(gradients, "gradient_table", fake)
    return calls


def test_a_ladder_search_keeps_lineages_and_resumes_from_its_storage(tmp_path, tables):
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    spec = tmp_path / "lad.toml"
    spec.write_text(SPACE.format(budget=6))
    space = SearchSpace(explore.load_spec(spec))
    assert type(make_sampler(load_search(spec), space, 1)) is LadderSampler
    assert load_search(spec).tiebreak == "gap"
    work = functools.partial(evaluate, work=fake_work)
    results = tmp_path / "results"
    run_search(spec, results=results, progress=False, _evaluate=work, echo=lambda line: None)
    study = optuna.load_study(study_name="lad", storage=default_storage(results / "lad"))
    ts = study.get_trials()
    stepped = [t for t in ts if "ladder:radius" in t.system_attrs]
    assert stepped, [t.system_attrs.get("ladder:fallback") for t in ts]
    # the two seeds are two lineages, each a parent in turn
    assert {t.system_attrs["ladder:lineage"] for t in stepped} == {0, 1}
    first = stepped[0].system_attrs
    # by hand: the trust region is 0.002 x the design's size (24.5) = 0.049 in d1; at most
    # -2 + 10 x 0.049 < 0 for the crossing: a closing step, the whole 0.049, predicted margin
    # (-2 + 0.49) / v_ref, v_ref the end the moving point passes (20 for the birth at 22
    # moving down, 22 for the death at 20 moving up: the same swap seen from either side)
    target = first["ladder:target"]
    assert first["ladder:mode"] == "close" and {target["moving"], target["end"]} == {1, 2}
    assert first["ladder:predicted"] == pytest.approx((-2 + 10 * 0.049) / target["rho1"][1])
    assert first["ladder:radius"] == 0.002
    # the trust region doubled along a lineage that keeps improving is read back ...
    tables_before = len(tables)
    again = run_search(spec, results=results, progress=False, _evaluate=work,
                       echo=lambda line: None, budget=4)
    assert again.evaluations == 4
    ts = optuna.load_study(study_name="lad", storage=default_storage(results / "lad")
                           ).get_trials()
    grads = [t.system_attrs["ladder:grad_of"] for t in ts if "ladder:grad" in t.system_attrs]
    assert len(grads) == len(set(grads)) == len(tables)        # one table per design, ever
    assert len(tables) >= tables_before
    radii = {t.number: t.system_attrs.get("ladder:radius") for t in ts}
    for t in ts:
        parent = t.system_attrs.get("ladder:parent")
        if "ladder:radius" in t.system_attrs and parent is not None and \
                "ladder:radius" in ts[parent].system_attrs:
            # the child's radius follows from its parent's, by the rule (x2 after a success,
            # halved per failed sibling before it): a power of 2 times the parent's
            ratio = t.system_attrs["ladder:radius"] / radii[parent]
            assert any(ratio == pytest.approx(2.0 ** k) for k in range(-8, 2))
    # successes double the trust region until a step reaches: max + 2 (4) found
    assert any(t.system_attrs.get("ladder:mode") == "reach" for t in ts)
    assert max(explore.load(results / "lad")["max_cusps"]) == 4
    # a fallback perturbs its lineage's parent, not the global best
    for t in ts:
        if "ladder:fallback" in t.system_attrs and "local:parent" in t.system_attrs:
            assert t.system_attrs["local:parent"] == t.system_attrs["ladder:parent"]


def test_a_sub_grid_step_is_stretched_along_its_direction(tmp_path):
    spec = tmp_path / "lad.toml"
    spec.write_text(SPACE.format(budget=6))
    space = SearchSpace(explore.load_spec(spec))
    sampler = LadderSampler(space)
    base = space.params({"A2x": Fraction("24.5"), "A3x": Fraction("17.4"),
                         "A3y": Fraction("21.7"), "d1": Fraction("10.4"), "d2": Fraction(4),
                         "d3": Fraction(8)})
    varying = list(base)
    # a step of 0.0001 in d1 and -0.00005 in d2 (grid unit 0.001): rounds to no move, so the
    # direction is stretched to 1 and 2 units in d1 (d2 follows at half: -0.5 rounds to even
    # 0, then -1), never beyond the trust region's 2.5 units
    delta = {n: 0.0 for n in varying} | {"d1": 1e-4, "d2": -5e-5}
    got = [{n: out[n] - base[n] for n in varying if out[n] != base[n]}
           for out in sampler._candidates(base, delta, varying, limit=2.5)]
    assert got == [{"d1": 1}, {"d1": 2, "d2": -1}]
    got = list(sampler._candidates(base, delta, varying, limit=0.5))   # at least one unit
    assert [{n: out[n] - base[n] for n in varying if out[n] != base[n]} for out in got] \
        == [{"d1": 1}]
