"""The ``climb`` search strategy (explore.search.climb): the pure step and its structure guard,
the sampler's state in the storage (the gradient table computed once per parent, the fraction
recomputed from the stored trials), the fallback to ``local``, and ``explore search`` with
strategy = "climb" end to end.

Expected values are computed here by hand from the gradient tables (the relative gap
1 - v_small / v_large of a pair of DV points, its gradient, linear predictions), never copied
from the code's output."""
import functools
from fractions import Fraction
from pathlib import Path

import optuna
import pytest

import explore
from cuspcore import Geometry, analyze
from explore.engine.evaluate import evaluate
from explore.search import climb, gradients
from explore.search.climb import ClimbSampler, climb_step, near_miss_pair
from explore.search.objective import near_miss
from explore.search.run import default_storage, run_search
from explore.search.space import SearchSpace
from explore.search.strategies import make_sampler
from explore.search.spec import load_search

FIELDS = ("A2x", "A3x", "A3y", "d1", "d2", "d3")
TWELVE = {"A2x": "24.5", "A3x": "17.4", "A3y": "21.7", "d1": "10.4", "d2": "4", "d3": "8"}

# a 6-parameter range space of 2 decimals around the 12-cusp design (docs/design.md section 8)
NEAR = """
name = "near"
decimals = 2
sigma = 1
timeout = 120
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
strategy = "climb"
startup = 0
budget = 3
seed = 1
{extra}
"""


def near_space(tmp_path, extra: str = "") -> tuple[Path, SearchSpace]:
    path = tmp_path / "near.toml"
    path.write_text(NEAR.format(extra=extra))
    return path, SearchSpace(explore.load_spec(path))


def seeded_study(space, sampler, storage=None):
    study = optuna.create_study(study_name="near", storage=storage, direction="maximize",
                                sampler=sampler, load_if_exists=True)
    study.enqueue_trial(space.params({k: Fraction(v) for k, v in TWELVE.items()}),
                        user_attrs={"seed": "inline"})
    return study


def rel_gap_gradient(v_small, g_small, v_large, g_large):
    """d/dp of 1 - v_small / v_large, by the quotient rule."""
    return {f: -(g_small[f] * v_large - v_small * g_large[f]) / v_large ** 2 for f in g_small}


@pytest.fixture
def counted(monkeypatch):
    """climb's calls of cuspcore.family.sensitivities, counted (the real function runs)."""
    calls = []
    real = gradients.sensitivities

    def counting(*args, **kw):
        calls.append(args[0])
        return real(*args, **kw)
    monkeypatch.setattr(gradients, "sensitivities", counting)
    return calls


# -- (1) the real 12-cusp design ---------------------------------------------------------------

