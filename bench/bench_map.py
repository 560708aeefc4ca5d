"""Benchmark of a design map drawn from its boundaries against the quadtree, in one run.

Issue 24's target: ``studies/map_record14.toml`` (33 + 33 seed lines, vertices every 1/256) in
<= 10 min on 2 cores, the 14 band as one region with both edges traced, every vertex certified;
the quadtree's figure in the README was 136 min for 32 x 32 -> 1/256.

    .venv/bin/python bench/bench_map.py                                   # map_record14
    .venv/bin/python bench/bench_map.py --resolution 4 --finest 64        # a smaller one
    .venv/bin/python bench/bench_map.py --quadtree-resolution 8 --quadtree-finest 32
    .venv/bin/python bench/bench_map.py --steps        # each step of the drawn map, timed

Runs ``explore.map.run.run_map`` twice into fresh results directories: the map drawn from its
boundaries (the study's resolution and finest unless given), then the quadtree of the same
plane at a smaller size (the baseline, default 8 -> 1/32).  Prints for each: wall time, designs
analysed; for the drawn map: seed lines, events, curves, vertices (certified), regions, the
regions of the largest count and whether the known designs of the plane lie in a region of
their certified count; the ratio of the two walls and the quadtree's wall scaled to the drawn
map's finest (its designs grow ~ linearly with finest for a fixed boundary length).
``os.getloadavg()`` at start and end: the machines are shared.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from dataclasses import replace
from fractions import Fraction
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from explore import load_boundaries, load_regions  # noqa: E402
from explore.map.query import query  # noqa: E402
from explore.map.run import run_map  # noqa: E402
from explore.map.spec import load_map  # noqa: E402
from explore.reports.map_chart import KNOWN_DESIGNS  # noqa: E402


def timed(m, results: str, workers: int, steps: bool = False):
    t = time.perf_counter()
    rep = run_map(m, results=results, workers=workers, progress=steps,
                  echo=lambda line: print(f"  {time.perf_counter() - t:7.1f} s  {line}",
                                          flush=True))
    return rep, time.perf_counter() - t


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("study", nargs="?", default=str(ROOT / "studies" / "map_record14.toml"))
    ap.add_argument("--resolution", type=int, help="the drawn map's seed lines (default: the "
                    "study's)")
    ap.add_argument("--finest", type=int, help="the drawn map's vertex spacing (default: the "
                    "study's)")
    ap.add_argument("--quadtree-resolution", type=int, default=8)
    ap.add_argument("--quadtree-finest", type=int, default=32)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--no-quadtree", action="store_true")
    ap.add_argument("--steps", action="store_true", help="print the drawn map's steps as they "
                    "start (the time of each phase)")
    ns = ap.parse_args(argv)
    print(f"load average at start: {os.getloadavg()}", flush=True)
    m = load_map(ns.study)
    drawn = replace(m, method="boundaries", resolution=ns.resolution or m.resolution,
                    finest=ns.finest or m.finest)
    rep, wall = timed(drawn, tempfile.mkdtemp(prefix="bench_map_drawn_"), ns.workers, ns.steps)
    d = rep.drawn
    print(f"drawn from its boundaries ({drawn.resolution} seed lines per axis, vertices every "
          f"1/{drawn.finest}): {wall:.0f} s ({wall / 60:.1f} min)")
    print(f"  {rep.line()}")
    regions, vertices = load_regions(rep.path), load_boundaries(rep.path)
    top = int(regions["max_cusps"].max()) if len(regions) else None
    best = regions[regions["max_cusps"] == top]
    print(f"  regions of {top}: {len(best)} (area {best['area'].sum():.4%} of the frame, thin: "
          f"{int(best['thin'].sum())}); vertices certified: {int(vertices['certified'].sum())} "
          f"of {len(vertices)}; regions disagreeing with a seed line: "
          f"{int((~regions['agrees']).sum())}")
    fixed = {f: v for f, v in m.design(0, 0).items() if f not in (m.x, m.y)}
    for label, design, sigma in KNOWN_DESIGNS:
        if sigma != m.sigma or any(Fraction(design[f]) != v for f, v in fixed.items()):
            continue
        point = {m.x: Fraction(design[m.x]), m.y: Fraction(design[m.y])}
        answer = query(rep.path, m, point, verify=True)
        print(f"  known design ({label}) at {design[m.x]}, {design[m.y]}: the map says "
              f"{answer['max_cusps']}, a fresh analysis {answer['exact_max_cusps']}")
    target = wall <= 600 and d.certified == d.vertices
    print(f"  target (<= 10 min, every vertex certified): {'met' if target else 'MISSED'}")
    if not ns.no_quadtree:
        quad = replace(m, method="quadtree", resolution=ns.quadtree_resolution,
                       finest=ns.quadtree_finest, events=False)
        qrep, qwall = timed(quad, tempfile.mkdtemp(prefix="bench_map_quad_"), ns.workers)
        print(f"quadtree baseline ({quad.resolution} -> 1/{quad.finest}): {qwall:.0f} s "
              f"({qwall / 60:.1f} min), {qrep.nodes} designs, {qrep.boundaries} boundary points")
        scaled = qwall * drawn.finest / quad.finest
        print(f"ratio drawn / quadtree (same run): {wall / max(qwall, 1e-9):.2f}; the quadtree "
              f"scaled to 1/{drawn.finest}: ~{scaled / 60:.0f} min, drawn / that: "
              f"{wall / max(scaled, 1e-9):.2f}")
    print(f"load average at end: {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
