"""Benchmark of ``explore report`` on a 3000-row dataset (target: <= 30 s).

    python3 bench/bench_report.py                      # runs a 20-geometry quickstart study first
    python3 bench/bench_report.py --source results/quickstart --rows 3000

The dataset is synthesized from real rows: the rows of a small real study are replicated with
distinct geometry_ids and sample_index until there are ``--rows`` of them, tagged with the
search columns ``trial`` / ``strategy`` (the search section is drawn when the store's schema
keeps them), and written through ``explore.dataset.store.ResultStore``.  Figures printed:
  report     the whole ``explore report`` process (load, summary, figures, the certified
             re-analysis and slice of the top 3 designs, HTML)
  baseline   cuspcore.analyze of the same 3 designs, in this process (the certified part)
  ratio      report / baseline
with ``os.getloadavg()`` at start and end (other users' work skews the figures).
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import explore  # noqa: E402
from cuspcore import Geometry, analyze  # noqa: E402
from explore.study.spec import FIELDS  # noqa: E402
from explore.dataset.store import ResultStore, read_table  # noqa: E402

STRATEGIES = ("tpe", "cmaes", "local", "random")


def load_line(tag: str) -> str:
    one, five, fifteen = os.getloadavg()
    return f"load average {tag}: {one:.2f} {five:.2f} {fifteen:.2f}"


def synthesize(source: Path, target: Path, rows: int) -> int:
    """``rows`` copies of the source rows (cycled) with distinct ids and sample indices, tagged
    with ``trial`` / ``strategy``, written through the store (one part file)."""
    base = read_table(source).to_pylist()
    out = []
    for i in range(rows):
        r = dict(base[i % len(base)])
        r.update(geometry_id=f"{r['geometry_id']}-{i // len(base):04d}", sample_index=i,
                 trial=i, strategy=STRATEGIES[i % 4])
        out.append(r)
    with ResultStore(target) as store:
        store.write(out)
    return len(out)


def main() -> int:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--source", type=Path, help="an existing results directory to replicate")
    p.add_argument("--rows", type=int, default=3000)
    p.add_argument("--figures", type=int, default=3)
    p.add_argument("--out", type=Path, help="keep the report in this directory")
    a = p.parse_args()
    print(load_line("at start"), flush=True)
    with tempfile.TemporaryDirectory(prefix="bench-report-") as tmp:
        tmp = Path(tmp)
        source = a.source
        if source is None:
            spec = replace(explore.load_spec(ROOT / "studies" / "quickstart.toml"),
                           name="bench_source", n=20, seed=7)
            t0 = time.perf_counter()
            source = explore.run_study(spec, results=tmp / "results", progress=False).path
            print(f"source study: 20 geometries in {time.perf_counter() - t0:.1f} s")
        data = tmp / "bench_report"
        n = synthesize(source, data, a.rows)
        df = explore.load(data)
        print(f"dataset: {n} rows ({df['status'].value_counts().to_dict()}) from {source}")
        exe = Path(sys.executable).with_name("explore")
        cmd = ([str(exe)] if exe.exists() else [sys.executable, "-m", "explore"])
        t0 = time.perf_counter()
        out = subprocess.run([*cmd, "report", str(data), "-o", str(a.out or tmp / "html"),
                              "--figures", str(a.figures)], capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if out.returncode != 0:
            print(out.stderr, file=sys.stderr)
            return 1
        html = Path(out.stdout.strip())
        size = html.stat().st_size / 2 ** 20
        t0 = time.perf_counter()
        for _, r in explore.top(df, a.figures).iterrows():
            analyze(Geometry(*(r[f] for f in FIELDS), sigma=int(r["sigma"])))
        base = time.perf_counter() - t0
        print(f"report:   {wall:.1f} s for {n} rows ({size:.1f} MiB of HTML; target <= 30 s)")
        print(f"baseline: {base:.1f} s (cuspcore.analyze of the top {a.figures} designs)")
        print(f"ratio report / baseline: {wall / base:.2f}" if base > 0 else "")
    print(load_line("at end"))
    return 0 if wall <= 30 else 2


if __name__ == "__main__":
    raise SystemExit(main())