def test_climb_closes_the_near_miss_of_the_12_cusp_design(tmp_path, counted):
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    _, space = near_space(tmp_path)
    storage = optuna.storages.InMemoryStorage()
    study = seeded_study(space, ClimbSampler(space, startup=0, seed=1), storage)
    seed = study.ask(space.distributions())
    study.tell(seed, 12.5)
    assert len(counted) == 1                   # the parent's table, computed when it was told
    stored = study.trials[0].system_attrs
    assert stored["climb:grad_of"] == 0 and stored["climb:grad"]["sigma"] == 1
    points = stored["climb:grad"]["points"]

    # the table is the design's ladder: an independent analysis gives the same DV points and
    # counts, and the same near miss as the search objective's
    a = analyze(Geometry(*(TWELVE[f] for f in FIELDS), sigma=1), workers=1)
    assert [p[0] for p in points] == [b.value for b in a.dv_points]
    assert [p[1] for p in points] == [a.intervals[i + 1].cusps - a.intervals[i].cusps
                                      for i in range(len(a.dv_points))]
    ivs = [{"lo": iv.lo_float, "hi": iv.hi_float, "cusps": iv.cusps} for iv in a.intervals]
    v = [b.value for b in a.dv_points]
    lo = v.index(min(x for x in v if x > 31.09))       # the 12-interval ]31.0905, 31.1192[
    death = max(i for i in range(lo) if points[i][1] < 0)
    assert abs(v[death] - 28.5208) < 1e-4
    assert (v[lo] - v[death]) / v[lo] == pytest.approx(near_miss(ivs), rel=1e-12)

    child = study.ask(space.distributions())
    attrs = study.trials[1].system_attrs
    assert "climb:fallback" not in attrs, attrs.get("climb:fallback")
    assert attrs["climb:parent"] == 0 and attrs["climb:fraction"] == 0.5
    step = {f: (child.params[f] - seed.params[f]) / space.scale for f in FIELDS}
    assert any(step.values())
    grad = rel_gap_gradient(v[death], points[death][2], v[lo], points[lo][2])
    change = sum(grad[f] * step[f] for f in FIELDS)
    gap = (v[lo] - v[death]) / v[lo]
    assert change < 0                                    # the predicted gap decreases
    assert attrs["climb:predicted"] == pytest.approx(gap + change, rel=1e-9)

    def moved(i):                                        # linear prediction of a DV point
        return v[i] + sum(points[i][2][f] * step[f] for f in FIELDS)
    assert moved(lo + 1) - moved(lo) > 0                 # the 12-interval keeps a width

    study.tell(child, 10.0)                              # a failure: the fraction halves
    # another process (a new sampler on the same storage) continues from the stored state
    again = optuna.load_study(study_name="near", storage=storage,
                              sampler=ClimbSampler(space, startup=0, seed=2))
    third = again.ask(space.distributions())
    attrs = again.trials[2].system_attrs
    assert attrs["climb:parent"] == 0 and attrs["climb:fraction"] == 0.25
    assert third.params != child.params
    again.tell(third, 10.0)
    assert len(counted) == 1                             # never recomputed for this parent


# -- (2) the structure guard, on synthetic tables ------------------------------------------------

def ladder(grads):
    """Counts 0 2 0 2 4 2: the max-count interval ]15, 16[; the near miss is the death at 12
    (gap (15 - 12) / 15 = 0.2), which must cross the birth at 14 on its way."""
    rho = [10.0, 12.0, 14.0, 15.0, 16.0]
    steps = [2, -2, 2, 2, -2]
    return [[r, s, g] for r, s, g in zip(rho, steps, grads)]


def test_near_miss_pair_agrees_with_the_objective():
    points = ladder([None] * 5)
    ivs = [{"lo": 0.0, "hi": 10.0, "cusps": 0}, {"lo": 10.0, "hi": 12.0, "cusps": 2},
           {"lo": 12.0, "hi": 14.0, "cusps": 0}, {"lo": 14.0, "hi": 15.0, "cusps": 2},
           {"lo": 15.0, "hi": 16.0, "cusps": 4}, {"lo": 16.0, "hi": None, "cusps": 2}]
    moving, end, other, gap = near_miss_pair(points)
    assert (moving, end, other) == (1, 3, 4)
    assert gap == pytest.approx(near_miss(ivs)) == pytest.approx(0.2)


def test_a_step_that_would_swap_another_pair_is_shortened():
    # one parameter x: the death moves with dv1/dx = 1, the birth at 14 with dv2/dx = 2
    zero = {"x": 0.0}
    points = ladder([zero, {"x": 1.0}, {"x": 2.0}, zero, zero])
    # by hand: gap r = 1 - v1/v3, dr/dx = -1/15; the full step aims at the middle of ]15, 16[:
    # r + (16 - 15) / (2 * 15) = 0.2 + 1/30, i.e. dx = 3.5, which moves v2 to 21 > v3 = 15
    assert 14 + 2 * 3.5 > 15
    s = climb_step(points, ["x"], 1.0)
    dx = s.delta["x"]
    # the pair (14, 15) may shrink by half of its relative size 1/15: v2 + 2 dx = 14.5
    rel = lambda a, b: 1 - a / b                       # noqa: E731
    assert rel(14 + 2 * dx, 15) == pytest.approx(0.5 * rel(14, 15))
    assert dx == pytest.approx(0.25) and 14 + 2 * dx < 15
    assert s.closure == pytest.approx(dx / 15)         # -dr/dx * dx
    assert s.shortened == pytest.approx(0.25 / 3.5)
    # every other guarded pair keeps its order: v0 = 10 < v2' and v1' = 12.25 > v0
    assert 12 + dx > 10 and 14 + 2 * dx > 10
    half = climb_step(points, ["x"], 0.5)
    assert half.delta["x"] == pytest.approx(dx / 2)    # the fraction scales the guarded step


