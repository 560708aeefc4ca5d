"""Throughput of certified designs (issue 7): this tree against a baseline commit, in one run.

The baseline (default ce84714, ``--baseline``) is extracted with ``git archive`` into a temporary
directory; each tree runs in its own subprocess with PYTHONPATH set to it (same interpreter,
same msolve binary).  Designs are the first N valid ones of ``studies/many_cusps.toml``; the two
trees are run alternately on chunks of designs so that a change of machine load hits both.

Parts (``--parts``, default all):
  single  per-design single-core (workers=1) wall and CPU time, sigma = +1 only: old analyze
          vs new analyze; median, p99, ratios (target <= 0.8);
  both    both orientations: old analyze(g) + analyze(g.platform_mirror()) vs new
          analyze_both(g) (when the tree has it); per design median / p99 and total;
  (both parts check that old and new give identical boundaries: exact lo/hi strings,
  solutions, and counts for every design; any difference is printed)
  study   ``explore run`` of a 400-row study (200 designs of many_cusps, both orientations,
          2 workers; about 10 minutes per tree) written to a temp dir, old tree vs new tree:
          wall-time ratio (target <= 0.6) and rows compared by geometry_id (columns only one
          side has, elapsed_s and version are left out and listed).
Prints os.getloadavg() at the start and end of each part.  CPU time (own + msolve children)
is the figure to trust on a loaded machine.

    .venv/bin/python bench/bench_throughput.py --parts single,both -n 100
    .venv/bin/python bench/bench_throughput.py --parts study
"""
from __future__ import annotations

import argparse
import io
import json
import os
import resource
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "studies" / "many_cusps.toml"
FIELDS = ("A2x", "A3x", "A3y", "d1", "d2", "d3")


# -- worker side: runs inside one tree (PYTHONPATH), prints JSON ----------------------------
def _cpu() -> float:
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def _table(a) -> dict:
    return {"sigma": a.geometry.sigma,
            "boundaries": [[_ratio(p.lo), _ratio(p.hi), p.solutions] for p in a.dv_points],
            "counts": [iv.cusps for iv in a.intervals]}


def _ratio(q) -> str:
    return str(q.numerator) if q.denominator == 1 else f"{q.numerator}/{q.denominator}"


def worker(mode: str, designs: list[dict]) -> None:
    import cuspcore
    from cuspcore import Geometry, analyze
    both = getattr(cuspcore, "analyze_both", None)
    out = {"cuspcore": os.path.dirname(cuspcore.__file__), "has_both": both is not None,
           "rows": []}
    for values in designs:
        g = Geometry(*(values[f] for f in FIELDS), sigma=1)
        t, c = time.perf_counter(), _cpu()
        try:
            if mode == "single":
                tables = [_table(analyze(g, workers=1))]
            elif both is not None:
                tables = [_table(a) for a in both(g, workers=1)]
            else:
                tables = [_table(analyze(g, workers=1)),
                          _table(analyze(g.platform_mirror(), workers=1))]
            error = None
        except (ArithmeticError, RuntimeError) as exc:
            tables, error = None, f"{type(exc).__name__}: {exc}"
        out["rows"].append({"wall": time.perf_counter() - t, "cpu": _cpu() - c,
                            "tables": tables, "error": error})
    json.dump(out, sys.stdout)


# -- parent side -----------------------------------------------------------------------------
def extract(commit: str, into: Path) -> Path:
    data = subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", commit],
                          check=True, capture_output=True).stdout
    with tarfile.open(fileobj=io.BytesIO(data)) as tar:
        tar.extractall(into)
    return into


