"""Benchmark of the single-robot pipeline on the paper's robot (issue: certified pipeline).

Measures, in one run on this machine:
  * the whole `cuspcore analyze --robot paper` process (start-up and imports included), median of N;
  * the baseline a user would otherwise script: msolve real solving of the paper's 9-equation
    cusp system {E1-v^2, E2-R2, E3-R3, E4, J, M1..M4, b^2-beta} at each of the 23 interval
    samples, one after the other (and the same with the reduced 7-equation slice system);
  * `cuspcore cusps --robot paper --rho1 14.98` (process and in-process);
  * peak memory (max RSS) of the analyze process and of its largest msolve child.
Prints the figures and the ratio analyze / baseline (target <= 0.5; analyze <= 1.5 s).
"""
from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cuspcore import PAPER_ROBOT, analyze, count_cusps, cusps  # noqa: E402
from cuspcore import msolve  # noqa: E402
from cuspcore.analysis.cusp import own_boxes  # noqa: E402
from cuspcore.checks.verify import FULL_VARIABLES, full_cusp_system  # noqa: E402


def wall(fn, repeat: int) -> list[float]:
    out = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return out


def process(*args: str) -> None:
    subprocess.run([sys.executable, "-m", "cuspcore", *args], check=True, stdout=subprocess.DEVNULL)


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=5)
    ns = ap.parse_args()
    g = PAPER_ROBOT
    ref = analyze(g)
    vs = [iv.sample for iv in ref.intervals]

    t_analyze = wall(lambda: process("analyze", "--robot", "paper"), ns.repeat)
    mem_children = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024

    def baseline9():
        for v in vs:  # the paper's system, built independently by cuspcore.checks.verify
            own_boxes(g, msolve.real_solutions(FULL_VARIABLES, full_cusp_system(g, v)))

    def baseline7():
        for v in vs:
            count_cusps(g, v)

    t_base9 = wall(baseline9, max(1, ns.repeat // 2))
    t_base7 = wall(baseline7, max(1, ns.repeat // 2))
    t_cusps_proc = wall(lambda: process("cusps", "--robot", "paper", "--rho1", "14.98"), ns.repeat)
    t_cusps = wall(lambda: cusps(g, "14.98"), ns.repeat)
    t_inproc = wall(lambda: analyze(g), ns.repeat)
    med = statistics.median
    figures = {
        "analyze_process_median_s": med(t_analyze),
        "analyze_in_process_median_s": med(t_inproc),
        "baseline_9eq_23_samples_s": med(t_base9),
        "baseline_7eq_23_samples_s": med(t_base7),
        "ratio_vs_9eq_baseline": med(t_analyze) / med(t_base9),
        "ratio_vs_7eq_baseline": med(t_analyze) / med(t_base7),
        "cusps_process_median_s": med(t_cusps_proc),
        "cusps_in_process_median_s": med(t_cusps),
        "slices_solved_by_analyze": sum(iv.solved for iv in ref.intervals),
        "peak_rss_children_MiB": mem_children,
        "peak_rss_bench_MiB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }
    for k, v in figures.items():
        print(f"{k:32s} {v:10.3f}" if isinstance(v, float) else f"{k:32s} {v:10d}")
    print(json.dumps(figures))
    print(f"targets: analyze <= 1.5 s: {'met' if med(t_analyze) <= 1.5 else 'MISSED'}; "
          f"ratio <= 0.5: {'met' if figures['ratio_vs_9eq_baseline'] <= 0.5 else 'MISSED'} (9-eq), "
          f"{'met' if figures['ratio_vs_7eq_baseline'] <= 0.5 else 'MISSED'} (7-eq); "
          f"cusps <= 0.15 s: {'met' if med(t_cusps) <= 0.15 else 'MISSED'} (in-process)")


if __name__ == "__main__":
    main()
