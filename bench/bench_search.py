"""Benchmark of the search strategies (explore search), side by side in one run.

    python bench/bench_search.py                       # every arm, 3 seeds, 300 evaluations
    python bench/bench_search.py --arms random,local --seeds 1 --budget 100
    python bench/bench_search.py --refine              # local from the two 12-cusp designs
    python bench/bench_search.py --refine-only --budget 300

Arms search the box of studies/many_cusps.toml (same ranges, constraints and both platform
orientations) on a 2-decimal grid; `random` is optuna's RandomSampler on that grid, the
baseline.  Per arm and seed: the best certified count, the evaluation at which >= 12 was first
reached, the fraction of evaluations with >= 12, the wall time, and the search machinery's
own time (ask, candidate, claim, tell) against the analyses' time.  `--refine` runs the search
of studies/search_many_cusps.toml (`local` from the two 12-cusp designs of docs/design.md section 8)
and reports when it first certifies 14.
Each arm's dataset is kept under --keep DIR (default: a temporary directory) so that
`explore records DIR/*` can re-verify what was found.  The load average is printed at the
start and the end of every arm: the machine is shared.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import explore  # noqa: E402
from explore.search.run import run_search  # noqa: E402
from explore.search.spec import SearchSpec, load_search  # noqa: E402

BOX = explore.load_spec(ROOT / "studies" / "many_cusps.toml")


def box_spec(name: str, search: SearchSpec, decimals: int = 2) -> SearchSpec:
    """``search`` over the many_cusps box on a finer grid."""
    return replace(search, study=replace(BOX, name=name, decimals=decimals, batch_size=8))


def load() -> str:
    return f"load {os.getloadavg()[0]:.2f}"


def arm(name: str, search: SearchSpec, budget: int, keep: Path, workers: int) -> dict:
    spec = box_spec(name, search)
    start_load = load()
    t0 = time.perf_counter()
    report = run_search(spec, results=keep, budget=budget, workers=workers, progress=False,
                        echo=lambda line: None)
    wall = time.perf_counter() - t0
    df = explore.load(keep / name).sort_values("sample_index")
    ok = df[df["status"] == "ok"]
    # one evaluation is one design (both orientations): its count is the better one
    per_design = df.groupby("trial", sort=False)["max_cusps"].max()
    order = df.groupby("trial", sort=False)["sample_index"].min().sort_values().index
    counts = per_design.reindex(order).fillna(-1).astype(int).tolist()
    first12 = next((i + 1 for i, c in enumerate(counts) if c >= 12), None)
    analysis = df["elapsed_s"].sum()
    return {"arm": name, "evaluations": len(counts), "best": int(ok["max_cusps"].max()),
            "first12": first12, "frac12": sum(c >= 12 for c in counts) / max(len(counts), 1),
            "n12": sum(c >= 12 for c in counts), "n14": sum(c >= 14 for c in counts),
            "wall": wall, "analysis": analysis, "machinery": report.machinery_s,
            "load": f"{start_load} -> {load()}", "statuses": report.by_status}


def print_row(r: dict):
    first = "-" if r["first12"] is None else r["first12"]
    over = 100 * r["machinery"] / r["analysis"] if r["analysis"] else float("nan")
    print(f"{r['arm']:<24} {r['evaluations']:>5} {r['best']:>5} {first:>8} "
          f"{100 * r['frac12']:>8.2f}% {r['n14']:>4} {r['wall']:>8.0f} s {over:>7.2f}%   "
          f"{r['load']}", flush=True)


HEADER = (f"{'arm':<24} {'evals':>5} {'best':>5} {'first>=12':>8} {'>=12':>9} {'>=14':>4} "
          f"{'wall':>10} {'overhead':>8}   machine")


def main(argv=None):
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--arms", default="random,tpe,cmaes,local-width,local")
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--budget", type=int, default=300)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--refine", action="store_true", help="also: local from the 12-cusp seeds")
    p.add_argument("--refine-only", action="store_true")
    p.add_argument("--keep", type=Path, help="keep the datasets here")
    a = p.parse_args(argv)
    keep = a.keep or Path(tempfile.mkdtemp(prefix="bench-search-"))
    keep.mkdir(parents=True, exist_ok=True)
    print(f"== search strategies, many_cusps box, 2 decimals, both orientations, {a.budget} "
          f"evaluations per arm, {a.workers} workers; datasets in {keep}; {load()}")
    print(HEADER)
    rows = []
    if not a.refine_only:
        for seed in range(1, a.seeds + 1):
            for name in a.arms.split(","):
                strategy, _, tb = name.partition("-")
                search = SearchSpec(BOX, strategy=strategy, budget=a.budget, seed=seed,
                                    tiebreak=tb or SearchSpec.tiebreak)
                r = arm(f"{name}-s{seed}", search, a.budget, keep, a.workers)
                rows.append(r)
                print_row(r)
        print("\nper arm over the seeds:")
        for name in a.arms.split(","):
            mine = [r for r in rows if r["arm"].rsplit("-s", 1)[0] == name]
            reached = sum(r["best"] >= 12 for r in mine)
            frac = sum(r["n12"] for r in mine) / max(sum(r["evaluations"] for r in mine), 1)
            base = [r for r in rows if r["arm"].startswith("random-")]
            base_frac = sum(r["n12"] for r in base) / max(sum(r["evaluations"] for r in base), 1)
            ratio = frac / base_frac if base_frac else float("inf")
            print(f"  {name:<12} reached >= 12 in {reached}/{len(mine)} seeds; fraction of "
                  f">= 12: {100 * frac:.2f}% ({ratio:.1f}x random's {100 * base_frac:.2f}%; "
                  f"uniform sampling of the box gave 0.2% in the 1000-design many_cusps study)")
    if a.refine or a.refine_only:
        search = replace(load_search(ROOT / "studies" / "search_many_cusps.toml"),
                         budget=a.budget, seed=1)
        r = arm("refine-from-12", search, a.budget, keep, a.workers)
        print_row(r)
        df = explore.load(keep / "refine-from-12").sort_values("sample_index")
        per = df.groupby("trial", sort=False).agg(m=("max_cusps", "max"),
                                                  i=("sample_index", "min")).sort_values("i")
        first14 = next((k + 1 for k, m in enumerate(per["m"]) if m >= 14), None)
        print(f"  local from the two 12-cusp designs: first certified >= 14 at evaluation "
              f"{first14} of {len(per)} (target: within 300); best {int(per['m'].max())}")
    print(f"== done; {load()}; re-verify with: explore records {keep}/*")


if __name__ == "__main__":
    main()
