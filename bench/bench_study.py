"""Benchmark of the explore runner.

    python3 bench/bench_study.py                 # 100-geometry study: 1 vs 2 workers, overhead
    python3 bench/bench_study.py --many 1000     # also time a 1000-geometry many_cusps study
    python3 bench/bench_study.py --skip-small --many 1000 --results results

Figures printed:
  loop     cuspcore.analyze(g, workers=1) over the study's geometries, in this process
  study 1  explore.run_study with 1 worker (sampling, sandbox, pool, Parquet included)
  study 2  the same with 2 workers
  speed-up = study 1 / study 2 (target >= 1.8); overhead = study 1 / loop - 1 (target <= 5%)
The 1000-geometry run reports its wall time (target <= 30 min with 2 workers) and the
distribution of max_cusps it found.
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
from cuspcore import analyze  # noqa: E402


def small_spec(n: int, seed: int):
    """The quickstart region (designs near the paper's robot) with n geometries."""
    spec = explore.load_spec(ROOT / "studies" / "quickstart.toml")
    return replace(spec, name="bench_small", n=n, seed=seed)


def cpu_idle() -> tuple[int, int]:
    """(idle, total) jiffies of the machine since boot (Linux /proc/stat)."""
    try:
        fields = [int(x) for x in open("/proc/stat").readline().split()[1:]]
    except OSError:
        return 0, 0
    return fields[3] + fields[4], sum(fields)


def machine_note(before, after) -> str:
    """How idle the machine was in between and the load: other users' work skews the figures."""
    idle, total = after[0] - before[0], after[1] - before[1]
    pct = 100 * idle / total if total else float("nan")
    return f"machine idle {pct:.0f}%, load average {os.getloadavg()[0]:.2f}"


def timed_loop(spec) -> float:
    t0 = time.perf_counter()
    for c in explore.candidates(spec):
        if c.invalid is None:
            try:
                analyze(c.geometry(), workers=1, timeout=spec.timeout)
            except (ArithmeticError, RuntimeError):
                pass
    return time.perf_counter() - t0


def timed_study(spec, workers: int, results: Path) -> tuple[float, explore.RunReport]:
    t0 = time.perf_counter()
    report = explore.run_study(spec, results=results / f"w{workers}", workers=workers,
                               progress=False)
    return time.perf_counter() - t0, report


def bench_small(n: int, seed: int, tmp: Path):
    spec = small_spec(n, seed)
    print(f"== {n}-geometry study (quickstart region, seed {seed}); "
          f"{len(os.sched_getaffinity(0))} CPUs available")
    # warm-up: imports, msolve binary and page cache, loky pool start-up
    warm = replace(spec, name="bench_warm", n=2)
    explore.run_study(warm, results=tmp / "warm", workers=2, progress=False)
    c0 = cpu_idle()
    loop = timed_loop(spec)
    c1 = cpu_idle()
    print(f"loop     {loop:8.1f} s   {loop / n:.3f} s/geometry  (cuspcore.analyze, in process; "
          f"{machine_note(c0, c1)})")
    s1, r1 = timed_study(spec, 1, tmp)
    c2 = cpu_idle()
    print(f"study 1  {s1:8.1f} s   {s1 / n:.3f} s/geometry  ({machine_note(c1, c2)})")
    s2, r2 = timed_study(spec, 2, tmp)
    c3 = cpu_idle()
    print(f"study 2  {s2:8.1f} s   {s2 / n:.3f} s/geometry  ({machine_note(c2, c3)})")
    for label, wall, r in (("1 worker ", s1, r1), ("2 workers", s2, r2)):
        busy = explore.load(r.path)["elapsed_s"].sum()
        print(f"  {label}: {r.line()}\n    concurrency sum(elapsed_s)/wall = {busy / wall:.2f}")
    same = explore.load(r1.path).drop(columns="elapsed_s").equals(
        explore.load(r2.path).drop(columns="elapsed_s"))
    print(f"speed-up 2 vs 1 worker: {s1 / s2:.2f}x   (target >= 1.8)")
    print(f"overhead per geometry:  {100 * (s1 / loop - 1):+.1f}%  "
          f"({(s1 - loop) / n * 1000:+.0f} ms/geometry; target <= 5%)")
    print(f"rows identical for 1 and 2 workers: {same}")


def bench_many(n: int, workers: int, results: Path):
    spec = explore.load_spec(ROOT / "studies" / "many_cusps.toml")
    spec = replace(spec, name=f"many_cusps_{n}", n=n)
    print(f"== {n}-geometry many_cusps study, {workers} workers -> {results / spec.name}")
    t0 = time.perf_counter()
    report = explore.run_study(spec, results=results, workers=workers, progress=True)
    wall = time.perf_counter() - t0
    print(report.line())
    print(f"wall time: {wall:.0f} s = {wall / 60:.1f} min  (target <= 30 min with 2 workers)")
    print(explore.format_summary(explore.summary(explore.load(report.path))))


def main(argv=None):
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("-n", type=int, default=100, help="geometries of the small study (100)")
    p.add_argument("--seed", type=int, default=11)
    p.add_argument("--skip-small", action="store_true")
    p.add_argument("--many", type=int, metavar="N", help="also time an N-geometry many_cusps study")
    p.add_argument("--workers", type=int, default=2, help="workers of the many_cusps run")
    p.add_argument("--results", type=Path, help="keep the many_cusps dataset here "
                   "(default: a temporary directory)")
    a = p.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench-study-") as tmp:
        if not a.skip_small:
            bench_small(a.n, a.seed, Path(tmp))
        if a.many:
            bench_many(a.many, a.workers, a.results or Path(tmp))


if __name__ == "__main__":
    main()