def run_in(tree: Path, args: list[str], **kw) -> subprocess.CompletedProcess:
    """Python in ``tree``: PYTHONPATH and the working directory (``python -m`` puts the working
    directory first on sys.path) are the tree, so no other copy of cuspcore/explore is used."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    return subprocess.run([sys.executable, *args], env=env, check=True, capture_output=True,
                          text=True, cwd=tree, **kw)


def designs(n: int) -> list[dict]:
    sys.path.insert(0, str(ROOT))
    import explore
    cands = explore.candidates(explore.load_spec(SPEC))
    return [c.values for c in cands if c.sigma == 1 and c.invalid is None][:n]


def pct(xs, q: float) -> float:
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(round(q * (len(xs) - 1))))]


def load() -> str:
    return "load {:.2f} {:.2f} {:.2f}".format(*os.getloadavg())


def compare_tables(ds, old_rows, new_rows) -> int:
    bad = 0
    for values, o, n in zip(ds, old_rows, new_rows):
        if o["tables"] != n["tables"] or o["error"] != n["error"]:
            bad += 1
            print(f"  DIFFERENCE {values}: old {o['error'] or ''} {o['tables']}\n"
                  f"                    new {n['error'] or ''} {n['tables']}")
    return bad


def part_timings(mode: str, old: Path, new: Path, ds: list[dict], chunk: int) -> None:
    print(f"\n== {mode}: {len(ds)} designs, workers=1 ({load()})")
    rows = {"old": [], "new": []}
    info = {}
    with tempfile.TemporaryDirectory(prefix="bench-tp-") as tmp:
        for i in range(0, len(ds), chunk):
            part = ds[i:i + chunk]
            path = Path(tmp) / "designs.json"
            path.write_text(json.dumps(part))
            for name, tree in (("old", old), ("new", new)):
                proc = run_in(tree, [os.path.abspath(__file__), "--worker", mode,
                                     "--designs", str(path)])
                res = json.loads(proc.stdout)
                info[name] = res
                rows[name].extend(res["rows"])
            print(f"  ... {min(i + chunk, len(ds))}/{len(ds)} ({load()})", file=sys.stderr)
    for name in ("old", "new"):
        expected = str((old if name == "old" else new).resolve())
        assert info[name]["cuspcore"].startswith(expected), (name, info[name]["cuspcore"])
    what = {"single": "analyze(g)",
            "both": "analyze_both(g)" if info["new"]["has_both"] else "analyze x 2"}
    print(f"old: {'analyze(g)' if mode == 'single' else 'analyze(g) + analyze(mirror)'}; "
          f"new: {what[mode]}")
    print(f"{'':10s} {'wall med':>9s} {'wall p99':>9s} {'wall tot':>9s} {'cpu med':>9s} "
          f"{'cpu p99':>9s} {'cpu tot':>9s}")
    fig = {}
    for name in ("old", "new"):
        w = [r["wall"] for r in rows[name]]
        c = [r["cpu"] for r in rows[name]]
        fig[name] = (statistics.median(w), pct(w, 0.99), sum(w),
                     statistics.median(c), pct(c, 0.99), sum(c))
        print(f"{name:10s} " + " ".join(f"{v:9.3f}" for v in fig[name]))
    print(f"{'new/old':10s} " + " ".join(f"{n / o:9.3f}" for n, o in zip(fig["new"], fig["old"])))
    bad = compare_tables(ds, rows["old"], rows["new"])
    print(f"identical boundaries (exact lo/hi, solutions) and counts: "
          f"{len(ds) - bad}/{len(ds)} designs ({load()})")


def _parquet_rows(path: Path):
    import pandas as pd
    files = sorted(path.glob("part-*.parquet"))
    return pd.concat([pd.read_parquet(f) for f in files], ignore_index=True)


def part_study(old: Path, new: Path, n_designs: int, workers: int, keep: str | None) -> None:
    print(f"\n== study: {n_designs} designs x 2 orientations, {workers} workers ({load()})")
    text = SPEC.read_text()
    lines = []
    for line in text.splitlines():
        if line.startswith("n = "):
            line = f"n = {2 * n_designs}"
        elif line.startswith("workers = "):
            line = f"workers = {workers}"
        lines.append(line)
    walls, frames = {}, {}
    with tempfile.TemporaryDirectory(prefix="bench-study-") as tmp:
        spec = Path(tmp) / "many_cusps_bench.toml"
        spec.write_text("\n".join(lines) + "\n")
        for name, tree in (("old", old), ("new", new)):
            where = run_in(tree, ["-c", "import cuspcore, explore; "
                                        "print(cuspcore.__file__, explore.__file__)"]).stdout.split()
            assert all(w.startswith(str(tree.resolve())) for w in where), (name, where)
            results = Path(keep or tmp) / f"results-{name}"
            t = time.perf_counter()
            proc = run_in(tree, ["-m", "explore", "run", str(spec), "--results", str(results),
                                 "--no-progress", "--workers", str(workers)])
            walls[name] = time.perf_counter() - t
            report = [ln for ln in proc.stdout.splitlines() if " geometries (" in ln]
            print(f"{name}: {walls[name]:.1f} s; {report[-1] if report else proc.stdout[-200:]} "
                  f"({load()})")
            dirs = [d for d in results.iterdir() if d.is_dir()]
            frames[name] = _parquet_rows(dirs[0])
    print(f"wall-time ratio new/old: {walls['new'] / walls['old']:.3f} (target <= 0.6)")
    o, n = frames["old"], frames["new"]
    only_old = sorted(set(o.columns) - set(n.columns))
    only_new = sorted(set(n.columns) - set(o.columns))
    skip = {"elapsed_s", "version"}
    cols = [c for c in o.columns if c in n.columns and c not in skip]
    print(f"columns compared: {len(cols)}; left out: {sorted(skip)}; only old: {only_old}; "
          f"only new: {only_new}")
    o, n = o.set_index("geometry_id"), n.set_index("geometry_id")
    ids = sorted(set(o.index) | set(n.index))
    missing = [i for i in ids if i not in o.index or i not in n.index]
    differ = {}
    for gid in ids:
        if gid in missing:
            continue
        for c in cols:
            if c == "geometry_id":
                continue
            a, b = o.at[gid, c], n.at[gid, c]
            if _norm(a) != _norm(b):
                differ.setdefault(c, []).append(gid)
    print(f"rows: old {len(o)}, new {len(n)}, missing on one side {len(missing)}; "
          f"by status old {o['status'].value_counts().to_dict()}, "
          f"new {n['status'].value_counts().to_dict()}")
    if differ:
        for c, gids in differ.items():
            print(f"  column {c} differs in {len(gids)} rows, e.g. {gids[:3]}")
    else:
        print("rows identical on every compared column")


def _norm(v):
    """Parquet cells as comparable Python values (lists of structs come back as arrays)."""
    if hasattr(v, "tolist"):
        v = v.tolist()
    if isinstance(v, (list, tuple)):
        return [_norm(x) for x in v]
    if isinstance(v, dict):
        return {k: _norm(x) for k, x in v.items()}
    if isinstance(v, float) and v != v:
        return None
    return v


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("-n", type=int, default=100, help="designs for single/both (default 100)")
    ap.add_argument("--baseline", default="ce84714", help="commit of the old code path")
    ap.add_argument("--new", default=str(ROOT), metavar="TREE",
                    help="tree of the new code path (default: this one)")
    ap.add_argument("--parts", default="single,both,study")
    ap.add_argument("--chunk", type=int, default=10, help="designs per alternation")
    ap.add_argument("--study-designs", type=int, default=200)
    ap.add_argument("--study-workers", type=int, default=2)
    ap.add_argument("--keep", metavar="DIR", help="write the study results there (kept)")
    ap.add_argument("--worker", choices=["single", "both"], help=argparse.SUPPRESS)
    ap.add_argument("--designs", help=argparse.SUPPRESS)
    ns = ap.parse_args()
    if ns.worker:
        worker(ns.worker, json.loads(Path(ns.designs).read_text()))
        return
    parts = ns.parts.split(",")
    new = Path(ns.new).resolve()
    print(f"bench_throughput: new = {new}, old = {ns.baseline}; {load()}")
    with tempfile.TemporaryDirectory(prefix="bench-old-") as tmp:
        old = extract(ns.baseline, Path(tmp))
        ds = designs(ns.n)
        for mode in ("single", "both"):
            if mode in parts:
                part_timings(mode, old, new, ds, ns.chunk)
        if "study" in parts:
            part_study(old, new, ns.study_designs, ns.study_workers, ns.keep)
    print(f"\nend: {load()}")


if __name__ == "__main__":
    main()
