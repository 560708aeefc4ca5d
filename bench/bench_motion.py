"""Benchmark of certified assembly-mode changing motions (issues 16 and 25; target: every cusp
of the three slices certified, median <= 1 s and max <= 5 s per motion on one core).

    python3 bench/bench_motion.py                 # the three slices, with the axis-box baseline
    python3 bench/bench_motion.py --only paper28
    python3 bench/bench_motion.py --no-baseline   # the motions alone
    python3 bench/bench_motion.py --graphs        # also the mode graphs (motion.mode_graph)

For each cusp of the slice: seconds to certify the motion (``cuspcore.motion.motion`` with the
slice's cusps given: the cusp's branches traced, the loops looked at, msolve's assembly modes at
the loop's start, the certified pieces, including the attempts from modes that meet a fold),
wall-clock seconds and the CPU seconds of this process (less sensitive to a shared machine;
msolve runs in a child process and is not in them, ~0.05 s a call), pieces, the loop's depth
into the cusp region, start and end modes, or the reason it was refused.  The baseline, in the
same run: the same loop and start mode certified with axis boxes (``frame="axes"``, the way
before issue 25), capped at BASELINE_CAP pieces.  The slice's own ``cusps()`` call is timed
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
from cuspcore.motion import follow_path, mode_graph, motion  # noqa: E402

CASES = {
    "paper": (PAPER_ROBOT, "14.98"),
    "paper28": (PAPER_ROBOT, "28.10"),
    "fourteen": (Geometry("24.47", "17.26", "21.73", "10.63", "3.9", "8.02", 1), "95/3"),
}
BASELINE_CAP = 3000       # pieces of an axis-box motion before it is given up


def baseline(g, rho1, m) -> tuple[str, float, int | None]:
    """The axis-box way along the same loop from the same mode: (result, seconds, pieces)."""
    t = time.perf_counter()
    try:
        b = follow_path(g, rho1, m.path, m.start_mode, modes=m.modes, frame="axes",
                        max_pieces=BASELINE_CAP)
    except CertificationError as exc:
        why = "cap" if "pieces" in str(exc) else "refused"
        return why, time.perf_counter() - t, None
    return "ok", time.perf_counter() - t, len(b.pieces)


def run(name: str, g, rho1: str, with_baseline: bool) -> list[dict]:
    t = time.perf_counter()
    points = cusps(g, rho1)
    print(f"\n{name}: {g}  rho1 = {rho1}: {len(points)} cusps ({time.perf_counter() - t:.2f} s "
          "for cusps())", flush=True)
    print(f"  {'cusp':>4}  {'rho2':>9}  {'rho3':>9}  {'wall s':>7}  {'cpu s':>6}  {'pieces':>6}  "
          f"{'depth':>8}  {'modes':>7}  {'axes: pieces':>12}  {'s':>6}  result")
    rows = []
    for k in range(1, len(points) + 1):
        p = points[k - 1]
        t, c = time.perf_counter(), time.process_time()
        try:
            m = motion(g, rho1, k, points=points)
        except CertificationError as exc:
            dt, dc = time.perf_counter() - t, time.process_time() - c
            rows.append({"k": k, "wall": dt, "cpu": dc, "pieces": None})
            print(f"  {k:4d}  {p.rho2:9.4f}  {p.rho3:9.4f}  {dt:7.2f}  {dc:6.2f}  {'-':>6}  "
                  f"{'-':>8}  {'-':>7}  {'':>12}  {'':>6}  not certified: {str(exc)[:150]}",
                  flush=True)
            continue
        dt, dc = time.perf_counter() - t, time.process_time() - c
        row = {"k": k, "wall": dt, "cpu": dc, "pieces": len(m.pieces)}
        base = ""
        if with_baseline:
            result, bs, bp = baseline(g, rho1, m)
            row.update(axes=result, axes_s=bs, axes_pieces=bp)
            base = f"{(str(bp) if bp else '>' + str(BASELINE_CAP) if result == 'cap' else 'refused'):>12}  {bs:6.2f}"
        else:
            base = f"{'':>12}  {'':>6}"
        rows.append(row)
        print(f"  {k:4d}  {p.rho2:9.4f}  {p.rho3:9.4f}  {dt:7.2f}  {dc:6.2f}  {len(m.pieces):6d}  "
              f"{m.radius:8.2g}  {f'{m.start_mode}->{m.end_mode}/{len(m.modes)}':>7}  {base}  "
              f"certified", flush=True)
    summary(rows, with_baseline)
    return rows


def summary(rows: list[dict], with_baseline: bool, label: str = "  ") -> None:
    ok = [r for r in rows if r["pieces"] is not None]
    print(f"{label}certified {len(ok)}/{len(rows)}", end="")
    if ok:
        secs, cpu = [r["wall"] for r in ok], [r["cpu"] for r in ok]
        print(f": seconds per motion (wall) median {statistics.median(secs):.2f}, max "
              f"{max(secs):.2f}; cpu median {statistics.median(cpu):.2f}, max {max(cpu):.2f}; "
              f"pieces median {statistics.median(r['pieces'] for r in ok):.0f}, max "
              f"{max(r['pieces'] for r in ok)}", end="")
        if with_baseline:
            done = [r for r in ok if r.get("axes") == "ok"]
            print(f"\n{label}axis boxes on the same loops: {len(done)}/{len(ok)} certified within "
                  f"{BASELINE_CAP} pieces", end="")
            if done:
                ratio = [r["axes_pieces"] / r["pieces"] for r in done]
                tr = [r["axes_s"] / r["wall"] for r in done]
                print(f"; where both are: pieces axes/singular median {statistics.median(ratio):.1f}"
                      f" (max {max(ratio):.1f}), seconds axes/singular median "
                      f"{statistics.median(tr):.1f}", end="")
    print(flush=True)


def graph(name: str, g, rho1: str) -> None:
    """The modes at one point of the slice and which the loops join: seconds, edges, pairs."""
    points = cusps(g, rho1)
    t = time.perf_counter()
    mg = mode_graph(g, rho1, points=points)
    dt = time.perf_counter() - t
    changed = [e for e in mg.edges if e.start != e.end]
    pairs = mg.pairs()
    print(f"\n{name} graph at (rho2, rho3) = ({float(mg.at[0])}, {float(mg.at[1])}): "
          f"{len(mg.modes)} modes (signs {[m.detJ_sign for m in mg.modes]}), {len(points)} cusps; "
          f"{len(mg.edges)} certified motions ({len(changed)} change mode: "
          f"{sorted({(e.start, e.end) for e in changed})}), {len(mg.failures)} not certified; "
          f"components {mg.components()}; pairs: {sum(p.joined for p in pairs)} joined, "
          f"{sum(p.apart for p in pairs)} apart, "
          f"{sum(not (p.joined or p.apart) for p in pairs)} open; {dt:.1f} s", flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", choices=sorted(CASES), action="append")
    ap.add_argument("--no-baseline", action="store_true", help="skip the axis-box baseline")
    ap.add_argument("--graphs", action="store_true", help="also the mode graph of each slice")
    ns = ap.parse_args(argv)
    print(f"load average at start: {os.getloadavg()}")
    t = time.perf_counter()
    every = []
    for name in ns.only or list(CASES):
        every += run(name, *CASES[name], not ns.no_baseline)
        if ns.graphs:
            graph(name, *CASES[name])
    print("\nall slices:")
    summary(every, not ns.no_baseline)
    print(f"\ntotal {time.perf_counter() - t:.1f} s; load average at end: {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