def test_a_pair_that_would_swap_is_held_when_another_parameter_can_compensate():
    zero = {"x": 0.0, "y": 0.0}
    points = ladder([zero, {"x": 1.0, "y": 0.0}, {"x": 2.0, "y": 1.0}, zero, zero])
    s = climb_step(points, ["x", "y"], 0.5)
    dx, dy = s.delta["x"], s.delta["y"]
    # held: v2 does not move (2 dx + dy = 0); the gap closes by the fraction of the full aim,
    # 0.5 * (0.2 + 1/30) = dx / 15
    assert 2 * dx + dy == pytest.approx(0, abs=1e-12)
    assert dx / 15 == pytest.approx(0.5 * (0.2 + 1 / 30))
    assert (dx, dy) == (pytest.approx(1.75), pytest.approx(-3.5))
    assert s.held == ((2, 3),) and s.shortened == 1.0
    assert 12 + dx < 14 + 2 * dx + dy < 15               # predicted order of the others kept


def test_no_near_miss_and_unknown_gradients_give_no_step():
    g = {"x": 1.0}
    rising = [[10.0, 2, g], [12.0, 2, g], [14.0, -2, g], [16.0, -2, g]]     # 0 2 4 2 0
    assert near_miss_pair(rising) is None and climb_step(rising, ["x"], 0.5) is None
    assert climb_step(ladder([g, g, None, g, g]), ["x"], 0.5) is None
    flat = {"x": 0.0}
    assert climb_step(ladder([flat] * 5), ["x"], 0.5) is None   # the gap does not depend on x


# -- (3) fallback to local --------------------------------------------------------------------

@pytest.mark.parametrize("table,why", [
    ({"sigma": 1, "points": [[10.0, 2, {f: 1.0 for f in FIELDS}],
                             [20.0, -2, {f: 0.5 for f in FIELDS}]]}, "no near miss"),
    ({"error": "MsolveError: stand-in"}, "no gradient table: MsolveError: stand-in"),
])
def test_climb_falls_back_to_local(tmp_path, monkeypatch, table, why):
    monkeypatch.setattr(gradients, "gradient_table", lambda *a, **kw: table)
    _, space = near_space(tmp_path)
    study = seeded_study(space, ClimbSampler(space, startup=0, seed=1))
    study.tell(study.ask(space.distributions()), 12.5)
    assert study.trials[0].system_attrs["climb:grad"] == table
    t = study.ask(space.distributions())
    attrs = study.trials[1].system_attrs
    assert attrs["climb:fallback"] == why and attrs["climb:parent"] == 0
    assert attrs["local:parent"] == 0 and "climb:fraction" not in attrs
    assert t.params != study.trials[0].params


def tiny_gap_table(dv0_dA2x: float) -> dict:
    """Counts 0 2 0 2: a birth at 20.001 just above the max-count interval ]10, 20[ (relative
    gap 0.001 / 20.001); it moves left as A2x grows; the DV point at 10 moves with dv0_dA2x."""
    def grad(a2x):
        return {f: (a2x if f == "A2x" else 0.0) for f in FIELDS}
    return {"sigma": 1, "points": [[10.0, 2, grad(dv0_dA2x)], [20.0, -2, grad(0.0)],
                                   [20.001, 2, grad(-1.0)]]}


def test_a_step_below_one_grid_unit_is_stretched_when_the_guard_allows(tmp_path, monkeypatch):
    monkeypatch.setattr(gradients, "gradient_table", lambda *a, **kw: tiny_gap_table(0.0))
    _, space = near_space(tmp_path)
    study = seeded_study(space, ClimbSampler(space, startup=0, seed=1))
    seed = study.ask(space.distributions())
    study.tell(seed, 2.5)
    child = study.ask(space.distributions())
    attrs = study.trials[1].system_attrs
    assert "climb:fallback" not in attrs
    # by hand: gap g = 0.001 / 20.001, aim 2 g (half the interval is wider than g), the gap's
    # gradient 20 / 20.001^2 per unit of A2x: dA2x = 0.5 * 2 g * 20.001^2 / 20, a tenth of a
    # grid unit (0.01), stretched to one unit
    d = 0.5 * 2 * (0.001 / 20.001) * 20.001 ** 2 / 20
    assert attrs["climb:stretched"] == pytest.approx(0.01 / d)
    assert child.params["A2x"] == seed.params["A2x"] + 1
    assert all(child.params[f] == seed.params[f] for f in FIELDS if f != "A2x")


