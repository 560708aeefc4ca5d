"""Cheaper DV systems, side by side (issue 7): msolve CPU and wall time per call, same designs.

For each of N designs of ``studies/many_cusps.toml`` (sigma = +1; the call solves both
orientations), every variant below writes one DV system, runs msolve on it (one thread, in a
private temporary directory) and reads the real solutions.  The msolve CPU time of each call is
the child's own rusage (os.wait4), less sensitive to a shared machine than wall time.  Each
variant's DV points (per orientation, as ``dv_solutions`` forms them at 128 bits) are compared
with the reference variant's: same number, and one to one overlapping exact intervals.

Prints, per variant: median and p99 of CPU and wall time, the ratio of the medians / p99s to the
reference, the share of designs on which the variant's call took less CPU than the reference's, the number of designs whose DV points differ, of those whose boxes are identical
(same exact bounds: the stored DV intervals would not change in any digit), and failures.  Variants are run
interleaved design by design, so a change of machine load hits them alike.

    .venv/bin/python bench/bench_dv_variants.py -n 100              # all variants
    .venv/bin/python bench/bench_dv_variants.py -n 20 --only ref,order_bycsx
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import flint  # noqa: E402

import explore  # noqa: E402
from cuspcore import msolve  # noqa: E402
from cuspcore.analysis.discriminant import _clusters, _rho1_interval, dv_polynomials, dv_system  # noqa: E402
from cuspcore.model import VARIABLES, lift, remainder  # noqa: E402

SPEC = Path(__file__).resolve().parents[1] / "studies" / "many_cusps.toml"


@dataclass(frozen=True)
class Variant:
    name: str
    order: tuple[str, ...] = VARIABLES     # msolve's variable line (the last one is eliminated last)
    minors: tuple[int, int] = (0, 1)
    saturate: bool = False                 # add u with u*(x^2+y^2) = 1: drops the rho1 = 0 solutions
    options: tuple[str, ...] = ()
    precision: int = 128
    reduce: int = 0                        # 1: J, M_k, D_k reduced mod (b^2-beta, c^2+s^2-1); 2: also mod J
    drop: tuple[int, ...] = ()             # indices of M_k left out
    note: str = ""


VARIANTS = [
    Variant("ref", note="old system (ce84714): x,y,c,s,b; D_1, D_2 as built; -p 128"),
    Variant("reduce1", reduce=1, note="J, M, D mod (b^2-beta, E4): same ideal"),
    Variant("reduce2", reduce=2, note="... M, D also mod J (cuspcore.dv_system): same ideal"),
    Variant("reduce3", reduce=3, note="... D also mod M_k: same ideal"),
    Variant("reduce2_l1", reduce=2, options=("-l", "1"), note="exact sparse/dense linear algebra"),
    Variant("reduce2_s20", reduce=2, options=("-s", "20"), note="hash table 2^20"),
    Variant("reduce2_q1", reduce=2, options=("-q", "1"), note="signature-based F4"),
    Variant("reduce2_d4", reduce=2, options=("-d", "4"), note="all normal forms"),
    Variant("reduce2_c1", reduce=2, options=("-c", "1"), note="no random linear form"),
    Variant("reduce2_p64", reduce=2, precision=64, note="-p 64 (boxes change)"),
    Variant("reduce2_xybsc", reduce=2, order=("x", "y", "b", "s", "c"),
            note="msolve's final order given directly"),
    Variant("reduce2_bycsx", reduce=2, order=("b", "y", "c", "s", "x"), note="order changes boxes"),
    Variant("reduce2_bxysc", reduce=2, order=("b", "x", "y", "s", "c")),
    Variant("minors23", reduce=2, minors=(2, 3), note="D_3, D_4"),
    Variant("drop_M4", reduce=2, drop=(3,), note="M_4 left out (ideal may grow)"),
    Variant("sat_u", order=("u", "b", "y", "c", "s", "x"), saturate=True,
            note="u*(x^2+y^2)-1: no rho1=0 solutions (degree 136 -> 112)"),
    Variant("l44", reduce=2, options=("-l", "44"), note="probabilistic linear algebra"),
]


def designs(n: int):
    cands = explore.candidates(explore.load_spec(SPEC))
    return [c.geometry() for c in cands if c.sigma == 1 and c.invalid is None][:n]


def system(g, v: Variant):
    eq = g.equations
    D = dv_polynomials(g, minors=v.minors)
    M = [m for k, m in enumerate(eq.M) if k not in v.drop]
    if v.reduce == 2 and not v.drop:
        polys = dv_system(g, minors=v.minors)          # what cuspcore sends
    elif v.reduce:
        side = [eq.beta_eq, eq.E[3]]
        J = remainder(eq.J, side)
        div = side + [J] if v.reduce >= 2 else side
        M = [remainder(m, div) for m in M]
        div_d = div + M if v.reduce >= 3 else div
        polys = [eq.E[3], J, *M, eq.beta_eq, *(remainder(d, div_d) for d in D)]
    else:
        polys = [eq.E[3], eq.J, *M, eq.beta_eq, *D]
    names = VARIABLES
    if v.saturate:
        names = VARIABLES + ("u",)
        ctx = flint.fmpq_mpoly_ctx.get(names, "degrevlex")
        polys = [lift(p, ctx) for p in polys]
        x, y, *_, u = ctx.gens()
        polys.append(u * (x ** 2 + y ** 2) - 1)
    return names, polys


def run(g, v: Variant):
    """(cpu_s, wall_s, boxes in (x, y, c, s, b) order) of one msolve call."""
    names, polys = system(g, v)
    lines = msolve._integer_lines(names, polys, 0)
    with tempfile.TemporaryDirectory(prefix="bench-dv-") as tmp:
        inp, out = os.path.join(tmp, "in.ms"), os.path.join(tmp, "out.ms")
        with open(inp, "w") as fh:
            fh.write(",".join(v.order) + "\n0\n" + ",\n".join(lines) + "\n")
        cmd = [msolve.msolve_path(), "-f", inp, "-o", out, "-t", "1", "-p", str(v.precision),
               *v.options]
        t = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        _, status, ru = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - t
        proc.returncode = os.waitstatus_to_exitcode(status)
        err = proc.stderr.read().decode(errors="replace")
        proc.stderr.close()
        if proc.returncode != 0:
            raise msolve.MsolveError(f"status {proc.returncode}: {err[:200]}")
        with open(out) as fh:
            boxes = msolve._parse_real(fh.read(), len(v.order))
    pos = [v.order.index(n) for n in VARIABLES]
    boxes = [msolve.Box(tuple(b.lo[i] for i in pos), tuple(b.hi[i] for i in pos)) for b in boxes]
    return ru.ru_utime + ru.ru_stime, wall, boxes


def dv_points(boxes, sigma: int, bits: int = 160):
    """The DV points of one orientation, as ``dv_solutions`` forms them."""
    found = []
    for box in boxes:
        blo, bhi = box.interval(4)
        if (blo > 0) != (sigma > 0):
            continue
        (xl, xh), (yl, yh) = box.interval(0), box.interval(1)
        if xl <= 0 <= xh and yl <= 0 <= yh:
            continue
        found.append((_rho1_interval(box, bits), box))
    found.sort(key=lambda ib: ib[0])
    return [(lo, hi, len(m)) for lo, hi, m in _clusters(found)]


def same_points(a, b) -> bool:
    """One to one overlapping intervals with the same multiplicities (both lists sorted)."""
    return len(a) == len(b) and all(p[0] <= q[1] and q[0] <= p[1] and p[2] == q[2]
                                    for p, q in zip(a, b))


def pct(xs, q):
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(round(q * (len(xs) - 1))))]


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("-n", type=int, default=100)
    ap.add_argument("--only", help="comma-separated variant names (ref is always run)")
    ns = ap.parse_args()
    chosen = VARIANTS if not ns.only else \
        [v for v in VARIANTS if v.name == "ref" or v.name in ns.only.split(",")]
    gs = designs(ns.n)
    load0 = os.getloadavg()
    stats = {v.name: {"cpu": [], "wall": [], "diff": 0, "fail": 0, "same": 0, "paired": []} for v in chosen}
    for i, g in enumerate(gs):
        ref = None
        for v in chosen:
            st = stats[v.name]
            try:
                cpu, wall, boxes = run(g, v)
            except msolve.MsolveError as exc:
                st["fail"] += 1
                print(f"  {v.name} {g}: {exc}", file=sys.stderr)
                continue
            st["cpu"].append(cpu)
            st["wall"].append(wall)
            if v.name == "ref":
                ref_cpu = cpu
            elif ref is not None:
                st["paired"].append(cpu / ref_cpu)
            pts = [dv_points(boxes, s) for s in (1, -1)]
            if v.name == "ref":
                ref, ref_boxes = pts, sorted(boxes, key=lambda b: b.lo)
            elif ref is not None and sorted(boxes, key=lambda b: b.lo) == ref_boxes:
                st["same"] += 1
            elif ref is not None and not all(same_points(a, b) for a, b in zip(ref, pts)):
                st["diff"] += 1
                print(f"  {v.name} {g}: DV points differ ({[len(p) for p in pts]} vs "
                      f"{[len(p) for p in ref]})", file=sys.stderr)
        if (i + 1) % 10 == 0:
            print(f"  ... {i + 1}/{len(gs)} designs, load {os.getloadavg()[0]:.2f}", file=sys.stderr)
    load1 = os.getloadavg()
    r = stats["ref"]
    rc_med, rc_p99 = statistics.median(r["cpu"]), pct(r["cpu"], 0.99)
    print(f"{len(gs)} designs of many_cusps (sigma=+1, one call = both orientations), msolve -t 1; "
          f"load {load0[0]:.2f} at start, {load1[0]:.2f} at end")
    print(f"{'variant':16s} {'cpu med':>8s} {'cpu p99':>8s} {'wall med':>8s} {'wall p99':>8s} "
          f"{'ratio med':>9s} {'ratio p99':>9s} {'faster':>6s} {'differ':>6s} {'same':>5s} {'fail':>4s}  note")
    for v in chosen:
        st = stats[v.name]
        if not st["cpu"]:
            print(f"{v.name:16s} all calls failed")
            continue
        med, p99 = statistics.median(st["cpu"]), pct(st["cpu"], 0.99)
        faster = (f"{sum(r < 1 for r in st['paired']) / len(st['paired']):6.0%}"
                  if st["paired"] else f"{'':6s}")
        print(f"{v.name:16s} {med:8.3f} {p99:8.3f} {statistics.median(st['wall']):8.3f} "
              f"{pct(st['wall'], 0.99):8.3f} {med / rc_med:9.3f} {p99 / rc_p99:9.3f} {faster} "
              f"{st['diff']:6d} {st['same']:5d} {st['fail']:4d}  {v.note}")


if __name__ == "__main__":
    main()
