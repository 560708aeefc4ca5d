"""Kill loop: SIGKILL `explore search` at random moments, resume, and check that nothing was
lost, repeated or left behind.

    .venv/bin/python bench/kill_loop.py [--kills 30] [--seed 1] [--shared]

One search (tiny designs, both orientations, seeded with two inline designs) is started and
killed ``--kills`` times at a random moment (the first kills fall inside the creation of the
storage and the first asks), then run to the end of its budget.  With ``--shared`` a second
search on the same SQLite storage (its own results directory) runs meanwhile, never killed.
Checked at the end, and printed: duplicate rows (0), evaluated designs without rows or rows
without a trial (0), trials left RUNNING (0), seeds never evaluated (0), and trials whose value
differs from the objective of their rows (0).  Exit 1 if any check fails.
"""
from __future__ import annotations

import argparse
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import optuna  # noqa: E402

import explore  # noqa: E402
from explore.search.objective import objective  # noqa: E402
from explore.study.design import geometry_id  # noqa: E402

SPEC = """
name = "hunt"
decimals = 1
sigma = "both"
timeout = 60
batch_size = 2
workers = 1
[params]
A2x = { range = [5, 8] }
A3x = { values = [0, 1] }
A3y = { range = [4, 6] }
d1 = { range = [3, 4] }
d2 = { range = [3, 4] }
d3 = { range = [3, 4] }
[search]
strategy = "local"
budget = BUDGET
startup = 3
seed = 1
seed_from = [{ A2x = "6.1", A3x = "1", A3y = "4.8", d1 = "3.7", d2 = "3.3", d3 = "3.8" },
             { A2x = "7.2", A3x = "0", A3y = "5.5", d1 = "3.4", d2 = "3.9", d3 = "3.6" }]
"""
SEEDS = [{"A2x": "6.1", "A3x": "1", "A3y": "4.8", "d1": "3.7", "d2": "3.3", "d3": "3.8"},
         {"A2x": "7.2", "A3x": "0", "A3y": "5.5", "d1": "3.4", "d2": "3.9", "d3": "3.6"}]


def command(spec: Path, results: Path, storage: str, budget: int | None = None) -> list[str]:
    cmd = [sys.executable, "-m", "explore", "search", str(spec), "--results", str(results),
           "--storage", storage, "--no-progress", "--workers", "1", "--top", "0"]
    return cmd + (["--budget", str(budget)] if budget else [])


def check(results: Path, storage: str) -> list[str]:
    """The problems of one search's dataset and trials (empty: all checks pass)."""
    df = explore.load(results / "hunt")
    trials = optuna.load_study(study_name="hunt", storage=storage).get_trials()
    meta_owner = __import__("json").loads((results / "hunt" / "_study.json").read_text())[
        "search_owner"]
    mine = [t for t in trials if t.user_attrs.get("owner") == meta_owner]
    done = [t for t in mine if t.state == optuna.trial.TrialState.COMPLETE
            and "geometry_ids" in t.user_attrs and "duplicate_of" not in t.user_attrs
            and "rejected" not in t.user_attrs]
    by_id = {r["geometry_id"]: r for r in df.to_dict("records")}
    problems = []
    if not df["geometry_id"].is_unique:
        problems.append(f"{len(df) - df['geometry_id'].nunique()} duplicate rows")
    evaluated = {t.number for t in done if any(by_id.get(g, {}).get("trial") == t.number
                                               for g in t.user_attrs["geometry_ids"])}
    lost = [t.number for t in done if not all(g in by_id for g in t.user_attrs["geometry_ids"])]
    if lost:
        problems.append(f"trials whose rows are missing: {lost}")
    orphans = sorted(set(df["trial"].dropna().astype(int)) - {t.number for t in mine})
    if orphans:
        problems.append(f"rows of trials the storage does not hold: {orphans}")
    running = [t.number for t in trials if t.state == optuna.trial.TrialState.RUNNING]
    if running:
        problems.append(f"trials left RUNNING: {running}")
    wrong = [t.number for t in done if t.number in evaluated
             and abs(t.value - objective([by_id[g] for g in t.user_attrs["geometry_ids"]])) > 1e-12]
    if wrong:
        problems.append(f"trials whose value is not the objective of their rows: {wrong}")
    return problems


def seeds_missing(frames) -> list[str]:
    """The seed geometries that no dataset of the storage holds (with a second search, the
    seeds that one evaluated are told to the other, not evaluated twice)."""
    from fractions import Fraction
    want = {geometry_id({k: Fraction(v) for k, v in s.items()}, sigma)
            for s in SEEDS for sigma in (1, -1)}
    have = set().union(*(set(df["geometry_id"]) for df in frames))
    return sorted(want - have)


def main() -> int:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--kills", type=int, default=30)
    p.add_argument("--budget", type=int, default=40)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--shared", action="store_true", help="a second search on the same storage")
    a = p.parse_args()
    rng = random.Random(a.seed)
    load = os.getloadavg()[0]
    tmp = Path(tempfile.mkdtemp(prefix="explore-kill-loop-"))
    spec = tmp / "hunt.toml"
    spec.write_text(SPEC.replace("BUDGET", str(a.budget)))
    storage = f"sqlite:///{tmp / 'shared.db'}"
    other = None
    if a.shared:
        other = subprocess.Popen(command(spec, tmp / "b", storage, budget=a.budget), cwd=ROOT,
                                 stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    t0 = time.monotonic()
    for k in range(a.kills):
        # the first kills land inside the storage's creation and the first asks
        delay = rng.uniform(0.05, 0.6) if k < 5 else rng.uniform(0.3, 4.0)
        proc = subprocess.Popen(command(spec, tmp / "a", storage), cwd=ROOT,
                                start_new_session=True, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
        time.sleep(delay)
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    final = subprocess.run(command(spec, tmp / "a", storage), cwd=ROOT, capture_output=True,
                           text=True)
    if other is not None:
        _, err = other.communicate()
        if other.returncode:
            print(f"the second search failed: {err}")
            return 1
    if final.returncode:
        print(f"the final run failed: {final.stderr}")
        return 1
    problems = {"a (killed)": check(tmp / "a", storage)}
    frames = [explore.load(tmp / "a" / "hunt")]
    if a.shared:
        problems["b"] = check(tmp / "b", storage)
        frames.append(explore.load(tmp / "b" / "hunt"))
        both = set(frames[0]["geometry_id"]) & set(frames[1]["geometry_id"])
        problems["a and b"] = [f"{len(both)} geometries evaluated by both searches"] if both \
            else []
    missing = seeds_missing(frames)
    problems["seeds"] = [f"seed geometries never evaluated: {missing}"] if missing else []
    trials = optuna.load_study(study_name="hunt", storage=storage).get_trials()
    print(f"{a.kills} SIGKILLs, {len(trials)} trials, {time.monotonic() - t0:.0f} s, "
          f"load {load:.2f} -> {os.getloadavg()[0]:.2f}; data in {tmp}")
    for who, ps in problems.items():
        print(f"  {who}: {'all checks pass' if not ps else '; '.join(ps)}")
    return 1 if any(problems.values()) else 0


if __name__ == "__main__":
    raise SystemExit(main())
