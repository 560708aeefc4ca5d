"""Benchmark of the `ladder` strategy against `climb` and `local`, from the same 12-cusp seed.

    python bench/bench_ladder.py                         # 200 evaluations per arm, seeds 1-2
    python bench/bench_ladder.py --budget 50 --seeds 1   # a quick look

Both arms search the space of studies/search_many_cusps.toml (the many_cusps box on a 2-decimal
grid, both orientations, step 0.002, startup 0) seeded with the one design A2x=24.5, A3=(17.4,
21.7), d=(10.4, 4, 8) (12 cusps; docs/design.md section 8), with the same budget and the same
optuna seeds.  Per arm and seed: the best certified max_cusps, the evaluation at which 14 was
first certified (if it was), the smallest near miss (explore.search.objective.near_miss) among
the rows at that best count, the number of gradient steps (a ladder or climb proposal) and of
local fallbacks, the Farkas obstructions met (ladder), the wall time; then the ratios ladder /
local and ladder / climb.  The load average is printed at the start and the end (the
machine is shared).  Datasets are kept under --keep DIR (default: a temporary directory), so
`explore records DIR/*` can re-prove what was found.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
from dataclasses import replace
from fractions import Fraction
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

import optuna  # noqa: E402

import explore  # noqa: E402
from bench_search import arm  # noqa: E402  (the strategies benchmark's helpers)
from explore.search.objective import near_miss  # noqa: E402
from explore.search.run import default_storage  # noqa: E402
from explore.search.spec import load_search  # noqa: E402

TWELVE = {"A2x": "24.5", "A3x": "17.4", "A3y": "21.7", "d1": "10.4", "d2": "4", "d3": "8"}
SEARCH = load_search(ROOT / "studies" / "search_many_cusps.toml")


def run_arm(strategy: str, seed: int, budget: int, keep: Path, workers: int) -> dict:
    name = f"{strategy}-s{seed}"
    search = replace(SEARCH, strategy=strategy, seed=seed, budget=budget, seed_paths=(),
                     seeds=({k: Fraction(v) for k, v in TWELVE.items()},))
    # bench_search.arm runs the search over the many_cusps box at 2 decimals: the space of
    # search_many_cusps.toml; it reports best, wall time, load and machinery overhead
    r = arm(name, search, budget, keep, workers)
    df = explore.load(keep / name).sort_values("sample_index")
    per = df.groupby("trial", sort=False).agg(m=("max_cusps", "max"),
                                              i=("sample_index", "min")).sort_values("i")
    r["first14"] = next((k + 1 for k, m in enumerate(per["m"]) if m >= 14), None)
    ok = df[(df["status"] == "ok") & (df["max_cusps"] == r["best"])]
    misses = [near_miss(list(ivs)) for ivs in ok["intervals"]]
    misses = [m for m in misses if m is not None]
    r["miss"] = min(misses) if misses else None
    trials = optuna.load_study(study_name=name, storage=default_storage(keep / name)).get_trials()
    r["steps"] = sum("climb:fraction" in t.system_attrs or "ladder:radius" in t.system_attrs
                     for t in trials)
    r["fallbacks"] = sum("climb:fallback" in t.system_attrs or "ladder:fallback" in
                         t.system_attrs for t in trials)
    r["obstructions"] = sum(len(t.system_attrs.get("ladder:obstructions") or [])
                            for t in trials)
    return r

ARMS = ("local", "climb", "ladder")


def fmt(x, spec: str) -> str:
    return "-" if x is None else format(x, spec)


def ratio(a, b) -> str:
    if a is None or b is None or b == 0:
        return "-"
    return f"{a / b:.3g}"


def main(argv=None):
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--budget", type=int, default=200)
    p.add_argument("--seeds", type=int, default=2)
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--keep", type=Path, help="keep the datasets here")
    a = p.parse_args(argv)
    keep = a.keep or Path(tempfile.mkdtemp(prefix="bench-ladder-"))
    keep.mkdir(parents=True, exist_ok=True)
    start = os.getloadavg()
    print(f"== ladder vs climb vs local from the 12-cusp design, search_many_cusps space, "
          f"{a.budget} evaluations per arm, {a.workers} worker(s), seeds 1-{a.seeds}; datasets "
          f"in {keep}; os.getloadavg() at start {tuple(round(x, 2) for x in start)}")
    print(f"{'arm':<11} {'evals':>5} {'best':>4} {'first 14':>8} {'near miss at best':>17} "
          f"{'steps':>5} {'fallbacks':>9} {'obstr.':>6} {'wall':>8}   machine")
    rows = {}
    for seed in range(1, a.seeds + 1):
        for strategy in ARMS:
            r = run_arm(strategy, seed, a.budget, keep, a.workers)
            rows[strategy, seed] = r
            print(f"{r['arm']:<11} {r['evaluations']:>5} {r['best']:>4} "
                  f"{fmt(r['first14'], 'd'):>8} {fmt(r['miss'], '.3g'):>17} {r['steps']:>5} "
                  f"{r['fallbacks']:>9} {r['obstructions']:>6} {r['wall']:>6.0f} s   "
                  f"{r['load']}", flush=True)
    print("\nladder / other, per seed (best max_cusps; evaluations to 14; near miss at the "
          "best count, when both reached the same; wall time):")
    for seed in range(1, a.seeds + 1):
        lad = rows["ladder", seed]
        for other in ("local", "climb"):
            o = rows[other, seed]
            same = lad["best"] == o["best"]
            print(f"  seed {seed}, / {other}: best {lad['best']} / {o['best']}; to 14 "
                  f"{fmt(lad['first14'], 'd')} / {fmt(o['first14'], 'd')} = "
                  f"{ratio(lad['first14'], o['first14'])}; near miss "
                  f"{ratio(lad['miss'], o['miss']) if same else '- (different best counts)'}; "
                  f"wall {ratio(lad['wall'], o['wall'])}")
    end = os.getloadavg()
    print(f"== done; os.getloadavg() at end {tuple(round(x, 2) for x in end)}; re-prove with: "
          f"explore records {keep}/*")
    return 0


if __name__ == "__main__":
    sys.exit(main())