def test_a_stretched_step_that_would_swap_a_guarded_pair_falls_back(tmp_path, monkeypatch):
    # one unit (0.01) of A2x moves the DV point at 10 by 1000 * 0.01 = 10: onto the one at 20
    monkeypatch.setattr(gradients, "gradient_table", lambda *a, **kw: tiny_gap_table(1000.0))
    assert climb.predicted_swaps(tiny_gap_table(1000.0)["points"], {"A2x": 0.01}, 2, 1) \
        == [(0, 1)]
    assert climb.predicted_swaps(tiny_gap_table(1000.0)["points"], {"A2x": 0.0099}, 2, 1) == []
    _, space = near_space(tmp_path)
    study = seeded_study(space, ClimbSampler(space, startup=0, seed=1))
    study.tell(study.ask(space.distributions()), 2.5)
    study.ask(space.distributions())
    attrs = study.trials[1].system_attrs
    assert attrs["climb:fallback"].startswith("the step rounds to zero grid units, and one unit "
                                              "would swap the DV points 0 and 1")
    assert attrs["local:parent"] == 0


# -- (4) explore search, end to end -------------------------------------------------------------

def fake_work(values, sigmas, timeout):
    """A made-up ok row per orientation (a ladder whose max depends on d1), fast."""
    for _ in sigmas:
        m = 10 + 2 * (int(Fraction(values["d1"]) * 100) % 3)
        yield {"status": "ok", "error": None, "max_cusps": m, "n_boundaries": 2,
               "boundaries": [1.0, 2.0], "boundaries_exact": [{"lo": "1", "hi": "1"},
                                                              {"lo": "2", "hi": "2"}],
               "intervals": [{"lo": 0.0, "hi": 1.0, "cusps": 0},
                             {"lo": 1.0, "hi": 2.0, "cusps": m},
                             {"lo": 2.0, "hi": None, "cusps": 0}]}


def test_explore_search_with_climb_runs_and_resumes(tmp_path, counted):
    spec, space = near_space(tmp_path, extra='seed_from = [{ A2x = "24.5", A3x = "17.4", '
                                             'A3y = "21.7", d1 = "10.4", d2 = "4", d3 = "8" }]')
    assert type(make_sampler(load_search(spec), space, 1)) is ClimbSampler
    work = functools.partial(evaluate, work=fake_work)
    results = tmp_path / "results"
    report = run_search(spec, results=results, progress=False, _evaluate=work,
                        echo=lambda line: None)
    assert report.evaluations == 3 and report.strategy == "climb"
    df = explore.load(results / "near")
    assert len(df) == 3 and set(df["strategy"]) == {"climb"} and set(df["status"]) == {"ok"}
    study = optuna.load_study(study_name="near", storage=default_storage(results / "near"))
    ts = study.get_trials()
    assert ts[0].user_attrs["seed"] == "inline" and ts[0].system_attrs["climb:grad_of"] == 0
    climbed = [t for t in ts if "climb:fraction" in t.system_attrs]
    assert climbed and all(ts[t.system_attrs["climb:parent"]].value is not None for t in climbed)
    tables = [t.system_attrs["climb:grad_of"] for t in ts if "climb:grad" in t.system_attrs]
    assert len(tables) == len(set(tables)) == len(counted)     # one table per parent
    before = len(counted)
    report = run_search(spec, results=results, progress=False, _evaluate=work,
                        echo=lambda line: None, budget=2)
    assert report.evaluations == 2 and len(explore.load(results / "near")) == 5
    ts = optuna.load_study(study_name="near", storage=default_storage(results / "near")
                           ).get_trials()
    tables = [t.system_attrs["climb:grad_of"] for t in ts if "climb:grad" in t.system_attrs]
    assert len(tables) == len(set(tables)) == len(counted) >= before
