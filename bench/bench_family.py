"""Families of designs (issue 14), side by side in one run:

1. locating one event to 1e-12 in t: the certified swap (float guess from the tracking, exact
   refinement, Krawczyk) against a bisection with exact ``analyze`` at rational t (the only
   way before issue 14), from the bracket [31/32, 1] of the k/32 scan;
2. the whole reference family (20 DV points, its events): seconds, split into exact analyses,
   tracking and certification.

    .venv/bin/python bench/bench_family.py [--no-bisection] [--no-family]

Single-threaded analyses (workers=1); the machine's load is printed, timings scale with it."""
from __future__ import annotations

import argparse
import os
import sys
import time
from fractions import Fraction
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cuspcore import Geometry, analyze  # noqa: E402
from cuspcore.family.events import SegmentSystem, certify_swap  # noqa: E402
from cuspcore.family import (_box_points, _choose_minor, _swap_guess,  # noqa: E402
                             analysis_with_dv, family, track)

TWELVE = Geometry("24.5", "17.4", "21.7", "10.4", "4", "8", 1)
FOURTEEN = Geometry("24.47", "17.26", "21.73", "10.63", "3.9", "8.02", 1)


def certified_event():
    seg = SegmentSystem.between(TWELVE, FOURTEEN)
    t0 = time.perf_counter()
    a0, dv0 = analysis_with_dv(TWELVE)
    t_an = time.perf_counter() - t0
    starts = [_choose_minor(seg, z, 0.0, dv0.vanishing) for _, z in _box_points(TWELVE, dv0)]
    # the tracking, restricted to the two points of the event, from t = 31/32 on: what a
    # family run spends on this event (the full tracking is timed with the family)
    t0 = time.perf_counter()
    tr = track(seg, [s for s in starts if s is not None], 0.0, 1.0)
    t_track = time.perf_counter() - t0
    cands = [c for c in tr.candidates if c.kind == "swap" and 0.975 < c.t < 0.985]
    c = cands[0]
    pi, pj = tr.points[c.labels[0]], tr.points[c.labels[1]]
    t0 = time.perf_counter()
    u0 = _swap_guess(seg, pi, pj, c.t)
    cert = certify_swap(seg, pi.k, pj.k, u0)
    t_cold = time.perf_counter() - t0
    t0 = time.perf_counter()        # again: the exact polynomials' majorants are now built
    cert = certify_swap(seg, pi.k, pj.k, u0)
    t_cert = time.perf_counter() - t0
    t_lo, t_hi = cert.t
    print(f"certified swap: t in [{float(t_lo):.16f}, {float(t_hi):.16f}] "
          f"(width {float(t_hi - t_lo):.1e})")
    print(f"  certification (refinement + Krawczyk): {t_cert:.2f} s ({t_cold:.2f} s the first "
          f"time, building the majorants of the minor's polynomials); the tracking of all "
          f"{len(tr.points)} DV points over [0, 1]: {t_track:.1f} s; exact analysis at t=0: "
          f"{t_an:.1f} s")
    return t_cert, t_track, t_an, (t_lo + t_hi) / 2


def bisection(width=Fraction(1, 10 ** 12)):
    seg = SegmentSystem.between(TWELVE, FOURTEEN)
    lo, hi = Fraction(31, 32), Fraction(1)
    n, t0 = 0, time.perf_counter()
    while hi - lo > width:
        mid = (lo + hi) / 2
        m = analyze(seg.geometry(mid), workers=1).max_cusps
        n += 1
        if m == 12:
            lo = mid
        else:
            hi = mid
    dt = time.perf_counter() - t0
    print(f"bisection: ]{float(lo):.16f}, {float(hi):.16f}[ after {n} exact analyses, "
          f"{dt:.1f} s ({dt / n:.2f} s each)")
    return dt, (lo, hi)


def whole_family():
    t0 = time.perf_counter()
    fam = family(TWELVE, FOURTEEN)
    dt = time.perf_counter() - t0
    cert = sum(e.certified for e in fam.events)
    print(f"family: {len(fam.events)} events ({cert} certified), {len(fam.segments)} segments, "
          f"{len(fam.analyses)} exact analyses, {dt:.1f} s: "
          + ", ".join(f"{k} {v:.1f} s" for k, v in fam.seconds.items()))
    for e in fam.events:
        print(f"  {e.kind:5s} {e.labels} t~{float(e.t_lo):.10f} certified={e.certified} "
              f"max {e.max_cusps_before}->{e.max_cusps_after}")
    return dt


def main():
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--no-bisection", action="store_true")
    ap.add_argument("--no-family", action="store_true")
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    t_cert, t_track, t_an, t_star = certified_event()
    if not args.no_bisection:
        dt, (lo, hi) = bisection()
        assert lo < t_star < hi, "the certified event is not in the bisection bracket"
        print(f"ratio certified / bisection: {t_cert / dt:.4f} (certification only), "
              f"{(t_cert + t_track + t_an) / dt:.3f} (with the analysis at t=0 and the full "
              f"tracking)")
    if not args.no_family:
        whole_family()


if __name__ == "__main__":
    main()
