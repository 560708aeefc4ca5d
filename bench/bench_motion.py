"""Benchmark of certified assembly-mode changing motions (issue 16; target <= 2 s per motion on
one core).

    python3 bench/bench_motion.py                 # the paper's robot and the 14-cusp design
    python3 bench/bench_motion.py --only paper
    python3 bench/bench_motion.py --graphs        # also the mode graphs (motion.mode_graph)

For each cusp of the slice: seconds to certify the motion (``cuspcore.motion.motion`` with the
slice's cusps given: the loop's design, msolve's assembly modes at its start, the certified
tracking, including the attempts from modes that meet a fold), wall-clock seconds and the
CPU seconds of this process (less sensitive to a shared machine; msolve's assembly-mode solve
runs in a child process and is not in them, ~0.05 s), pieces, loop radius, start and end
modes, or the reason it could not be certified.  The slice's own ``cusps()`` call is timed
apart.  Prints ``os.getloadavg()`` at start and end (other users' work skews the figures).
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cuspcore import PAPER_ROBOT, CertificationError, Geometry, cusps  # noqa: E402
from cuspcore.motion import mode_graph, motion  # noqa: E402

CASES = {
    "paper": (PAPER_ROBOT, "14.98"),
    "paper28": (PAPER_ROBOT, "28.10"),
    "fourteen": (Geometry("24.47", "17.26", "21.73", "10.63", "3.9", "8.02", 1), "95/3"),
}


def run(name: str, g, rho1: str) -> list[tuple]:
    t = time.perf_counter()
    points = cusps(g, rho1)
    print(f"\n{name}: {g}  rho1 = {rho1}: {len(points)} cusps ({time.perf_counter() - t:.2f} s "
          "for cusps())", flush=True)
    print(f"  {'cusp':>4}  {'rho2':>9}  {'rho3':>9}  {'wall s':>7}  {'cpu s':>6}  {'pieces':>6}  "
          f"{'radius':>8}  modes  result")
    rows = []
    for k in range(1, len(points) + 1):
        p = points[k - 1]
        t, c = time.perf_counter(), time.process_time()
        try:
            m = motion(g, rho1, k, points=points)
        except CertificationError as exc:
            dt, dc = time.perf_counter() - t, time.process_time() - c
            rows.append((k, dt, None, dc))
            print(f"  {k:4d}  {p.rho2:9.4f}  {p.rho3:9.4f}  {dt:7.2f}  {dc:6.2f}  {'-':>6}  "
                  f"{'-':>8}  {'-':>5}  not certified: {str(exc)[:150]}", flush=True)
            continue
        dt, dc = time.perf_counter() - t, time.process_time() - c
        rows.append((k, dt, len(m.pieces), dc))
        print(f"  {k:4d}  {p.rho2:9.4f}  {p.rho3:9.4f}  {dt:7.2f}  {dc:6.2f}  {len(m.pieces):6d}  "
              f"{m.radius:8.2g}  {m.start_mode}->{m.end_mode}/{len(m.modes)}  certified "
              f"(crossings {m.crossings})", flush=True)
    ok = [r for r in rows if r[2] is not None]
    if ok:
        secs, cpu = [r[1] for r in ok], [r[3] for r in ok]
        print(f"  certified {len(ok)}/{len(rows)}: seconds per motion (wall) median "
              f"{statistics.median(secs):.2f}, max {max(secs):.2f}, "
              f"mean {statistics.mean(secs):.2f}; cpu median {statistics.median(cpu):.2f}, "
              f"max {max(cpu):.2f}; "
              f"pieces per motion median {statistics.median(r[2] for r in ok):.0f}, "
              f"max {max(r[2] for r in ok)}")
    return rows


def graph(name: str, g, rho1: str) -> None:
    """The modes at one point of the slice and which the loops join: seconds, edges, components."""
    points = cusps(g, rho1)
    t = time.perf_counter()
    mg = mode_graph(g, rho1, points=points)
    dt = time.perf_counter() - t
    changed = [e for e in mg.edges if e.start != e.end]
    print(f"\n{name} graph at (rho2, rho3) = ({float(mg.at[0])}, {float(mg.at[1])}): "
          f"{len(mg.modes)} modes (signs {[m.detJ_sign for m in mg.modes]}), {len(points)} cusps; "
          f"{len(mg.edges)} certified motions ({len(changed)} change mode: "
          f"{sorted({(e.start, e.end) for e in changed})}), {len(mg.failures)} not certified; "
          f"components {mg.components()}; {dt:.1f} s", flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", choices=sorted(CASES), action="append")
    ap.add_argument("--graphs", action="store_true", help="also the mode graph of each slice")
    ns = ap.parse_args(argv)
    print(f"load average at start: {os.getloadavg()}")
    t = time.perf_counter()
    for name in ns.only or list(CASES):
        run(name, *CASES[name])
        if ns.graphs:
            graph(name, *CASES[name])
    print(f"\ntotal {time.perf_counter() - t:.1f} s; load average at end: {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
