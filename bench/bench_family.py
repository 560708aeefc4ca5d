"""Families of designs, side by side in one run: the ladders by arithmetic (the default) against
an exact analysis inside every segment (``--exact-segments``, the way before), on

1. the reference family (docs/design.md section 9): from the 12-cusp design to the 14-cusp
   design, 16 swaps, one change of max_cusps;
2. the line d1 from 10.2 to 11.0 at A2x=24.47, A3=(17.26, 21.73), d2=3.9, d3=8.02, through the
   14-cusp design (~30 events).

For each: wall seconds of both ways and their ratio, the events found and certified, the
seconds by part, and whether the two ways give the same events and ladders.  Optionally
(``--bisection``) one event located to 1e-12 by bisection with exact analyses, against its
certificate.  With ``--tubes``, a third way in the same run: the arithmetic plus certified
tubes (``family(..., tubes=True)``): its seconds, the ratio against the arithmetic alone, the
segments whose order it proves, its pieces and gaps.  Single-threaded analyses; the load
average is printed at the start and the end.

    .venv/bin/python bench/bench_family.py [--only reference|line] [--bisection] [--tubes]
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from fractions import Fraction
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cuspcore import Geometry, analyze  # noqa: E402
from cuspcore.family import SegmentSystem, family  # noqa: E402

TWELVE = Geometry("24.5", "17.4", "21.7", "10.4", "4", "8", 1)
FOURTEEN = Geometry("24.47", "17.26", "21.73", "10.63", "3.9", "8.02", 1)
LINE = (Geometry("24.47", "17.26", "21.73", "10.2", "3.9", "8.02", 1),
        Geometry("24.47", "17.26", "21.73", "11", "3.9", "8.02", 1))
CASES = {"reference": (TWELVE, FOURTEEN), "line": LINE}


def timed(g0, g1, exact: bool, tubes: bool = False):
    t0, c0 = time.perf_counter(), time.process_time()
    fam = family(g0, g1, exact_segments=exact, tubes=tubes)
    return fam, time.perf_counter() - t0, time.process_time() - c0


def compare(name: str, g0, g1, tubes: bool = False) -> float:
    fast, wall_a, cpu_a = timed(g0, g1, False)
    slow, wall_e, cpu_e = timed(g0, g1, True)
    same_events = [(e.kind, e.t_lo, e.t_hi) for e in fast.events] == \
        [(e.kind, e.t_lo, e.t_hi) for e in slow.events]
    same_ladders = [s.counts for s in fast.segments] == [s.counts for s in slow.segments]
    ways = {s.counts_by == "arithmetic" for s in fast.segments}
    print(f"{name}: {len(fast.events)} events ({sum(e.certified for e in fast.events)} "
          f"certified), {len(fast.segments)} segments; ladders by arithmetic: "
          f"{ways == {True}} {fast.notes or ''}")
    print(f"  arithmetic  {wall_a:6.1f} s wall, {cpu_a:6.1f} s CPU, {len(fast.analyses)} exact "
          "analyses: " + ", ".join(f"{k} {v:.1f} s" for k, v in fast.seconds.items()))
    print(f"  exact       {wall_e:6.1f} s wall, {cpu_e:6.1f} s CPU, {len(slow.analyses)} exact "
          "analyses: " + ", ".join(f"{k} {v:.1f} s" for k, v in slow.seconds.items()))
    print(f"  ratio arithmetic / exact: {wall_a / wall_e:.3f} (wall), {cpu_a / cpu_e:.3f} (CPU); "
          f"same events: {same_events}, same ladders: {same_ladders}")
    if tubes:
        proven, wall_t, cpu_t = timed(g0, g1, False, tubes=True)
        certified = sum(s.order_certified for s in proven.segments)
        print(f"  tubes       {wall_t:6.1f} s wall, {cpu_t:6.1f} s CPU: "
              + ", ".join(f"{k} {v:.1f} s" for k, v in proven.seconds.items()))
        print(f"  order certified on {certified} of {len(proven.segments)} segments; "
              f"{[n for n in proven.notes if n.startswith('tubes:')]}; ratio tubes / "
              f"arithmetic {wall_t / wall_a:.2f}, tubes / exact {wall_t / wall_e:.2f} (wall)")
    return wall_a / wall_e


def bisection(width=Fraction(1, 10 ** 12)):
    """The 12 -> 14 event of the reference family by bisection with exact analyses."""
    seg = SegmentSystem.between(TWELVE, FOURTEEN)
    lo, hi = Fraction(31, 32), Fraction(1)
    n, t0 = 0, time.perf_counter()
    while hi - lo > width:
        mid = (lo + hi) / 2
        n += 1
        if analyze(seg.geometry(mid), workers=1).max_cusps == 12:
            lo = mid
        else:
            hi = mid
    dt = time.perf_counter() - t0
    print(f"bisection: ]{float(lo):.16f}, {float(hi):.16f}[ after {n} exact analyses, "
          f"{dt:.1f} s ({dt / n:.2f} s each)")


def main():
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", choices=sorted(CASES))
    ap.add_argument("--bisection", action="store_true")
    ap.add_argument("--tubes", action="store_true", help="also time the families with tubes")
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} at the start, {os.cpu_count()} cores")
    for name, (g0, g1) in CASES.items():
        if args.only in (None, name):
            compare(name, g0, g1, args.tubes)
    if args.bisection:
        bisection()
    print(f"load average {os.getloadavg()[0]:.2f} at the end")


if __name__ == "__main__":
    main()
