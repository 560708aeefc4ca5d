"""Benchmark of a design map (issue 15; target: a 32 x 32 starting grid refined to 1/256 of each
range in <= 30 min on 2 cores, with at least 5x fewer designs than the uniform grid).

    .venv/bin/python bench/bench_map.py                       # studies/map_record14.toml
    .venv/bin/python bench/bench_map.py studies/map_paper.toml --results /tmp/maps

Runs ``explore map`` (the API, ``explore.map.run.run_map``) into a fresh results directory
(or resumes the one given), then prints: wall time, designs analysed (by status), refinement
levels, boundary points (by kind), and the baseline measured in the same run: the uniform grid
at the finest step, (finest + 1)^2 designs, and its estimated time at this run's seconds per
design.  Prints ``os.getloadavg()`` at start and end (other users' work skews the figures).
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from explore import load_boundaries  # noqa: E402
from explore.map.run import run_map  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("study", nargs="?", default=str(ROOT / "studies" / "map_record14.toml"))
    ap.add_argument("--results", help="results directory (default: a fresh temporary one)")
    ap.add_argument("--workers", type=int, default=2)
    ns = ap.parse_args(argv)
    print(f"load average at start: {os.getloadavg()}", flush=True)
    results = ns.results or tempfile.mkdtemp(prefix="bench_map_")
    t = time.perf_counter()
    rep = run_map(ns.study, results=results, workers=ns.workers, progress=False)
    wall = time.perf_counter() - t
    print(rep.line())
    b = load_boundaries(rep.path)
    kinds = b["kind"].value_counts().to_dict() if len(b) else {}
    per = wall / max(rep.computed, 1)
    print(f"wall {wall:.0f} s ({wall / 60:.1f} min) for {rep.computed} designs computed now, "
          f"{rep.nodes} in the map ({rep.by_status}); {rep.levels} levels")
    print(f"boundary points: {len(b)} {kinds}")
    print(f"baseline (uniform grid at the finest step): {rep.full_grid} designs; "
          f"ratio {rep.full_grid / max(rep.nodes, 1):.1f}x fewer designs; at this run's "
          f"{per:.2f} s per design it would take ~{rep.full_grid * per / 3600:.1f} h "
          f"({rep.full_grid * per / max(wall, 1e-9):.1f}x this run)")
    print(f"targets: <= 30 min: {'met' if wall <= 1800 else 'MISSED'}; >= 5x fewer designs: "
          f"{'met' if rep.full_grid >= 5 * rep.nodes else 'MISSED'}")
    print(f"load average at end: {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
